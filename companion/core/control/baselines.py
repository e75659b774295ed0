"""The baselines MPC-NE is measured against, with the same step shape as :func:`mpc_ne_step`.

- **standard** (paper sec. IV): the same tracker with J2 off; once landing is enabled it waits a
  uniform random 0..``standard_delay_max_s`` delay (drawn from the state's seed) and then descends.
- **shrinking-horizon** (in the spirit of SHMPC, Greer & Sultan 2020): from the predicted deck motion
  it picks the reachable touchdown time with the lowest predicted tilt within ``planner_horizon_s``,
  commits to it and plans the descent to arrive then; the MPC tracks the planned descent with a
  horizon that shrinks onto the touchdown. It chooses again only when the time has passed without
  contact.
- **oracle**: the same planner over ``oracle_horizon_s`` of the true future: the best reachable
  touchdown, the physical limit to report against (the caller must pass the true future).

A touchdown time t* is reachable from height h when h / (t* - t) <= ``planner_descent_speed_m_s``, with
h the landing gear's height above the deck (the position's height minus ``gear_height_m``): contact
happens when the gear, not the position reference, meets the deck.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from companion.core.control.records import ControllerState, ControlOutput, ControlReference, HoldReason
from companion.core.control.tracker import (
    HorizonData,
    MpcSetup,
    Z,
    convex_plan,
    hold_output,
    horizon_data,
    output_from_plan,
    references,
    shifted_plan,
    start_states,
    validate_inputs,
)
from companion.core.records import DeckPrediction, UavState

__all__ = ["best_touchdown_time", "planner_step", "standard_step"]

FloatArray = npt.NDArray[np.float64]

_MISSED_S = 1.0  # a committed touchdown time this far in the past without contact: choose again


def standard_step(
    setup: MpcSetup,
    state: ControllerState,
    uav: UavState,
    ref: ControlReference,
    prediction: DeckPrediction | None,
    landing_enabled: bool,
    t_s: float,
) -> ControlOutput:
    """Standard MPC: J1 only; descend to the deck a random delay after landing is enabled."""
    reason = validate_inputs(setup, uav, ref, prediction, t_s)
    if reason is not HoldReason.NONE or prediction is None:
        return hold_output(state, t_s, reason if reason is not HoldReason.NONE else HoldReason.NO_PREDICTION)
    land_at = state.land_at_s
    if landing_enabled and land_at is None:
        delay = float(np.random.default_rng(state.seed).uniform(0.0, setup.cfg.standard_delay_max_s))
        land_at = t_s + delay
    descending = landing_enabled and land_at is not None and t_s >= land_at
    hz = horizon_data(setup, prediction, t_s)
    s0 = start_states(setup, state, uav, ref, t_s)
    _, u_now = shifted_plan(setup, state, t_s)
    refs = references(setup, ref, hz, descending, ref.yaw_rad)
    plan, cost = convex_plan(setup, s0, refs, u_now)
    return output_from_plan(setup, state, s0, plan, hz, t_s, cost, 0.0, 0, land_at_s=land_at)


def best_touchdown_time(
    prediction: DeckPrediction, t_s: float, height_m: float, horizon_s: float, descent_speed_m_s: float
) -> float | None:
    """The reachable time in [t_s + height/speed, t_s + horizon_s] with the lowest predicted tilt
    (angle of the deck normal from vertical, arccos(cos roll · cos pitch)), or None when the
    prediction does not reach that far."""
    t_min = t_s + max(height_m, 0.0) / descent_speed_m_s
    t_max = min(t_s + horizon_s, prediction.t_end_s)
    if t_max < t_min:
        return None
    times = prediction.times_s()
    mask = (times >= t_min) & (times <= t_max)
    if not mask.any():
        return float(t_min)
    cos_tilt = np.cos(prediction.roll_rad[mask]) * np.cos(prediction.pitch_rad[mask])
    return float(times[mask][int(np.argmax(cos_tilt))])


def _descent_reference(
    setup: MpcSetup, refs: FloatArray, hz: HorizonData, start_height_m: float, t_touch_s: float
) -> None:
    """Overwrite the z reference (in place) with the planned descent onto the deck at ``t_touch_s``.

    Heights here are the landing gear's above the deck. The plan holds ``start_height_m`` until
    ``t_touch_s - T`` (T = start height / nominal descent speed), then follows a cubic Hermite from
    (height, rest) to (contact, touchdown speed) over T and keeps sinking at that speed afterwards,
    down to ``landing_sink_m`` below contact; velocities are relative to the deck's heave.
    """
    n_p = setup.horizon_steps
    cfg = setup.cfg
    duration = max(start_height_m, 0.0) / cfg.planner_descent_speed_m_s
    v_td = cfg.planner_touchdown_speed_m_s
    t = hz.t_s
    tau = np.clip((t - (t_touch_s - duration)) / max(duration, 1e-3), 0.0, 1.0)
    m1 = -v_td * duration
    h = start_height_m * (2 * tau**3 - 3 * tau**2 + 1) + m1 * (tau**3 - tau**2)
    dh = (start_height_m * (6 * tau**2 - 6 * tau) + m1 * (3 * tau**2 - 2 * tau)) / max(duration, 1e-3)
    after = t > t_touch_s
    h = np.where(after, np.maximum(-v_td * (t - t_touch_s), -cfg.landing_sink_m), h)
    dh = np.where(after, np.where(h > -cfg.landing_sink_m, -v_td, 0.0), dh)
    refs[Z, :n_p] = hz.deck_z_ned_m - cfg.gear_height_m - h
    refs[Z, n_p : 2 * n_p] = hz.deck_vz_ned_m_s - dh


def planner_step(
    setup: MpcSetup,
    state: ControllerState,
    uav: UavState,
    ref: ControlReference,
    prediction: DeckPrediction | None,
    landing_enabled: bool,
    t_s: float,
    horizon_s: float,
) -> ControlOutput:
    """Shrinking-horizon touchdown planner (``horizon_s`` = planner_horizon_s) or, given the true
    future and ``horizon_s`` = oracle_horizon_s, the oracle."""
    reason = validate_inputs(setup, uav, ref, prediction, t_s)
    if reason is not HoldReason.NONE or prediction is None:
        return hold_output(state, t_s, reason if reason is not HoldReason.NONE else HoldReason.NO_PREDICTION)
    hz = horizon_data(setup, prediction, t_s)
    s0 = start_states(setup, state, uav, ref, t_s)
    _, u_now = shifted_plan(setup, state, t_s)
    gear_m = setup.cfg.gear_height_m
    height_m = float(prediction.sample(np.array([t_s]))[2][0] - uav.pos_ned_m[2]) - gear_m
    touch = state.touchdown_at_s
    speed = setup.cfg.planner_descent_speed_m_s
    start_height = ref.height_above_deck_m - gear_m
    if landing_enabled and (touch is None or (t_s > touch + _MISSED_S and height_m > 0.05)):
        # commit (or, after a missed touchdown, commit again) to the best reachable time
        touch = best_touchdown_time(prediction, t_s, max(height_m, start_height), horizon_s, speed)
    refs = references(setup, ref, hz, False, ref.yaw_rad)
    if landing_enabled and touch is not None:
        _descent_reference(setup, refs, hz, start_height, touch)
    plan, cost = convex_plan(setup, s0, refs, u_now)
    changes: dict[str, float | None] = {"touchdown_at_s": touch}
    return output_from_plan(setup, state, s0, plan, hz, t_s, cost, 0.0, 0, **changes)
