"""The method registry and the baselines' decisions."""

from __future__ import annotations

import numpy as np
import pytest

from companion.config.sections.control import ControlConfig
from companion.core.control.baselines import best_touchdown_time
from companion.core.control.errors import UnknownMethodError
from companion.core.control.methods import LANDING_METHODS, METHOD_NAMES, make_method
from companion.core.control.records import ControlReference, ControlStatus
from companion.core.control.tracker import build_setup
from companion.core.records import DeckPrediction, UavState

CFG = ControlConfig()
SETUP = build_setup(CFG)
REF = ControlReference(pad_pos_ned_m=(0.0, 0.0, 0.0), yaw_rad=0.0, height_above_deck_m=3.0)


def _uav(t_s: float) -> UavState:
    return UavState(
        t_s=t_s,
        pos_ned_m=(0.0, 0.0, -3.0),
        vel_ned_m_s=(0.0, 0.0, 0.0),
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=0.0,
    )


def _prediction(t_s: float, horizon_s: float) -> DeckPrediction:
    times = t_s + 0.01 * np.arange(int(horizon_s / 0.01) + 2)
    roll = 0.3 * np.cos(2 * np.pi * 0.1 * times)  # level at t = 2.5 s, 7.5 s, ...
    return DeckPrediction(t0_s=t_s, dt_s=0.01, roll_rad=roll, pitch_rad=0.0 * times, z_ned_m=0.0 * times)


def test_registry_knows_the_four_methods_and_refuses_others() -> None:
    assert METHOD_NAMES == ("mpc-ne", "standard", "shrinking-horizon", "oracle")
    for name in METHOD_NAMES:
        method = make_method(name, CFG, SETUP)
        out = method.step(
            method.initial_state(3), _uav(0.0), REF, _prediction(0.0, method.prediction_horizon_s), True, 0.0
        )
        assert out.status is ControlStatus.OK, name
    with pytest.raises(UnknownMethodError, match="no-such"):
        make_method("no-such", CFG)


def test_only_the_oracle_needs_the_true_future_and_its_horizon_is_its_own() -> None:
    assert [n for n, e in LANDING_METHODS.items() if e.needs_true_future] == ["oracle"]
    oracle = make_method("oracle", CFG, SETUP)
    mpc_s = CFG.horizon_steps * CFG.dt_pred_s
    assert oracle.prediction_horizon_s == max(CFG.oracle_horizon_s, mpc_s)
    assert make_method("mpc-ne", CFG, SETUP).prediction_horizon_s == mpc_s
    assert make_method("shrinking-horizon", CFG, SETUP).prediction_horizon_s == max(
        CFG.planner_horizon_s, mpc_s
    )


def test_standard_waits_a_seeded_random_delay_then_descends() -> None:
    method = make_method("standard", CFG, SETUP)
    delays = set()
    for seed in range(5):
        out = method.step(method.initial_state(seed), _uav(10.0), REF, _prediction(10.0, 1.0), True, 10.0)
        assert out.state.land_at_s is not None
        delay = out.state.land_at_s - 10.0
        assert 0.0 <= delay <= CFG.standard_delay_max_s
        assert abs(out.setpoint.vel_ned_m_s[2]) < 0.05 or delay < 0.05  # hovering at 3 m
        delays.add(round(delay, 6))
        # same seed -> same delay
        again = method.step(method.initial_state(seed), _uav(10.0), REF, _prediction(10.0, 1.0), True, 10.0)
        assert again.state.land_at_s == out.state.land_at_s
        after = out.state.land_at_s + 0.1
        late = method.step(out.state, _uav(after), REF, _prediction(after, 1.0), True, after)
        assert late.setpoint.vel_ned_m_s[2] > 0.1, "standard MPC must descend (NED +z) after its delay"
    assert len(delays) == 5


def test_planner_picks_the_reachable_time_of_lowest_tilt() -> None:
    pred = _prediction(0.0, 12.0)
    # from 3 m at 0.8 m/s the earliest reachable time is 3.75 s: the next level instant is 7.5 s
    t_star = best_touchdown_time(pred, 0.0, 3.0, 12.0, 0.8)
    assert t_star is not None
    assert abs(t_star - 7.5) < 0.02
    # a planner that only looks 5 s ahead must settle for the least-bad time in [3.75, 5]: 3.75 s
    t_short = best_touchdown_time(pred, 0.0, 3.0, 5.0, 0.8)
    assert t_short is not None
    assert abs(t_short - 3.75) < 0.02
    assert best_touchdown_time(pred, 0.0, 3.0, 2.0, 0.8) is None
