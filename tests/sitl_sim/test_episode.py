"""One lockstep landing: the companion core flying the SITL (simulated time, seconds of wall time)."""

from __future__ import annotations

import dataclasses

import pytest

from companion.config import Config
from sitl_sim.episode import LandingResult, LandingSpec, run_landing

CFG = Config()


def _spec(**kw: object) -> LandingSpec:
    base: dict[str, object] = {
        "scenario": "calm",
        "wind_m_s": 0.0,
        "method": "mpc-ne",
        "fidelity": "numeric",
        "seed": 3,
    }
    base.update(kw)
    return LandingSpec(**base)  # type: ignore[arg-type]


def test_numeric_landing_on_a_calm_sea_touches_down_level_on_the_pad() -> None:
    result = run_landing(_spec(), CFG, max_sim_s=90.0)
    assert result.outcome == "landed", result.detail
    assert result.tilt_deg is not None
    assert result.tilt_deg < 5.0
    assert result.offset_m is not None
    assert result.offset_m < 0.5
    assert result.sim_time_s < 90.0


def test_fast_fidelity_flies_on_the_estimators_own_prediction() -> None:
    result = run_landing(_spec(fidelity="fast", wind_m_s=5.0), CFG, max_sim_s=90.0)
    assert result.outcome == "landed", result.detail
    assert result.gate_to_touchdown_s is not None


def test_same_spec_same_result() -> None:
    a = run_landing(_spec(seed=5), CFG, max_sim_s=60.0)
    b = run_landing(_spec(seed=5), CFG, max_sim_s=60.0)
    strip = {"wall_time_s": 0.0, "mpc_p50_ms": None, "mpc_p99_ms": None}
    assert dataclasses.replace(a, **strip) == dataclasses.replace(b, **strip)


def test_result_json_round_trip() -> None:
    result = run_landing(_spec(), CFG, max_sim_s=60.0)
    assert LandingResult.from_json(result.to_json()) == result


def test_bad_spec_is_refused() -> None:
    with pytest.raises(ValueError, match="fidelity"):
        _spec(fidelity="photoreal")
    with pytest.raises(ValueError, match="method"):
        _spec(method="hope")
