"""The baselines MPC-NE is measured against, with the same step shape as :func:`mpc_ne_step`.

- **standard** (paper sec. IV): the same tracker with J2 off; once landing is enabled it waits a
  uniform random 0..``standard_delay_max_s`` delay (drawn from the state's seed) and then descends.
- **shrinking-horizon** (in the spirit of SHMPC, Greer & Sultan 2020): from the predicted deck motion
  it picks a feasible touchdown time of low predicted tilt within ``planner_horizon_s``
  (:func:`plan_touchdown`), commits to it and plans the descent to arrive then; the MPC tracks the
  planned descent with a horizon that shrinks onto the touchdown. It chooses again only when the
  time has passed without contact.
- **oracle**: the same planner over ``oracle_horizon_s`` of the true future: the physical limit to
  report against (the caller must pass the true future).

The descent is planned in the world frame, not relative to the heaving deck: the drone waits at rest
at the mission's waiting height over the mean predicted deck (or where it was, if higher), choosing
afresh each step until the descent begins, and descends at a mean ``planner_descent_speed_m_s``
onto the deck's predicted height at the touchdown time, arriving with the deck's vertical speed plus
``planner_touchdown_speed_m_s`` (the relative speed at contact). A reference that follows a deck
heaving at 3 m/s (``rough``) asks more than the drone's vertical speed limits allow. Contact is
the landing gear's (``gear_height_m`` below the position reference), not the reference's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
from scipy.ndimage import maximum_filter1d

from companion.config.sections.control import ControlConfig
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
    reused_plan_output,
    shifted_plan,
    start_states,
    validate_inputs,
)
from companion.core.records import DeckPrediction, UavState
from companion.core.touchdown import deck_tilt_rad

__all__ = ["Descent", "plan_touchdown", "planner_step", "standard_step"]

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
    if not descending and (reused := reused_plan_output(setup, state, s0, hz, t_s)) is not None:
        return replace(reused, state=replace(reused.state, land_at_s=land_at))
    _, u_now = shifted_plan(setup, state, t_s)
    refs = references(setup, ref, hz, descending, ref.yaw_rad)
    plan, cost = convex_plan(setup, s0, refs, u_now)
    return output_from_plan(
        setup, state, s0, plan, hz, t_s, cost, 0.0, 0, far=not descending, land_at_s=land_at
    )


@dataclass(frozen=True, kw_only=True, slots=True)
class Descent:
    """A planned descent of the position reference (NED z, m): at rest at ``start_z_ned_m`` until
    ``t_touch_s - duration_s``, then a cubic Hermite onto the landing gear's contact with the deck at
    ``t_touch_s`` (``end_z_ned_m``, moving at ``end_vz_ned_m_s``: the deck's speed plus the touchdown
    speed)."""

    t_touch_s: float
    start_z_ned_m: float
    end_z_ned_m: float
    end_vz_ned_m_s: float
    duration_s: float

    def sample(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The reference's z and vertical speed at ``t_s`` (up to the touchdown; held there after)."""
        dur = max(self.duration_s, 1e-3)
        tau = np.clip((t_s - (self.t_touch_s - dur)) / dur, 0.0, 1.0)
        dz = self.end_z_ned_m - self.start_z_ned_m
        m1 = self.end_vz_ned_m_s * dur
        h01 = -2 * tau**3 + 3 * tau**2
        h11 = tau**3 - tau**2
        z = self.start_z_ned_m + dz * h01 + m1 * h11
        vz = (dz * (-6 * tau**2 + 6 * tau) + m1 * (3 * tau**2 - 2 * tau)) / dur
        return z, vz


def _descent_to(
    cfg: ControlConfig, t_touch_s: float, start_z: float, deck_z: float, deck_vz: float
) -> Descent:
    end_z = deck_z - cfg.gear_height_m
    return Descent(
        t_touch_s=t_touch_s,
        start_z_ned_m=start_z,
        end_z_ned_m=end_z,
        end_vz_ned_m_s=deck_vz + cfg.planner_touchdown_speed_m_s,
        duration_s=max(end_z - start_z, 0.0) / cfg.planner_descent_speed_m_s,
    )


_CLEARANCE_M = 0.05  # the gear stays at least this far above the deck until the last margin before contact


def plan_touchdown(
    cfg: ControlConfig, prediction: DeckPrediction, t_s: float, start_z_ned_m: float, horizon_s: float
) -> Descent | None:
    """The touchdown to commit to at ``t_s`` from rest at ``start_z_ned_m``, or None when none of the
    prediction's times within ``horizon_s`` is feasible.

    A time t* is feasible when the descent onto the deck at t* (:class:`Descent`: mean speed
    ``planner_descent_speed_m_s``) can still start (t* - T >= t_s), the deck's vertical speed at t*
    is within ``planner_contact_deck_speed_max_m_s`` (a drone cannot meet a deck rising at 3 m/s
    softly), and the gear, waiting at ``start_z_ned_m`` and then descending, stays ``_CLEARANCE_M``
    above the predicted deck until ``planner_timing_margin_s`` before t* (a rising deck must meet
    neither the waiting drone nor the descent early). Each time
    is scored by the worst tilt (arccos(cos roll cos pitch)) within ``planner_timing_margin_s`` of it:
    the contact time is only tracked to about that. The earliest feasible time scoring at most
    ``planner_accept_tilt_deg`` wins; when none does, the feasible one of least score (deg) plus
    ``planner_wait_cost_deg_s`` times its wait.
    """
    times = prediction.times_s()
    dt = prediction.dt_s
    t_max = min(t_s + horizon_s, prediction.t_end_s)
    tilt = deck_tilt_rad(prediction.roll_rad, prediction.pitch_rad)
    half = max(round(cfg.planner_timing_margin_s / dt), 0)
    score = maximum_filter1d(tilt, size=2 * half + 1, mode="nearest") if half else tilt
    deck_z = prediction.z_ned_m
    deck_vz = np.gradient(deck_z, dt) if deck_z.size > 1 else np.zeros_like(deck_z)
    end_z = deck_z - cfg.gear_height_m
    start = times - np.maximum(end_z - start_z_ned_m, 0.0) / cfg.planner_descent_speed_m_s
    cheap = (
        (times >= t_s)
        & (times <= t_max)
        & (start >= t_s - 1e-9)
        & (np.abs(deck_vz) <= cfg.planner_contact_deck_speed_max_m_s)
        & (end_z > start_z_ned_m)
    )
    idx = np.flatnonzero(cheap)
    if not idx.size:
        return None
    accept = math.radians(cfg.planner_accept_tilt_deg)
    good = idx[score[idx] <= accept]  # in time order
    penalised = np.degrees(score[idx]) + cfg.planner_wait_cost_deg_s * (times[idx] - t_s)
    rest = idx[np.argsort(penalised, kind="stable")]
    for k in (*good, *rest):
        descent = _descent_to(cfg, float(times[k]), start_z_ned_m, float(deck_z[k]), float(deck_vz[k]))
        if _clears_deck(descent, t_s, times, deck_z, cfg, half):
            return descent
    return None


def _clears_deck(
    descent: Descent, t_s: float, times: FloatArray, deck_z: FloatArray, cfg: ControlConfig, half: int
) -> bool:
    """Whether the gear, waiting from ``t_s`` and then descending, stays above the predicted deck
    until the margin before contact."""
    lo = t_s
    hi = descent.t_touch_s - max(half, 1) * (times[1] - times[0] if times.size > 1 else 0.0)
    sel = (times >= lo) & (times <= hi)
    if not sel.any():
        return True
    z, _ = descent.sample(times[sel])
    gap = deck_z[sel] - cfg.gear_height_m - z
    return bool(np.all(gap >= _CLEARANCE_M))


def _descent_reference(setup: MpcSetup, refs: FloatArray, hz: HorizonData, descent: Descent) -> None:
    """Overwrite the z reference (in place) with the committed descent: at rest until it starts, the
    Hermite onto the deck, then sinking with the deck at ``planner_touchdown_speed_m_s`` relative to
    it, down to ``landing_sink_m`` below contact."""
    n_p = setup.horizon_steps
    cfg = setup.cfg
    t = hz.t_s
    z, vz = descent.sample(t)
    after = t > descent.t_touch_s
    sink = np.minimum(cfg.planner_touchdown_speed_m_s * (t - descent.t_touch_s), cfg.landing_sink_m)
    contact_z = hz.deck_z_ned_m - cfg.gear_height_m
    z = np.where(after, contact_z + sink, z)
    vz = np.where(
        after,
        hz.deck_vz_ned_m_s + np.where(sink < cfg.landing_sink_m, cfg.planner_touchdown_speed_m_s, 0.0),
        vz,
    )
    refs[Z, :n_p] = z
    refs[Z, n_p : 2 * n_p] = vz


def _descent_onto(
    cfg: ControlConfig, prediction: DeckPrediction, touch_s: float | None, start_z: float
) -> Descent | None:
    """The descent from rest at ``start_z`` onto the predicted deck at ``touch_s`` (None without one)."""
    if touch_s is None:
        return None
    deck_z, deck_vz = _deck_heave_at(prediction, touch_s)
    return _descent_to(cfg, touch_s, start_z, deck_z, deck_vz)


def _deck_heave_at(prediction: DeckPrediction, t_s: float) -> tuple[float, float]:
    """The predicted deck z (NED, m) at ``t_s`` and its rate (m/s, a central difference)."""
    half = 0.5 * prediction.dt_s
    z = prediction.sample(np.array([t_s - half, t_s, t_s + half]))[2]
    return float(z[1]), float(z[2] - z[0]) / prediction.dt_s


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
    if not landing_enabled and (reused := reused_plan_output(setup, state, s0, hz, t_s)) is not None:
        return replace(reused, state=replace(reused.state, touchdown_at_s=None, descent_start_z_ned_m=None))
    _, u_now = shifted_plan(setup, state, t_s)
    cfg = setup.cfg
    height_m = float(prediction.sample(np.array([t_s]))[2][0] - uav.pos_ned_m[2]) - cfg.gear_height_m
    touch, start_z = state.touchdown_at_s, state.descent_start_z_ned_m
    refs = references(setup, ref, hz, False, ref.yaw_rad)
    if not landing_enabled:
        touch = start_z = None  # a new landing commits afresh
    else:
        # wait at rest, no lower than the mission's waiting height over the mean predicted deck
        hold_z = float(np.mean(prediction.z_ned_m)) - ref.height_above_deck_m
        if start_z is None or (touch is not None and t_s > touch + _MISSED_S and height_m > 0.05):
            start_z, touch = min(float(uav.pos_ned_m[2]), hold_z), None  # after a miss: from here
        descent = _descent_onto(cfg, prediction, touch, start_z)
        if descent is None or t_s < descent.t_touch_s - descent.duration_s:
            # until the descent begins, choose afresh each step (shrinking horizon)
            start_z = min(start_z, hold_z)
            planned = plan_touchdown(cfg, prediction, t_s, start_z, horizon_s)
            touch = None if planned is None else planned.t_touch_s
            descent = _descent_onto(cfg, prediction, touch, start_z)
        if descent is None:  # nothing feasible in sight: hold
            refs[Z, : setup.horizon_steps] = start_z
            refs[Z, setup.horizon_steps : 2 * setup.horizon_steps] = 0.0
        else:
            _descent_reference(setup, refs, hz, descent)
    plan, cost = convex_plan(setup, s0, refs, u_now)
    return output_from_plan(
        setup,
        state,
        s0,
        plan,
        hz,
        t_s,
        cost,
        0.0,
        0,
        far=not landing_enabled,
        touchdown_at_s=touch,
        descent_start_z_ned_m=start_z,
    )
