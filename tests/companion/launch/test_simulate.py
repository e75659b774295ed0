"""`zerotilt sim`: two processes over loopback MAVLink land on the pad; the report's shape."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import math
from pathlib import Path

import pytest

from companion.config.model import Config
from companion.launch.simulate import SimOptions, format_report, merge_report, run_sim

REPORT_KEYS = {
    "outcome", "tilt_deg", "rel_vz_m_s", "offset_m", "gate_to_touchdown_s", "attempts",
    "setpoint_interval_ms", "mpc_ms", "log",
}  # fmt: skip


@pytest.mark.slow
def test_sitl_and_companion_processes_land_on_the_pad(tmp_path: Path) -> None:
    cfg = Config()
    cfg = dataclasses.replace(cfg, logs=dataclasses.replace(cfg.logs, directory=str(tmp_path / "logs")))
    opts = SimOptions(scenario="calm", wind_m_s=2.0, seed=1, max_time_s=75.0)
    report = asyncio.run(run_sim(cfg, opts, workdir=tmp_path / "run"))
    doc = report.to_json()
    assert set(doc) >= REPORT_KEYS
    # the flight itself is under test here (two processes, real MAVLink, the mission to DONE);
    # how soft the touchdown is belongs to the controller and is measured by the benchmarks
    assert report.mission_state == "done", format_report(report)
    assert report.outcome in ("landed", "tipped", "slid"), format_report(report)  # on the pad
    assert report.tilt_deg is not None
    assert report.tilt_deg < 20.0
    assert report.gate_to_touchdown_s is not None
    assert report.gate_to_touchdown_s > 0.0
    assert report.attempts >= 1
    interval = report.setpoint_interval_ms
    assert 40.0 < interval["p50"] < 60.0, interval  # 20 Hz, on a loaded shared machine
    assert interval["max"] < 250.0, interval
    assert report.log is not None
    assert Path(report.log).exists()
    json.dumps(doc)  # the --json document is plain JSON


def _app(**kw: object) -> dict[str, object]:
    return {
        "mission_state": "done", "attempts": 1, "aborts": 0, "land_gate_boot_s": 30.0,
        "setpoint_interval_ms": {"p50": 50.0, "p99": 55.0, "max": 60.0}, "mpc_ms": {"p50": 5.0, "p99": 9.0},
        "log": "/tmp/x",
    } | kw  # fmt: skip


def _touch(**kw: object) -> dict[str, object]:
    return {
        "t_s": 42.5, "surface": "pad", "outcome": "landed", "deck_tilt_rad": math.radians(3.0),
        "rel_normal_speed_m_s": 0.4, "lateral_offset_m": 0.1,
    } | kw  # fmt: skip


def test_report_takes_touchdown_truth_and_the_gate_time_from_the_companion() -> None:
    r = merge_report({"touchdowns": [_touch()]}, _app(), 60.0)
    assert (r.outcome, r.safe) == ("landed", True)
    assert r.tilt_deg == pytest.approx(3.0)
    assert r.gate_to_touchdown_s == pytest.approx(12.5)
    assert "deck tilt at touchdown 3.00 deg  (simulator truth)" in format_report(r)
    assert r.touchdown_source == "simulator truth"


def test_the_touchdown_is_told_in_seconds_since_the_runs_start_when_the_clocks_tie() -> None:
    app = _app(land_gate_s=1030.0, land_gate_boot_s=30.0)  # companion clock = boot time + 1000 s
    r = merge_report({"touchdowns": [_touch()]}, app, 60.0, t_start_s=1002.5)
    assert "touched pad 40.0 s after the run's start" in r.detail
    r = merge_report({"touchdowns": [_touch()]}, app, 60.0)
    assert "touched pad at t=42.5 s (autopilot boot time)" in r.detail


def test_only_a_safe_touchdown_on_the_pad_counts_as_landed() -> None:
    assert merge_report({"touchdowns": [_touch(surface="deck")]}, _app(), 1.0).outcome == "missed"
    assert merge_report({"touchdowns": [_touch(outcome="tipped")]}, _app(), 1.0).outcome == "tipped"
    aborted = merge_report({"touchdowns": []}, _app(mission_state="failsafe"), 1.0)
    assert (aborted.outcome, aborted.safe, aborted.tilt_deg) == ("aborted", False, None)
    assert merge_report({"touchdowns": []}, _app(mission_state="gather"), 1.0).outcome == "timeout"
    assert merge_report({"touchdowns": [], "error": "no truth"}, None, 1.0).outcome == "error"
