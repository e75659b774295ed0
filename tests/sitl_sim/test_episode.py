"""One lockstep landing: the companion core flying the SITL (simulated time, seconds of wall time)."""

from __future__ import annotations

import dataclasses

import pytest

from companion.config import Config
from companion.core.pipeline import TickOutput
from companion.core.records import UavState
from sitl_sim.episode import LandingResult, LandingSpec, run_landing
from sitl_sim.lockstep import LockstepSim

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


def test_far_steps_without_the_forecast_fly_the_same_landing_to_the_bit() -> None:
    """control.far_forecast = false: the far ticks that roll the plan out make no forecast (no
    prediction in their output), and every set point is the same to the last bit."""
    spec = _spec(scenario="harsh", wind_m_s=7.0, fidelity="fast", seed=10000)
    skip = dataclasses.replace(CFG, control=dataclasses.replace(CFG.control, far_forecast=False))
    setpoints: dict[bool, list[tuple[float, ...] | None]] = {True: [], False: []}
    unforecast: dict[bool, int] = {True: 0, False: 0}
    for forecast, cfg in ((True, CFG), (False, skip)):

        def probe(sim: LockstepSim, out: TickOutput, uav: UavState, forecast: bool = forecast) -> None:
            setpoints[forecast].append(None if out.setpoint is None else (out.t_s, *out.setpoint.vel_ned_m_s))
            unforecast[forecast] += out.prediction is None

        run_landing(spec, cfg, max_sim_s=8.0, probe=probe)
    assert setpoints[True] == setpoints[False]
    assert unforecast[False] > unforecast[True] + 50, f"forecasts skipped: {unforecast}"
