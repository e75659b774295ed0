"""Logs written before the zerotilt_msgs codec was derived from the records still read and replay.

The fixtures in ``fixtures/log-9397723`` were written by commit 9397723 (``fixtures/make_base_logs.sh``
regenerates them): its hand-written message definitions differ from today's derived ones in field
order (DeckPrediction, UavState, ControlTick), integer widths (PadPoseInCamera, MpcSolution) and
fields (IdentifiedModes had no ``has_t_started_s``).
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from typing import Any

from companion.io.flight_log import ControlTick, CoreStart, FlightLogWriter, read_flight_log
from companion.io.flight_log.messages import OWN_CODECS
from companion.io.flight_log.records import Identification
from companion.replay.run import ReplayOptions, replay

FIXTURES = Path(__file__).parent / "fixtures" / "log-9397723"
RUN = next(FIXTURES.glob("run-*"))


def _sibling(name: str) -> Any:
    """The test module ``name`` beside this one (its record builders, not its tests)."""
    spec = importlib.util.spec_from_file_location(f"_compat_{name}", Path(__file__).with_name(f"{name}.py"))
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_base = _sibling("test_flight_log")
every_kind, same = _base.every_kind, _base.same


def test_the_fixture_really_has_the_old_definitions() -> None:
    """(Otherwise the tests below would not test anything about old logs.)"""
    text = (FIXTURES / "every-kind" / "every-kind.mcap").read_bytes()
    old_tick = b"float64[3] uav_acc_ned_m_s2\nfloat64 uav_roll_rad"
    assert old_tick in text
    assert old_tick.decode() not in OWN_CODECS[ControlTick].msg_text
    assert b"has_t_started_s" not in text
    assert "has_t_started_s" in OWN_CODECS[Identification].msg_text


def test_an_old_log_of_every_record_kind_reads_back_the_same_records() -> None:
    log = read_flight_log(FIXTURES / "every-kind")
    assert log.complete
    assert log.problems == ()
    expected = [r for k in range(5) for r in every_kind(12.5 + 0.05 * k)]
    assert len(log.records) == len(expected)
    mismatched = [(a, b) for a, b in zip(expected, log.records, strict=True) if not same(a, b)]
    assert mismatched == []


def test_old_records_rewritten_in_todays_format_read_back_the_same(tmp_path: Path) -> None:
    old = read_flight_log(RUN)
    assert old.run_info is not None
    with FlightLogWriter(tmp_path / "new", run_info=old.run_info) as w:
        for r in old.records:
            w.write(r)
    new = read_flight_log(tmp_path / "new")
    assert new.problems == ()
    assert len(new.records) == len(old.records) > 1000
    assert all(same(a, b) for a, b in zip(old.records, new.records, strict=True))


def test_an_old_sim_log_replays_its_decisions(tmp_path: Path) -> None:
    log = read_flight_log(RUN)
    assert log.problems == ()
    assert len(log.of_type(ControlTick)) > 300  # ~20 s of ticks at 20 Hz
    s = replay(ReplayOptions(log=RUN, out_dir=tmp_path, plots=False)).summary
    d = s["decisions"]
    assert d["replayed"]
    assert not d["open_loop"]
    sp = d["setpoints"]
    # every recorded tick re-run on its recorded inputs; the set points equal the recorded ones only
    # while the core behaves as 9397723's did (tests/sitl_sim/test_reference_landings.py guards that)
    assert sp["n_compared"] == sp["n_recorded"] > 100
    assert math.isfinite(sp["max_abs_diff"])
    (start,) = log.of_type(CoreStart)
    assert start.code_digest
    assert d["core_code"]["recorded"] == start.code_digest  # the old log's core, read and compared
