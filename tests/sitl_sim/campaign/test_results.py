import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.config.loader import loads_config
from companion.config.model import Config
from sitl_sim.campaign.errors import ResultsFileError
from sitl_sim.campaign.grid import LandingKey
from sitl_sim.campaign.records import LANDING_OUTCOMES, LandingRecord
from sitl_sim.campaign.results import ResultsWriter, check_manifest, latest_by_key, read_results
from sitl_sim.campaign.tasks import run_task

KEY = LandingKey(scenario="harsh", wind_m_s=7.0, method="mpc-ne", fidelity="fast", seed=1)


def _record(seed: int, outcome: str = "landed", tilt_deg: float | None = 3.0) -> LandingRecord:
    return LandingRecord(
        key=LandingKey(scenario="harsh", wind_m_s=7.0, method="mpc-ne", fidelity="fast", seed=seed),
        outcome=outcome,
        tilt_deg=tilt_deg,
        rel_vz_m_s=0.4,
        offset_m=0.05,
        gate_to_touchdown_s=12.0,
        aborts=1,
        sim_time_s=40.0,
        wall_time_s=0.5,
        workers=2,
    )


@dataclass(frozen=True)
class _Result:
    outcome: str = "landed"
    tilt_deg: float | None = 4.0
    rel_vz_m_s: float | None = 0.3
    offset_m: float | None = 0.1
    gate_to_touchdown_s: float | None = 8.0
    aborts: int = 0
    wave_offs: int = 0
    sim_time_s: float = 30.0
    wall_time_s: float = 0.2
    mpc_p99_ms: float | None = 3.0
    detail: str = ""


def _nan_landing(key: LandingKey, cfg: Config) -> _Result:
    return _Result(tilt_deg=math.nan)


def _raising_landing(key: LandingKey, cfg: Config) -> _Result:
    raise ZeroDivisionError(f"seed {key.seed} divides by zero")


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False) | st.none()


@given(
    outcome=st.sampled_from(LANDING_OUTCOMES),
    tilt=finite,
    vz=finite,
    gate=finite,
    aborts=st.integers(0, 50),
    wave_offs=st.integers(0, 50),
    seed=st.integers(0, 2**31 - 1),
    wind=st.floats(0.0, 20.0),
)
def test_record_json_round_trip(
    outcome: str,
    tilt: float | None,
    vz: float | None,
    gate: float | None,
    aborts: int,
    wave_offs: int,
    seed: int,
    wind: float,
) -> None:
    record = LandingRecord(
        key=LandingKey(scenario="calm", wind_m_s=wind, method="oracle", fidelity="render", seed=seed),
        outcome=outcome,
        tilt_deg=tilt,
        rel_vz_m_s=vz,
        offset_m=None,
        gate_to_touchdown_s=gate,
        aborts=aborts,
        wave_offs=wave_offs,
        sim_time_s=1.0,
        wall_time_s=2.0,
        workers=3,
    )
    assert LandingRecord.from_json(json.loads(json.dumps(record.to_json()))) == record


def test_a_line_written_before_wave_offs_were_recorded_reads_as_zero() -> None:
    old = _record(1).to_json()
    del old["wave_offs"]
    assert LandingRecord.from_json(old).wave_offs == 0
    with pytest.raises(ValueError, match="wave_offs must be an integer >= 0"):
        replace(_record(1), wave_offs=-1)


def test_a_landing_that_raises_or_returns_nan_becomes_an_error_record() -> None:
    raised = run_task(_raising_landing, KEY, Config(), 2)
    assert raised.is_error
    assert raised.error is not None
    assert raised.error.startswith("ZeroDivisionError: seed 1 divides by zero (at ")
    assert raised.tilt_deg is None
    nan = run_task(_nan_landing, KEY, Config(), 2)
    assert nan.is_error
    assert "tilt_deg must be a finite number or None, got nan" in str(nan.error)


def test_torn_last_line_is_skipped_then_cut_before_appending(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    with ResultsWriter(path) as writer:
        writer.append(_record(1))
        writer.append(_record(2))
    with path.open("a", encoding="utf-8") as f:
        f.write('{"spec": {"scenario": "har')  # killed mid-write
    assert [r.key.seed for r in read_results(path)] == [1, 2]
    with ResultsWriter(path) as writer:
        writer.append(_record(3))
    assert [r.key.seed for r in read_results(path)] == [1, 2, 3]
    assert path.read_text(encoding="utf-8").count("\n") == 3


def test_a_corrupt_complete_line_names_the_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps(_record(1).to_json()) + "\nnot json\n", encoding="utf-8")
    with pytest.raises(ResultsFileError, match=r"results.jsonl:2"):
        read_results(path)


def test_a_later_line_supersedes_an_earlier_error() -> None:
    error = LandingRecord.from_error(_record(4).key, "Boom: x", wall_time_s=0.1, workers=1)
    latest = latest_by_key([_record(3), error, _record(4)])
    assert not latest[_record(4).key].is_error
    assert len(latest) == 2


def test_resuming_with_another_config_is_refused(tmp_path: Path) -> None:
    check_manifest(tmp_path, Config())
    check_manifest(tmp_path, Config())  # same config: fine
    other = loads_config("[sim]\nmass_kg = 4.2\n")
    with pytest.raises(ResultsFileError, match="another configuration"):
        check_manifest(tmp_path, other)
