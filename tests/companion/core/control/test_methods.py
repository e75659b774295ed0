"""The method registry and the baselines' decisions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from companion.config.sections.control import ControlConfig
from companion.core.control.baselines import plan_touchdown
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
    assert make_method("mpc-ne", CFG, SETUP).prediction_horizon_s == max(mpc_s, CFG.follow_lookahead_s)
    assert make_method("standard", CFG, SETUP).prediction_horizon_s == mpc_s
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


def _t_star(pred: DeckPrediction, horizon_s: float, cfg: ControlConfig = CFG) -> float | None:
    descent = plan_touchdown(cfg, pred, 0.0, -3.0, horizon_s)  # from rest 3 m above the still deck
    return None if descent is None else descent.t_touch_s


def test_planner_picks_the_reachable_time_of_lowest_tilt() -> None:
    pred = _prediction(0.0, 12.0)
    # from 3 m (gear 2.8 m above the deck) at 0.8 m/s the earliest reachable time is 3.5 s: the next
    # level instant is 7.5 s (no time scores within 2 deg over +-0.2 s, so the best one wins)
    t_star = _t_star(pred, 12.0)
    assert t_star is not None
    assert abs(t_star - 7.5) < 0.02
    # a planner that only looks 5 s ahead must settle for the least-bad time in [3.5, 5]: 3.5 s
    t_short = _t_star(pred, 5.0)
    assert t_short is not None
    assert abs(t_short - 3.5) < 0.02
    assert _t_star(pred, 2.0) is None


def test_planner_takes_the_earliest_acceptable_time_not_the_best() -> None:
    pred = _prediction(0.0, 25.0)
    loose = replace(CFG, planner_accept_tilt_deg=3.0)  # 2.2 deg at +-0.2 s of a level instant: accepted
    t_star = _t_star(pred, 25.0, loose)
    assert t_star is not None
    assert 6.5 < t_star < 7.5, f"took {t_star:.2f} s, expected the first acceptable time before 7.5 s"


def test_planner_meets_the_deck_only_when_its_heave_is_slow() -> None:
    times = 0.01 * np.arange(1202)
    heave = 1.5 * np.sin(2 * np.pi * 0.1 * times)  # 0.94 m/s at its zero crossings, 0 at its extremes
    pred = DeckPrediction(
        t0_s=0.0, dt_s=0.01, roll_rad=0.0 * times, pitch_rad=0.0 * times, z_ned_m=heave
    )  # a level deck: every time scores 0 deg, so only the heave decides
    descent = plan_touchdown(CFG, pred, 0.0, -4.0, 12.0)
    assert descent is not None
    vz = 1.5 * 2 * np.pi * 0.1 * np.cos(2 * np.pi * 0.1 * descent.t_touch_s)
    assert abs(vz) <= CFG.planner_contact_deck_speed_max_m_s + 0.01
    z, _ = descent.sample(times[(times >= 0.0) & (times <= descent.t_touch_s - 0.2)])
    deck = heave[(times >= 0.0) & (times <= descent.t_touch_s - 0.2)]
    assert np.all(deck - CFG.gear_height_m - z >= 0.05), "the descent meets the rising deck early"
    end_z, end_vz = descent.sample(np.array([descent.t_touch_s]))
    assert end_z[0] == pytest.approx(
        1.5 * np.sin(2 * np.pi * 0.1 * descent.t_touch_s) - CFG.gear_height_m, abs=1e-6
    )
    assert end_vz[0] == pytest.approx(vz + CFG.planner_touchdown_speed_m_s, abs=0.01)


def test_the_oracle_waits_at_the_missions_height_over_the_mean_deck_not_lower() -> None:
    method = make_method("oracle", CFG, SETUP)
    n = round(method.prediction_horizon_s / 0.02) + 1
    times = 0.02 * np.arange(n)
    roll = 0.3 * np.cos(2 * np.pi * 0.1 * times + 0.3)
    heave = 1.5 * np.sin(2 * np.pi * 0.1 * times)  # crests 1.5 m above the mean deck at z = 0
    pred = DeckPrediction(t0_s=0.0, dt_s=0.02, roll_rad=roll, pitch_rad=0.0 * times, z_ned_m=heave)
    high = replace(REF, height_above_deck_m=5.0)  # the mission's raised waiting height
    out = method.step(method.initial_state(0), _uav(0.0), high, pred, True, 0.0)
    assert out.state.descent_start_z_ned_m == pytest.approx(-5.0, abs=0.05)
    assert out.setpoint.vel_ned_m_s[2] < -0.1, "a drone 3 m over a deck with 1.5 m crests must climb to wait"
    assert out.state.touchdown_at_s is not None


@pytest.mark.parametrize("name", METHOD_NAMES)
def test_far_replan_skips_solves_only_far_from_the_landing(name: str) -> None:
    """control.far_replan_s: with landing not enabled every method solves once per 0.2 s (4 steps at
    20 Hz) and rolls its plan out between; with landing enabled mpc-ne and the planners solve every
    step (standard keeps skipping until its random descent time)."""
    method = make_method(name, CFG, build_setup(replace(CFG, far_replan_s=0.2)))
    for landing, expect in ((False, [0, 4]), (True, None)):
        state = method.initial_state(0)
        solved = []
        for k in range(8):
            t = 0.05 * k
            out = method.step(state, _uav(t), REF, _prediction(t, method.prediction_horizon_s), landing, t)
            assert out.status is ControlStatus.OK
            if out.state.plan_t_s == t:
                solved.append(k)
            state = out.state
        if expect is not None:
            assert solved == expect, f"{name}: solved on steps {solved}"
        elif name != "standard" or (state.land_at_s is not None and state.land_at_s <= 0.0):
            assert solved == list(range(8)), f"{name} with landing on: solved on steps {solved}"
