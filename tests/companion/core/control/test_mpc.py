"""One MPC-NE step: bad inputs hold, warm start shifts, and J2's wait/descend behaviour in simulated time."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import nlopt
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.sections.control import ControlConfig
from companion.core.control.anchor import plan_anchored_state
from companion.core.control.mpc import NLOPT_FAILURES, _probe, mpc_ne_step, patient_tilt_sq
from companion.core.control.records import (
    ControllerState,
    ControlReference,
    ControlStatus,
    HoldReason,
    PredictedTrajectory,
)
from companion.core.control.tracker import MpcSetup, Z, build_setup, horizon_data, shifted_plan, start_states
from companion.core.records import DeckPrediction, UavState

CFG = ControlConfig()
SETUP = build_setup(CFG)
REF = ControlReference(pad_pos_ned_m=(0.0, 0.0, 0.0), yaw_rad=0.0, height_above_deck_m=3.0)
TAU_S = 0.25  # the test plant's velocity-tracking lag


def _uav(t_s: float, z_m: float = -2.0, vz: float = 0.0) -> UavState:
    return UavState(
        t_s=t_s,
        pos_ned_m=(0.0, 0.0, z_m),
        vel_ned_m_s=(0.0, 0.0, vz),
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=0.0,
    )


def _prediction(t_s: float, roll: Callable[[np.ndarray], np.ndarray], n: int = 110) -> DeckPrediction:
    times = t_s + 0.01 * np.arange(n)
    return DeckPrediction(
        t0_s=t_s, dt_s=0.01, roll_rad=roll(times), pitch_rad=np.zeros(n), z_ned_m=np.zeros(n)
    )


def _fly(
    roll: Callable[[np.ndarray], np.ndarray],
    duration_s: float,
    z0_m: float,
    setup: MpcSetup = SETUP,
    vz_log: list[float] | None = None,
) -> tuple[list[float], float | None]:
    """Fly MPC-NE with J2 on over a deck at z = 0 (NED) rolling per ``roll``; lockstep simulated time.

    Returns the heights above the deck at each step and the touchdown time (None if none); appends
    the vehicle's vertical velocity at each step to ``vz_log`` when given."""
    state = ControllerState()
    pos = np.array([0.0, 0.0, z0_m])
    vel = np.zeros(3)
    acc = np.zeros(3)
    period = 1.0 / CFG.rate_hz
    heights: list[float] = []
    t = 0.0
    while t < duration_s:
        uav = UavState(
            t_s=t,
            pos_ned_m=tuple(pos),  # type: ignore[arg-type]
            vel_ned_m_s=tuple(vel),  # type: ignore[arg-type]
            acc_ned_m_s2=tuple(acc),  # type: ignore[arg-type]
            roll_rad=0.0,
            pitch_rad=0.0,
            yaw_rad=0.0,
        )
        out = mpc_ne_step(setup, state, uav, REF, _prediction(t, roll), True, t)
        assert out.status is ControlStatus.OK
        state = out.state
        v_cmd = np.array(out.setpoint.vel_ned_m_s)
        decay = math.exp(-period / TAU_S)
        pos = pos + v_cmd * period + (vel - v_cmd) * TAU_S * (1.0 - decay)
        vel = v_cmd + (vel - v_cmd) * decay
        acc = (v_cmd - vel) / TAU_S
        t += period
        heights.append(-float(pos[2]))
        if vz_log is not None:
            vz_log.append(float(vel[2]))
        if pos[2] >= 0.0:
            return heights, t
    return heights, None


def test_j2_holds_near_h_d_while_the_deck_is_tilted() -> None:
    heights, touchdown = _fly(lambda t: 0.35 + 0.05 * np.sin(t), duration_s=12.0, z0_m=-3.0)
    assert touchdown is None, f"landed at t={touchdown:.2f} s on a deck tilted ~20 deg"
    settled = heights[len(heights) // 2 :]
    assert min(settled) > 0.7 * CFG.h_d_m, f"sank to {min(settled):.2f} m while the deck was tilted"
    assert max(settled) < CFG.h_d_m + 1.2, f"waited too high ({max(settled):.2f} m)"


def test_j2_descends_into_a_predicted_level_window() -> None:
    """Tilted for 8 s, then level: the drone waits, then lands inside the level window."""
    level_from_s = 8.0
    heights, touchdown = _fly(lambda t: np.where(t < level_from_s, 0.35, 0.0), duration_s=14.0, z0_m=-2.0)
    assert touchdown is not None, f"no touchdown; final height {heights[-1]:.2f} m"
    assert touchdown > level_from_s - 0.3, f"touched down at {touchdown:.2f} s, before the window"
    assert touchdown < level_from_s + 4.0, f"touched down late, at {touchdown:.2f} s"
    waiting = heights[int(5.0 * CFG.rate_hz) : int(7.0 * CFG.rate_hz)]
    assert min(waiting) > 0.7 * CFG.h_d_m


def test_patience_lands_on_a_deck_that_never_levels() -> None:
    """A deck held at 12 deg: the paper's J2 waits the whole 16 s; with patience (allowance from 4 s,
    2 deg/s) the drone goes down once the allowance passes the tilt, at about 10 s. (The first flight
    also pins a crash: NLopt 2.11's own ``nlopt.runtime_error`` escaped the z solve here.)"""
    tilt = lambda t: np.full_like(t, math.radians(12.0))  # noqa: E731
    off = replace(CFG, patience_rate_deg_s=0.0)
    _, patient_off = _fly(tilt, duration_s=16.0, z0_m=-1.0, setup=build_setup(off))
    assert patient_off is None, f"landed at t={patient_off:.2f} s without patience"
    cfg = replace(CFG, patience_delay_s=4.0, patience_rate_deg_s=2.0, patience_max_deg=15.0)
    _, touchdown = _fly(tilt, duration_s=16.0, z0_m=-1.0, setup=build_setup(cfg))
    assert touchdown is not None, "no touchdown with patience"
    assert 8.0 < touchdown < 15.0, f"touched down at {touchdown:.2f} s"


def test_every_nlopt_stop_is_caught() -> None:
    """NLopt 2.11 raises its own exception classes, not RuntimeError: the z solve must catch them."""
    if hasattr(nlopt, "exception"):
        assert issubclass(nlopt.runtime_error, NLOPT_FAILURES)
    assert issubclass(nlopt.RoundoffLimited, NLOPT_FAILURES)


def test_patience_allowance_grows_after_the_delay_and_resets_with_j2() -> None:
    cfg = replace(CFG, patience_delay_s=10.0, patience_rate_deg_s=0.5, patience_max_deg=3.0)
    tilt_sq = np.radians([1.0, 2.0, 4.0]) ** 2
    np.testing.assert_array_equal(patient_tilt_sq(cfg, tilt_sq, 9.9), tilt_sq)
    np.testing.assert_allclose(
        patient_tilt_sq(cfg, tilt_sq, 14.0), np.maximum(tilt_sq - np.radians(2.0) ** 2, 0.0), rtol=1e-12
    )
    np.testing.assert_allclose(
        patient_tilt_sq(cfg, tilt_sq, 100.0), [0.0, 0.0, np.radians(4.0) ** 2 - np.radians(3.0) ** 2]
    )
    off = replace(CFG, patience_rate_deg_s=0.0)
    np.testing.assert_array_equal(patient_tilt_sq(off, tilt_sq, 100.0), tilt_sq)  # rate 0 turns it off
    # the controller remembers when J2 came on, across steps, and forgets it when J2 goes off
    pred = _prediction(5.0, np.zeros_like)
    on = mpc_ne_step(SETUP, ControllerState(), _uav(5.0), REF, pred, True, 5.0)
    assert on.state.j2_since_s == 5.0
    later = mpc_ne_step(SETUP, on.state, _uav(5.05), REF, _prediction(5.05, np.zeros_like), True, 5.05)
    assert later.state.j2_since_s == 5.0
    off = mpc_ne_step(SETUP, later.state, _uav(5.1), REF, _prediction(5.1, np.zeros_like), False, 5.1)
    assert off.state.j2_since_s is None


def test_warm_start_is_the_previous_plan_shifted_by_the_elapsed_steps() -> None:
    plan = np.tile(np.arange(40, dtype=float), (4, 1))
    state = ControllerState(plan=plan, plan_t_s=10.0)
    shifted, u_now = shifted_plan(SETUP, state, 10.0 + 5 * CFG.dt_pred_s)  # 5 model steps later
    np.testing.assert_array_equal(shifted[:, :35], plan[:, 5:])
    np.testing.assert_array_equal(shifted[:, 35:], np.full((4, 5), 39.0))
    np.testing.assert_array_equal(u_now, np.full(4, 4.0))
    out = mpc_ne_step(SETUP, ControllerState(), _uav(0.0), REF, _prediction(0.0, np.zeros_like), True, 0.0)
    assert out.state.plan is not None
    assert out.state.plan_t_s == 0.0


def _bad_state() -> UavState:
    uav = _uav(1.0)
    object.__setattr__(uav, "vel_ned_m_s", (math.nan, 0.0, 0.0))  # bypass the record's own check
    return uav


@pytest.mark.parametrize(
    ("uav", "prediction", "t_s", "reason"),
    [
        (_bad_state(), _prediction(1.0, np.zeros_like), 1.0, HoldReason.NON_FINITE_STATE),
        (_uav(1.0), None, 1.0, HoldReason.NO_PREDICTION),
        (_uav(5.0), _prediction(1.0, np.zeros_like), 5.0, HoldReason.STALE_PREDICTION),
        (_uav(1.0), _prediction(1.0, np.zeros_like), math.nan, HoldReason.NON_FINITE_STATE),
    ],
)
def test_bad_inputs_give_the_hold_setpoint(
    uav: UavState, prediction: DeckPrediction | None, t_s: float, reason: HoldReason
) -> None:
    warm = ControllerState(plan=np.ones((4, 40)), plan_t_s=0.9)
    out = mpc_ne_step(SETUP, warm, uav, REF, prediction, True, t_s)
    assert out.status is ControlStatus.HOLD
    assert out.reason is reason
    assert out.setpoint.hold
    assert out.setpoint.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert out.setpoint.yaw_rate_rad_s == 0.0
    assert out.state.plan is None  # the stale warm start is dropped


def test_non_finite_reference_holds() -> None:
    ref = ControlReference(pad_pos_ned_m=(0.0, math.inf, 0.0), yaw_rad=0.0)
    out = mpc_ne_step(SETUP, ControllerState(), _uav(0.0), ref, _prediction(0.0, np.zeros_like), False, 0.0)
    assert out.reason is HoldReason.NON_FINITE_REFERENCE


@settings(max_examples=25, deadline=None)
@given(
    st.tuples(*(st.floats(min_value=-50, max_value=50) for _ in range(3))),
    st.tuples(*(st.floats(min_value=-8, max_value=8) for _ in range(3))),
    st.floats(min_value=-10, max_value=10),
    st.floats(min_value=-0.6, max_value=0.6),
    st.booleans(),
)
def test_setpoint_is_finite_for_any_finite_state(
    pos: tuple[float, float, float], vel: tuple[float, float, float], yaw: float, roll: float, j2: bool
) -> None:
    uav = UavState(t_s=0.0, pos_ned_m=pos, vel_ned_m_s=vel, roll_rad=0.0, pitch_rad=0.0, yaw_rad=yaw)
    out = mpc_ne_step(SETUP, ControllerState(), uav, REF, _prediction(0.0, lambda t: roll + 0 * t), j2, 0.0)
    assert out.status is ControlStatus.OK
    assert all(math.isfinite(v) for v in out.setpoint.vel_ned_m_s)
    assert math.isfinite(out.setpoint.yaw_rate_rad_s)
    assert out.trajectory is not None
    assert out.trajectory.pos_ned_m.shape == (CFG.horizon_steps, 3)


def test_horizon_data_samples_the_prediction_and_its_heave_rate() -> None:
    """Deck samples at t + m·Δt (m = 1..M_p) and the heave rate by np.gradient's formulas."""
    t0 = 3.0
    times = t0 + 0.01 * np.arange(round(1.3 * CFG.horizon_steps * CFG.dt_pred_s / 0.01))
    prediction = DeckPrediction(
        t0_s=t0,
        dt_s=0.01,
        roll_rad=0.1 * np.sin(times),
        pitch_rad=0.05 * np.cos(2 * times),
        z_ned_m=0.4 * np.sin(1.3 * times),
    )
    t_s = t0 + 0.013
    hz = horizon_data(SETUP, prediction, t_s)
    expected_t = t_s + CFG.dt_pred_s * np.arange(1, CFG.horizon_steps + 1)
    np.testing.assert_allclose(hz.t_s, expected_t, rtol=0, atol=1e-12)
    roll, pitch, z = prediction.sample(expected_t)
    np.testing.assert_allclose(hz.deck_z_ned_m, z, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hz.tilt_sq_rad2, roll**2 + pitch**2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hz.deck_vz_ned_m_s, np.gradient(z, CFG.dt_pred_s), rtol=0, atol=1e-9)
    # and it is the heave rate: 0.52 cos(1.3 t) to the interpolation's accuracy
    np.testing.assert_allclose(hz.deck_vz_ned_m_s, 0.52 * np.cos(1.3 * expected_t), atol=5e-3)


def test_z_solve_budget_first_start_and_the_others() -> None:
    """The first z start gets z_max_evals evaluations, each further one z_extra_start_max_evals (a
    cold start 3 m above a rolling deck has two starts, descend and wait, and uses both budgets)."""
    t = 0.0
    pred = _prediction(t, lambda times: 0.2 * np.sin(1.5 * times))
    counts = []
    for first, extra in ((12, 6), (12, 30)):
        setup = build_setup(replace(CFG, z_max_evals=first, z_extra_start_max_evals=extra))
        out = mpc_ne_step(setup, ControllerState(), _uav(t, z_m=-3.0), REF, pred, True, t)
        assert out.status is ControlStatus.OK
        counts.append(out.n_evals)
        assert first + extra <= out.n_evals <= first + extra + 4, f"{out.n_evals} evaluations"
    assert counts[1] > counts[0]


def test_alternate_probes_try_descend_and_wait_in_turn() -> None:
    alt = replace(CFG, z_alternate_probes=True)
    period = 1.0 / CFG.rate_hz
    assert [_probe(alt, k * period) for k in range(4)] == ["descend", "wait", "descend", "wait"]
    assert _probe(replace(alt, z_wait_start_always=False), period) == "descend"
    assert _probe(CFG, period) is None


def test_alternate_probes_spend_one_probe_budget_per_warm_step() -> None:
    """With a warm start the default probes both other basins (two budgets of 30), the option one."""
    pred = _prediction(0.0, lambda times: 0.2 * np.sin(1.5 * times))
    budgets = replace(CFG, z_max_evals=12, z_extra_start_max_evals=30)
    evals = {}
    for alternate in (False, True):
        setup = build_setup(replace(budgets, z_alternate_probes=alternate))
        cold = mpc_ne_step(setup, ControllerState(), _uav(0.0, z_m=-3.0), REF, pred, True, 0.0)
        t = 1.0 / CFG.rate_hz
        warm = mpc_ne_step(
            setup,
            cold.state,
            _uav(t, z_m=-3.0),
            REF,
            _prediction(t, lambda x: 0.2 * np.sin(1.5 * x)),
            True,
            t,
        )
        evals[alternate] = warm.n_evals
    assert evals[True] <= 12 + 30 + 4, f"{evals[True]} evaluations with one probe"
    assert evals[False] > 12 + 30 + 4, f"{evals[False]} evaluations with both probes"


def test_alternate_probes_still_descend_into_a_level_window() -> None:
    setup = build_setup(replace(CFG, z_alternate_probes=True))
    level_from_s = 5.0
    heights, touchdown = _fly(
        lambda t: np.where(t < level_from_s, 0.35, 0.0), duration_s=10.0, z0_m=-2.0, setup=setup
    )
    assert touchdown is not None, f"no touchdown; final height {heights[-1]:.2f} m"
    assert level_from_s - 0.3 < touchdown < level_from_s + 4.0, f"touched down at {touchdown:.2f} s"


def _heaving(t_s: float) -> DeckPrediction:
    times = t_s + 0.01 * np.arange(250)
    return DeckPrediction(
        t0_s=t_s,
        dt_s=0.01,
        roll_rad=np.zeros(250),
        pitch_rad=np.zeros(250),
        z_ned_m=-0.3 * np.sin(1.2 * times),
    )


def _one_period_errors(setup: MpcSetup, duration_s: float = 1.5) -> list[float]:
    """Descend onto a heaving deck through the lag plant; per step, |the plan's height one control
    period ahead - the plant's height then| (the plan linearly interpolated on its grid)."""
    state = ControllerState()
    pos, vel = np.array([0.0, 0.0, -1.5]), np.zeros(3)
    period = 1.0 / CFG.rate_hz
    step = period / CFG.dt_pred_s  # model steps per control period (2.5)
    lo = int(step)
    errors: list[float] = []
    predicted: float | None = None
    t = 0.0
    while t < duration_s:
        if predicted is not None:
            errors.append(abs(predicted - float(pos[2])))
        uav = UavState(
            t_s=t,
            pos_ned_m=(0.0, 0.0, float(pos[2])),
            vel_ned_m_s=(0.0, 0.0, float(vel[2])),
            acc_ned_m_s2=(0.0, 0.0, 0.0),
            roll_rad=0.0,
            pitch_rad=0.0,
            yaw_rad=0.0,
        )
        out = mpc_ne_step(setup, state, uav, REF, _heaving(t), True, t)
        assert out.trajectory is not None
        state = out.state
        z_plan = out.trajectory.pos_ned_m[:, 2]
        frac = step - lo
        predicted = float((1.0 - frac) * z_plan[lo - 1] + frac * z_plan[lo])  # steps lo, lo + 1 (1-based)
        v_cmd = np.array(out.setpoint.vel_ned_m_s)
        decay = math.exp(-period / TAU_S)
        pos = pos + v_cmd * period + (vel - v_cmd) * TAU_S * (1.0 - decay)
        vel = v_cmd + (vel - v_cmd) * decay
        t += period
    return errors


def test_with_the_autopilot_lag_modelled_the_plan_predicts_the_lag_plant() -> None:
    """The paper's model believes the vehicle is where its plan is; with ``z_autopilot_lag_s`` = the
    plant's lag the plan's height one control period ahead is where the plant really gets to."""
    paper = _one_period_errors(SETUP)
    lagged = _one_period_errors(build_setup(replace(CFG, z_autopilot_lag_s=TAU_S)))
    assert max(lagged) < 3e-4, f"lag model off by {max(lagged) * 1e3:.2f} mm over one period"
    assert max(lagged) < 0.2 * max(paper), f"lag model {max(lagged):.2e} m vs paper model {max(paper):.2e} m"


def test_lag_model_setpoint_is_the_command_and_the_next_step_starts_from_it() -> None:
    setup = build_setup(replace(CFG, z_autopilot_lag_s=TAU_S))
    first = mpc_ne_step(setup, ControllerState(), _uav(0.0, vz=0.3), REF, _heaving(0.0), True, 0.0)
    command = first.state.z_command
    assert command is not None
    assert command.shape == (2, CFG.horizon_steps)
    assert first.setpoint.vel_ned_m_s[2] == command[0, setup.lead_steps_z - 1]
    t1 = 2 * CFG.dt_pred_s  # two model steps later the start state carries the command of step 2
    s0 = start_states(setup, first.state, _uav(t1, vz=0.25), REF, t1)[Z]
    np.testing.assert_array_equal(s0, [-2.0, 0.25, command[0, 1], command[1, 1]])
    cold = start_states(setup, ControllerState(), _uav(t1, vz=0.25), REF, t1)[Z]
    np.testing.assert_array_equal(cold, [-2.0, 0.25, 0.25, 0.0])  # no plan: the command is the velocity
    held = mpc_ne_step(setup, first.state, _uav(t1), REF, None, True, t1)
    assert held.status is ControlStatus.HOLD
    assert held.state.z_command is None
    assert SETUP.lifted_z is SETUP.lifted  # off by default: the paper's model, no command carried
    paper = mpc_ne_step(SETUP, ControllerState(), _uav(0.0), REF, _heaving(0.0), True, 0.0)
    assert paper.state.z_command is None


def test_j2_charges_the_predictions_variance_when_asked() -> None:
    """tilt^2 + k (sigma_roll^2 + sigma_pitch^2) with k = j2_sigma_weight; k = 0 or no std: tilt^2."""
    t0 = 1.0
    n = 400
    times = t0 + 0.01 * np.arange(n)
    base = {
        "t0_s": t0,
        "dt_s": 0.01,
        "roll_rad": 0.1 * np.sin(times),
        "pitch_rad": 0.05 * np.cos(times),
        "z_ned_m": np.zeros(n),
    }
    std = {
        "roll_std_rad": 0.02 + 0.01 * (times - t0),
        "pitch_std_rad": np.full(n, 0.03),
        "z_std_m": np.ones(n),
    }
    with_std = DeckPrediction(**base, **std)  # type: ignore[arg-type]
    plain = DeckPrediction(**base)  # type: ignore[arg-type]
    off = horizon_data(SETUP, with_std, t0)
    assert np.array_equal(off.tilt_sq_rad2, horizon_data(SETUP, plain, t0).tilt_sq_rad2)
    k = 2.0
    on_setup = build_setup(replace(CFG, j2_sigma_weight=k))
    on = horizon_data(on_setup, with_std, t0)
    sr, sp, _ = with_std.std_at(on.t_s)  # type: ignore[misc]
    np.testing.assert_allclose(on.tilt_sq_rad2 - off.tilt_sq_rad2, k * (sr**2 + sp**2), rtol=1e-12)
    assert np.array_equal(horizon_data(on_setup, plain, t0).tilt_sq_rad2, off.tilt_sq_rad2)


def _track_pad(
    setup: MpcSetup, j2: bool, steps: int = 40
) -> tuple[list[int], list[tuple[float, float, float]]]:
    """MPC-NE at 20 Hz towards a pad 2 m north, flying the first-order test plant (as ``_fly``) from
    the plan-anchored state (as the pipeline does): which steps solved (a new ``plan_t_s``) and the
    set points."""
    state = ControllerState()
    solved: list[int] = []
    setpoints: list[tuple[float, float, float]] = []
    ref = replace(REF, pad_pos_ned_m=(2.0, 0.0, 0.0))
    pos, vel = np.array([0.0, 0.0, -3.0]), np.zeros(3)
    traj: PredictedTrajectory | None = None
    period = 1.0 / CFG.rate_hz
    decay = math.exp(-period / TAU_S)
    for k in range(steps):
        t = period * k
        uav = replace(_uav(t), pos_ned_m=tuple(pos), vel_ned_m_s=tuple(vel))  # type: ignore[arg-type]
        uav = plan_anchored_state(uav, traj, t, CFG.dt_pred_s)
        out = mpc_ne_step(setup, state, uav, ref, _prediction(t, lambda x: 0.0 * x), j2, t)
        traj = out.trajectory
        assert out.status is ControlStatus.OK
        if out.state.plan_t_s == t:
            solved.append(k)
        setpoints.append(out.setpoint.vel_ned_m_s)
        state = out.state
        v_cmd = np.array(out.setpoint.vel_ned_m_s)
        pos = pos + v_cmd * period + (vel - v_cmd) * TAU_S * (1.0 - decay)
        vel = v_cmd + (vel - v_cmd) * decay
    return solved, setpoints


def test_far_replan_solves_every_interval_and_rolls_the_plan_out_between() -> None:
    far = build_setup(replace(CFG, far_replan_s=0.1))
    solved, setpoints = _track_pad(far, j2=False)
    assert solved == list(range(0, 40, 2)), f"solved on steps {solved}"
    every_solved, every_setpoints = _track_pad(build_setup(replace(CFG, far_replan_s=0.0)), j2=False)
    assert every_solved == list(range(40))
    # the rolled-out steps fly (nearly) the every-step controller's approach to the pad
    north = np.array([v[0] for v in setpoints])
    north_every = np.array([v[0] for v in every_setpoints])
    assert np.max(np.abs(north - north_every)) < 0.1 * np.max(north_every), (north, north_every)


def test_far_replan_never_skips_a_solve_with_j2_on() -> None:
    solved, _ = _track_pad(build_setup(replace(CFG, far_replan_s=0.2)), j2=True, steps=8)
    assert solved == list(range(8))
