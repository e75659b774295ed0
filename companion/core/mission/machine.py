"""The landing mission as a pure finite-state machine: ``step(status, input, cfg) -> MissionStep``.

One call per tick (the app calls it at the MPC rate). At most one transition per tick; every
transition carries a reason for the log. Thresholds come from ``[mission]``
(:class:`~companion.config.sections.mission.MissionConfig`), all with units.

Happy path::

    PREFLIGHT -> STANDBY -> (the operator engages, in the air, camera ready) SEARCH
    PREFLIGHT -> TAKEOFF (on the ground) | SEARCH (in the air)        with ``auto_engage``
    TAKEOFF -> SEARCH -> ALIGN -> GATHER -> LAND -> TOUCHDOWN -> DISARM -> DONE

Engaging: by default (``auto_engage`` off) the mission never arms and never takes off; PREFLIGHT
only waits for the autopilot (no timeout: the pilot may fly long before engaging). In STANDBY
it commands nothing; once the vehicle is airborne it streams hold (zero-velocity) setpoints, which
PX4 needs before it accepts OFFBOARD and ignores outside it. The operator engages by switching the
autopilot to OFFBOARD (its rising edge) or with the ground station's engage command (a new
``engage_count``); either takes the mission to SEARCH. The ground station's release command (a new
``release_count``) relinquishes like a pilot's switch away. After FAILSAFE or RELINQUISHED, once the
link is fresh and the autopilot is out of OFFBOARD, the mission waits in STANDBY again: it takes
control back only on a new engage, never by itself. With ``auto_engage`` (simulation) these
states are final.

Approach from downwind (``wind.approach_from_downwind``, the pipeline giving the approach point in
the input): ALIGN first makes for a point ``wind.approach_offset_m`` downwind of the pad, then
tracks the pad itself, coming in with the wind on the nose (an overshoot ends upwind, where leaning
less corrects it); a drone already that far downwind goes straight to the pad.

Aborts, checked before the state's own logic, in this order:

1. link lost in a commanding state (HEARTBEAT older than ``heartbeat_timeout_s``, or telemetry
   older than ``link_loss_timeout_s``, PX4's COM_OF_LOSS_T: a shorter stall of ours or of the
   link is one the autopilot rides out too) -> FAILSAFE: stop the stream, command nothing, let the
   autopilot's failsafe act (PX4 leaves OFFBOARD when the setpoints stop).
2. the autopilot left OFFBOARD after it had been in it (a pilot or the autopilot overriding us),
   or the ground station released us -> RELINQUISHED: command nothing (a release while the
   autopilot is still in OFFBOARD asks it to hold first).
3. low battery -> LAND_NOW (AUTO.LAND where we are); already descending on the pad (LAND,
   TOUCHDOWN) the descent goes on with J2 off, so it touches down now.
4. MPC failed, or overran ``mpc_overrun_limit`` iterations in a row, while it steers (ALIGN, GATHER,
   LAND; REACQUIRE with ``reacquire_track_pad``) -> HOLD (zero velocity) until healthy for
   ``mpc_recover_s`` -> ALIGN; at most ``max_mpc_faults`` times. The MPC does not run in HOLD: no
   new fault (IDLE or OK) for ``mpc_recover_s`` counts as healthy.

State-specific retries (each spends one of a bounded budget; an exhausted budget is ABORTED):

- pad lost during descent (above ``blind_height_m``) for ``pad_lost_descent_s``, or drifted more
  than ``land_offset_max_m`` off it -> REACQUIRE (at most ``max_reacquire``): climb back to hover
  height, then ALIGN, or SEARCH when the pad is still not seen; a loss the drone's lean explains
  (``MissionInput.pad_lost_grace_s``, ``wind.lean_ride_out_s``) may last that long instead, here
  and in ALIGN and GATHER;
- confidence lost during descent for ``confidence_lost_s`` -> GATHER (at most
  ``max_confidence_drops``).

Exhausted retries and timeouts -> ABORTED (airborne: AUTO.LOITER; on the ground: disarm).

Resuming a descent from REACQUIRE (``reacquire_resume``): the pad is mostly lost low over it,
where the camera's view is smallest, and the climb usually brings it back within a second. With
the pad seen without a break (observations within ``reacquire_seen_age_s``), within
``reacquire_resume_offset_m`` and ``land_speed_max_m_s``, and the predictor trusted, for
``reacquire_resume_s`` -> LAND again directly; back at hover height with the predictor still
trusted -> GATHER (its landing gate decides). These are the landing gate's own conditions (the
offset tighter), so a descent always needs a trusted predictor and a centred, slow drone over a pad
in view; a resumed descent is the same attempt (it moves neither ``attempts`` nor ``land_gate_s``).

Heave-aware waiting (:func:`waiting_height_m`): every height the mission waits at — hover height in
ALIGN and GATHER, the J2-off wait in LAND, the reacquire climb — is raised to at least
``heave_clearance_m`` above ``heave_envelope_sigmas`` standard deviations of the observed heave,
measured above the mean deck over ``heave_window_s`` (``MissionInput.heave_std_m`` and
``height_above_deck_mean_m``); while waiting the controller holds that height over the mean deck
instead of following the heave (:mod:`companion.core.pipeline`). On a still deck the configured
heights stand.

With ``reacquire_track_pad`` the climb goes straight up until ``land_wait_height_m`` above the pad
(a heaving deck must not meet the jerk-limited MPC's first climb), then the MPC tracks the pad's
last filtered position at hover height with J2 off, so the wind does not carry the drone off the
pad while it climbs; the MPC checks (rule 4) then apply in REACQUIRE too.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

from companion.config.sections.mission import MissionConfig
from companion.core.mission.records import (
    Landed,
    MissionCommand,
    MissionInput,
    MissionState,
    MissionStatus,
    MissionStep,
    ModeRequest,
    MpcHealth,
    Outcome,
    Reference,
    Transition,
)

__all__ = ["approach_target_offset_ne_m", "command_for", "initial_status", "step", "waiting_height_m"]

S = MissionState
_Decision = tuple[MissionState, str] | None
_Handler = Callable[[MissionStatus, MissionInput, MissionConfig], tuple[MissionStatus, _Decision]]

_COMMANDING = frozenset(s for s in MissionState if s.commanding)
_AIRBORNE_NOT_LANDING = frozenset({S.TAKEOFF, S.SEARCH, S.ALIGN, S.GATHER, S.REACQUIRE, S.HOLD})
_MPC_STEERS = frozenset({S.ALIGN, S.GATHER, S.LAND})
_REENGAGEABLE = frozenset({S.FAILSAFE, S.RELINQUISHED})
_OUTCOMES = {
    S.FAILSAFE: Outcome.FAILSAFE,
    S.ABORTED: Outcome.ABORTED,
    S.RELINQUISHED: Outcome.RELINQUISHED,
}


def initial_status(t_s: float) -> MissionStatus:
    """The mission before its first tick."""
    return MissionStatus(state=S.PREFLIGHT, entered_s=t_s, started_s=t_s)


def step(status: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> MissionStep:
    """Advance the mission by one tick. Pure: the same status and input give the same step."""
    status = _remember(status, inp)
    decision: _Decision = None
    if not status.state.terminal:
        decision = _global_checks(status, inp, cfg)
        if decision is None:
            status, decision = _HANDLERS[status.state](status, inp, cfg)
    elif status.state in _REENGAGEABLE and not cfg.auto_engage:
        decision = _standby_again(status, inp, cfg)
    transitions: tuple[Transition, ...] = ()
    if decision is not None and decision[0] is not status.state:
        from_state = status.state
        status, reason = _enter(status, decision[0], decision[1], inp, cfg)
        transitions = (Transition(t_s=inp.t_s, from_state=from_state, to_state=status.state, reason=reason),)
    command = command_for(status, inp, cfg)
    return MissionStep(status=_seen(status, inp), command=command, transitions=transitions)


# -- bookkeeping ---------------------------------------------------------------------------------
def _remember(status: MissionStatus, inp: MissionInput) -> MissionStatus:
    changes: dict[str, Any] = {}
    if inp.offboard and not status.offboard_seen and status.state in _COMMANDING:
        changes["offboard_seen"] = True
    alt = inp.alt_m
    if inp.height_above_pad_m is not None and alt is not None and inp.pad_obs_age_s < 1.0:
        changes["pad_alt_m"] = alt - inp.height_above_pad_m
    return dataclasses.replace(status, **changes) if changes else status


def _seen(status: MissionStatus, inp: MissionInput) -> MissionStatus:
    """The status remembering this tick's OFFBOARD flag and operator commands (acted on or not)."""
    seen = (inp.offboard, inp.engage_count, inp.release_count)
    if seen == (status.offboard_last, status.engages_seen, status.releases_seen):
        return status
    return dataclasses.replace(
        status, offboard_last=inp.offboard, engages_seen=inp.engage_count, releases_seen=inp.release_count
    )


def _with_timer(status: MissionStatus, holds: bool, t_s: float) -> MissionStatus:
    """Start the state's condition timer when ``holds`` begins; clear it when it stops holding."""
    if holds and status.timer_s is None:
        return dataclasses.replace(status, timer_s=t_s)
    if not holds and status.timer_s is not None:
        return dataclasses.replace(status, timer_s=None)
    return status


def _held_for(status: MissionStatus, t_s: float) -> float:
    return 0.0 if status.timer_s is None else t_s - status.timer_s


def _retry_budget(status: MissionStatus, to: MissionState, cfg: MissionConfig) -> tuple[str, int] | None:
    """The counter (and its limit) that entering ``to`` from ``status.state`` spends, if any."""
    if to is S.REACQUIRE:
        return "reacquires", cfg.max_reacquire
    if to is S.GATHER and status.state is S.LAND:
        return "confidence_drops", cfg.max_confidence_drops
    if to is S.HOLD:
        return "mpc_faults", cfg.max_mpc_faults
    return None


def _enter(
    status: MissionStatus, to: MissionState, reason: str, inp: MissionInput, cfg: MissionConfig
) -> tuple[MissionStatus, str]:
    """The status on entering ``to``: counters, retry limits (which may turn it into ABORTED)."""
    t = inp.t_s
    changes: dict[str, Any] = {}
    budget = _retry_budget(status, to, cfg)
    if budget is not None:
        counter, limit = budget
        used = getattr(status, counter)
        if used >= limit:
            to, reason = S.ABORTED, f"{reason}; {counter} retries exhausted ({used} of {limit})"
        else:
            changes[counter] = used + 1
    elif to is S.LAND and status.state not in (S.TOUCHDOWN, S.REACQUIRE):  # those resume an attempt
        changes["attempts"] = status.attempts + 1
        changes["land_gate_s"] = t
    elif to is S.TOUCHDOWN and status.touchdown_s is None:
        changes["touchdown_s"] = t
    if to is S.STANDBY:
        changes["offboard_seen"] = False  # a new engage starts a new hand-over
    if to is S.ALIGN:
        changes["approach_done"] = False  # every ALIGN comes in from downwind again
    if to is S.DONE:
        changes["outcome"] = Outcome.EMERGENCY_LANDED if status.state is S.LAND_NOW else Outcome.LANDED
    elif to in _OUTCOMES:
        changes["outcome"] = _OUTCOMES[to]
    new = dataclasses.replace(status, state=to, entered_s=t, timer_s=None, **changes)
    return new, reason


# -- checks before each state's own logic ---------------------------------------------------------
def _global_checks(status: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> _Decision:
    for check in (_link_check, _battery_check, _mpc_check):
        decision = check(status, inp, cfg)
        if decision is not None:
            return decision
    return None


def _link_check(status: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> _Decision:
    if status.state not in _COMMANDING:
        return None
    if inp.heartbeat_age_s > cfg.heartbeat_timeout_s:
        return S.FAILSAFE, (
            f"link lost: no HEARTBEAT for {inp.heartbeat_age_s:.2f} s "
            f"(heartbeat_timeout_s={cfg.heartbeat_timeout_s:g}); autopilot failsafe in charge"
        )
    if inp.telemetry_age_s > cfg.link_loss_timeout_s:
        return S.FAILSAFE, (
            f"link lost: telemetry {inp.telemetry_age_s:.2f} s old "
            f"(link_loss_timeout_s={cfg.link_loss_timeout_s:g}); autopilot failsafe in charge"
        )
    if inp.release_count > status.releases_seen:
        return S.RELINQUISHED, "released by the ground station: not commanding"
    if status.offboard_seen and not inp.offboard and status.state is not S.DISARM:
        return S.RELINQUISHED, "autopilot left OFFBOARD (pilot or failsafe override): not commanding"
    return None


def _battery_check(status: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> _Decision:
    if status.state in _AIRBORNE_NOT_LANDING and _battery_low(inp, cfg):
        return S.LAND_NOW, (
            f"battery {inp.battery_frac:.0%} below battery_land_frac={cfg.battery_land_frac:.0%}: land now"
        )
    return None


def _mpc_check(status: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> _Decision:
    steers = status.state in _MPC_STEERS or (status.state is S.REACQUIRE and cfg.reacquire_track_pad)
    if not steers:
        return None
    if inp.mpc is MpcHealth.FAILED:
        return S.HOLD, "MPC failed: holding position"
    if inp.mpc_consecutive_overruns >= cfg.mpc_overrun_limit:
        return S.HOLD, (
            f"MPC over budget {inp.mpc_consecutive_overruns} iterations in a row "
            f"(mpc_overrun_limit={cfg.mpc_overrun_limit}): holding position"
        )
    return None


def _battery_low(inp: MissionInput, cfg: MissionConfig) -> bool:
    return inp.battery_frac is not None and inp.battery_frac < cfg.battery_land_frac


def _not_ready(inp: MissionInput, cfg: MissionConfig) -> list[str]:
    problems = []
    if inp.heartbeat_age_s > cfg.heartbeat_timeout_s:
        problems.append(f"no HEARTBEAT for {inp.heartbeat_age_s:.2f} s")
    if inp.uav is None or inp.telemetry_age_s > cfg.telemetry_timeout_s:
        problems.append(f"telemetry {inp.telemetry_age_s:.2f} s old")
    if inp.frame_age_s > cfg.frame_timeout_s:
        problems.append(f"no camera frame for {inp.frame_age_s:.2f} s")
    if _battery_low(inp, cfg):
        problems.append(f"battery {inp.battery_frac:.0%} below {cfg.battery_land_frac:.0%}")
    return problems


def _pad_seen(inp: MissionInput, within_s: float) -> bool:
    return inp.pad_obs_age_s <= within_s and inp.height_above_pad_m is not None


def _lost_limit_s(inp: MissionInput, configured_s: float) -> float:
    """How long a pad loss may last before the state gives up on it: the configured limit, or the
    input's grace (a loss the drone's lean explains, ``wind.lean_ride_out_s``) when that is longer."""
    return max(configured_s, inp.pad_lost_grace_s)


def _height_estimate(status: MissionStatus, inp: MissionInput) -> float | None:
    """Height above the pad: observed, else altitude minus the pad's last known altitude."""
    if inp.height_above_pad_m is not None:
        return inp.height_above_pad_m
    alt = inp.alt_m
    if alt is None or status.pad_alt_m is None:
        return None
    return alt - status.pad_alt_m


def _centred(inp: MissionInput, offset_m: float, speed_m_s: float) -> bool:
    return (
        inp.pad_offset_horiz_m is not None
        and inp.pad_rel_speed_horiz_m_s is not None
        and inp.pad_offset_horiz_m <= offset_m
        and inp.pad_rel_speed_horiz_m_s <= speed_m_s
    )


def waiting_height_m(configured_m: float, inp: MissionInput, cfg: MissionConfig) -> float:
    """A waiting height raised above the deck's heave envelope: at least ``heave_clearance_m`` above
    ``heave_envelope_sigmas`` standard deviations of the observed heave (the height is above the
    window's mean pad height). A deck heaving 1.4 m (sigma) rises ~4 m at its crests: a drone waiting
    3 m above the mean deck is hit before any landing gate, and the drone's vertical speed limits
    (PX4 MPC_Z_VEL_MAX_UP/DN) do not let it follow a deck moving at 3 m/s. Until ``heave_settle_s``
    of observations have measured the heave, at least ``heave_std_prior_m`` is assumed."""
    if cfg.heave_envelope_sigmas <= 0.0:
        return configured_m
    std_m = inp.heave_std_m
    if inp.heave_observed_s < cfg.heave_settle_s:  # not measured yet: assume at least the prior
        std_m = max(std_m, cfg.heave_std_prior_m)
    return max(configured_m, cfg.heave_clearance_m + cfg.heave_envelope_sigmas * std_m)


def _waiting_height_now(inp: MissionInput) -> float | None:
    """The height the waiting states hold: above the mean deck, else above the filtered pad."""
    return (
        inp.height_above_deck_mean_m if inp.height_above_deck_mean_m is not None else inp.height_above_pad_m
    )


# -- the states -----------------------------------------------------------------------------------
def _preflight(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    if not cfg.auto_engage:  # waiting costs nothing: STANDBY once the autopilot is heard
        link_up = inp.heartbeat_age_s <= cfg.heartbeat_timeout_s and inp.uav is not None
        if not link_up or inp.telemetry_age_s > cfg.telemetry_timeout_s:
            return st, None
        airborne = inp.landed is Landed.IN_AIR
        where = "in the air" if airborne else "on the ground (never arming)"
        return st, (S.STANDBY, f"autopilot heard {where}: waiting for the operator to engage")
    problems = _not_ready(inp, cfg)
    if problems:
        waited = inp.t_s - st.entered_s
        if waited > cfg.preflight_timeout_s:
            return st, (S.ABORTED, f"preflight not passed after {waited:.1f} s: " + "; ".join(problems))
        return st, None
    if inp.landed is Landed.ON_GROUND or (inp.landed is Landed.UNKNOWN and not inp.armed):
        return st, (S.TAKEOFF, "preflight passed on the ground: arm in OFFBOARD and take off")
    return st, (S.SEARCH, "preflight passed in the air: taking over")


def _standby(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    by_command = inp.engage_count > st.engages_seen
    by_switch = inp.offboard and not st.offboard_last
    if not (by_command or by_switch) or inp.landed is not Landed.IN_AIR or _not_ready(inp, cfg):
        return st, None  # engaging needs a vehicle in the air and a companion ready to fly
    how = "the ground station's engage command" if by_command else "the pilot's switch to OFFBOARD"
    return st, (S.SEARCH, f"engaged by {how}: taking over")


def _standby_again(status: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> _Decision:
    """After FAILSAFE or RELINQUISHED: wait for a new engage once the link is fresh and the
    autopilot is out of OFFBOARD (so nothing we stream steers it before the operator says so)."""
    fresh = inp.heartbeat_age_s <= cfg.heartbeat_timeout_s and inp.telemetry_age_s <= cfg.telemetry_timeout_s
    if not fresh or inp.offboard:
        return None
    return S.STANDBY, f"after {status.state.value}: waiting for the operator to engage again"


def _takeoff(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    alt = inp.alt_m
    if alt is not None and alt >= cfg.takeoff_alt_m and inp.landed is not Landed.ON_GROUND:
        return st, (S.SEARCH, f"took off: altitude {alt:.2f} m >= takeoff_alt_m={cfg.takeoff_alt_m:g}")
    if inp.t_s - st.entered_s > cfg.takeoff_timeout_s:
        return st, (
            S.ABORTED,
            f"take-off did not reach {cfg.takeoff_alt_m:g} m in {cfg.takeoff_timeout_s:g} s",
        )
    return st, None


def _search(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    if _pad_seen(inp, cfg.pad_lost_align_s):
        return st, (S.ALIGN, f"pad seen {inp.height_above_pad_m:.2f} m below: aligning")
    if inp.t_s - st.entered_s > cfg.search_timeout_s:
        return st, (S.ABORTED, f"pad not found in search_timeout_s={cfg.search_timeout_s:g} s")
    return st, None


def _approach_leg(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> MissionStatus:
    """ALIGN's approach from downwind: over once the drone is at least as far downwind of the pad
    as the approach point (``inp.approach_offset_ne_m``) less ``align_offset_m``, whichever side it
    came from; from then on ALIGN tracks the pad itself, into the wind. Without an approach point
    (light air, the approach off, or the wind not yet observed) there is no leg, and the leg begins
    when a point appears."""
    point, rel = inp.approach_offset_ne_m, inp.uav_from_pad_ne_m
    if st.approach_done or point is None or rel is None:
        return st  # no point yet (the observer may not have seen the wind yet): nothing latched
    dist = math.hypot(*point)
    if dist > 0.0 and (rel[0] * point[0] + rel[1] * point[1]) / dist < dist - cfg.align_offset_m:
        return st  # still upwind of the approach point: keep going there
    return dataclasses.replace(st, approach_done=True)


def approach_target_offset_ne_m(status: MissionStatus, inp: MissionInput) -> tuple[float, float]:
    """Where TRACK_PAD aims relative to the pad (north, east; m): the approach point during ALIGN's
    approach leg, the pad itself otherwise."""
    point = inp.approach_offset_ne_m
    if status.state is not S.ALIGN or status.approach_done or point is None:
        return 0.0, 0.0
    return point


def _align(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    if not _pad_seen(inp, _lost_limit_s(inp, cfg.pad_lost_align_s)):
        return st, (S.SEARCH, f"pad lost for {inp.pad_obs_age_s:.2f} s while aligning: searching")
    st = _approach_leg(st, inp, cfg)
    h = _waiting_height_now(inp)
    aligned = (
        (st.approach_done or inp.approach_offset_ne_m is None)
        and _centred(inp, cfg.align_offset_m, cfg.align_speed_m_s)
        and h is not None
        and abs(h - waiting_height_m(cfg.hover_height_m, inp, cfg)) <= cfg.align_height_tol_m
    )
    st = _with_timer(st, aligned, inp.t_s)
    if aligned and _held_for(st, inp.t_s) >= cfg.align_settle_s:
        reason = (
            f"aligned {inp.pad_offset_horiz_m:.2f} m off the pad at {h:.2f} m for "
            f"{cfg.align_settle_s:g} s: gathering deck motion"
        )
        return st, (S.GATHER, reason)
    return st, None


def _gather(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    if not _pad_seen(inp, _lost_limit_s(inp, cfg.pad_lost_align_s)):
        return st, (S.SEARCH, f"pad lost for {inp.pad_obs_age_s:.2f} s while gathering: searching")
    if inp.predictor_confident and _centred(inp, cfg.land_offset_max_m, cfg.land_speed_max_m_s):
        reason = (
            f"predictor confident (skill {inp.predictor_skill_rad:.3f} rad), "
            f"{inp.pad_offset_horiz_m:.2f} m off the pad: landing with J2"
        )
        return st, (S.LAND, reason)
    return st, None


def _land(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    if inp.landed is Landed.ON_GROUND:
        return st, (S.TOUCHDOWN, "autopilot reports ground contact")
    h = _height_estimate(st, inp)
    committed = h is not None and h <= cfg.blind_height_m
    if committed:
        return st, None  # too close to see the pad or to climb away: finish the landing
    if inp.pad_obs_age_s > _lost_limit_s(inp, cfg.pad_lost_descent_s):
        return st, (S.REACQUIRE, f"pad lost for {inp.pad_obs_age_s:.2f} s during descent: climbing back")
    offset = inp.pad_offset_horiz_m
    if offset is not None and offset > cfg.land_offset_max_m + inp.drift_allowance_m:
        reason = (
            f"drifted {offset:.2f} m off the pad (land_offset_max_m={cfg.land_offset_max_m:g}"
            f"{_allowance_text(inp)}): climb back"
        )
        return st, (S.REACQUIRE, reason)
    st = _with_timer(st, not inp.predictor_confident, inp.t_s)
    if not inp.predictor_confident and _held_for(st, inp.t_s) >= cfg.confidence_lost_s:
        reason = (
            f"predictor not confident for {cfg.confidence_lost_s:g} s "
            f"(skill {inp.predictor_skill_rad:.3f} rad): back to waiting"
        )
        return st, (S.GATHER, reason)
    return st, None


def _allowance_text(inp: MissionInput) -> str:
    """The wind's drift allowance for a reason text ('' without one: the text as it always was)."""
    return f" + wind allowance {inp.drift_allowance_m:.2f} m" if inp.drift_allowance_m > 0.0 else ""


def _reacquire_target_alt(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> float | None:
    if st.pad_alt_m is None:
        return None
    return st.pad_alt_m + waiting_height_m(cfg.hover_height_m, inp, cfg) - cfg.align_height_tol_m


def _reacquire(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    steady = (
        cfg.reacquire_resume
        and _pad_seen(inp, cfg.reacquire_seen_age_s)
        and inp.predictor_confident
        and _centred(inp, cfg.reacquire_resume_offset_m, cfg.land_speed_max_m_s)
    )
    st = _with_timer(st, steady, inp.t_s)
    if steady and _held_for(st, inp.t_s) >= cfg.reacquire_resume_s:
        reason = (
            f"pad back in view for {cfg.reacquire_resume_s:g} s, {inp.pad_offset_horiz_m:.2f} m off it, "
            f"predictor confident (skill {inp.predictor_skill_rad:.3f} rad): resuming the descent"
        )
        return st, (S.LAND, reason)
    target = _reacquire_target_alt(st, inp, cfg)
    alt = inp.alt_m
    high_enough = target is None or (alt is not None and alt >= target)
    if high_enough and _pad_seen(inp, cfg.pad_lost_descent_s):
        if cfg.reacquire_resume and inp.predictor_confident:  # GATHER's landing gate decides
            return st, (S.GATHER, "pad reacquired at hover height, predictor still confident: to the gate")
        return st, (S.ALIGN, "pad reacquired at hover height")
    if high_enough:
        return st, (S.SEARCH, "back at hover height without the pad: searching")
    if inp.t_s - st.entered_s > cfg.takeoff_timeout_s:
        return st, (S.SEARCH, f"could not climb back in {cfg.takeoff_timeout_s:g} s: searching")
    return st, None


def _touchdown(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    if inp.landed is Landed.IN_AIR:
        return st, (S.LAND, "lifted off again after contact: landing continues")
    on_ground = inp.landed is Landed.ON_GROUND
    st = _with_timer(st, on_ground, inp.t_s)
    if on_ground and _held_for(st, inp.t_s) >= cfg.touchdown_confirm_s:
        return st, (S.DISARM, f"touchdown confirmed for {cfg.touchdown_confirm_s:g} s: disarming")
    return st, None


def _disarm(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    if not inp.armed:
        return st, (S.DONE, "disarmed on the pad")
    if inp.t_s - st.entered_s > cfg.disarm_timeout_s:
        return st, (S.ABORTED, f"still armed {cfg.disarm_timeout_s:g} s after asking to disarm")
    return st, None


def _hold(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    # IDLE counts as healthy: the MPC is not run while holding, and a fault that does not repeat
    # for mpc_recover_s (load spike, one bad solve) should not end the flight; if it comes back
    # after resuming, the next HOLD spends another of max_mpc_faults
    healthy = inp.mpc is not MpcHealth.FAILED and inp.mpc_consecutive_overruns == 0
    st = _with_timer(st, healthy, inp.t_s)
    if healthy and _held_for(st, inp.t_s) >= cfg.mpc_recover_s:
        return st, (S.ALIGN, f"MPC healthy for {cfg.mpc_recover_s:g} s: aligning again")
    if inp.t_s - st.entered_s > cfg.mpc_recover_timeout_s:
        return st, (
            S.ABORTED,
            f"MPC not healthy within mpc_recover_timeout_s={cfg.mpc_recover_timeout_s:g} s",
        )
    return st, None


def _land_now(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    if inp.landed is Landed.ON_GROUND and not inp.armed:
        return st, (S.DONE, "autopilot landed and disarmed")
    return st, None


def _terminal(st: MissionStatus, inp: MissionInput, cfg: MissionConfig) -> tuple[MissionStatus, _Decision]:
    return st, None


_HANDLERS: dict[MissionState, _Handler] = {
    S.PREFLIGHT: _preflight,
    S.STANDBY: _standby,
    S.TAKEOFF: _takeoff,
    S.SEARCH: _search,
    S.ALIGN: _align,
    S.GATHER: _gather,
    S.LAND: _land,
    S.REACQUIRE: _reacquire,
    S.TOUCHDOWN: _touchdown,
    S.DISARM: _disarm,
    S.HOLD: _hold,
    S.LAND_NOW: _land_now,
    S.DONE: _terminal,
    S.FAILSAFE: _terminal,
    S.ABORTED: _terminal,
    S.RELINQUISHED: _terminal,
}


# -- what each state asks for ---------------------------------------------------------------------
def _offboard(
    reference: Reference,
    *,
    want_armed: bool | None = None,
    j2_enabled: bool = False,
    height_above_pad_m: float = 0.0,
    climb_rate_m_s: float = 0.0,
    descent_rate_m_s: float = 0.0,
    keep_station: bool = False,
) -> MissionCommand:
    return MissionCommand(
        reference=reference,
        stream=True,
        want_mode=ModeRequest.OFFBOARD,
        want_armed=want_armed,
        j2_enabled=j2_enabled,
        height_above_pad_m=height_above_pad_m,
        climb_rate_m_s=climb_rate_m_s,
        descent_rate_m_s=descent_rate_m_s,
        keep_station=keep_station,
    )


_SILENT = MissionCommand(reference=Reference.NONE, stream=False, want_mode=ModeRequest.NONE, want_armed=None)


def command_for(  # noqa: PLR0911, PLR0912  (one branch per state: it reads as the table it is)
    status: MissionStatus, inp: MissionInput, cfg: MissionConfig
) -> MissionCommand:
    """The command of ``status.state`` given this tick's input."""
    state = status.state
    alt = inp.alt_m
    if state is S.TAKEOFF:
        return _offboard(
            Reference.CLIMB, climb_rate_m_s=cfg.climb_rate_m_s, want_armed=True, keep_station=True
        )
    if state is S.SEARCH:  # hold the spot the search began at: the pad was last seen near it
        if alt is not None and alt >= cfg.search_alt_max_m:
            return _offboard(Reference.STOP, keep_station=True)
        return _offboard(Reference.CLIMB, climb_rate_m_s=cfg.climb_rate_m_s, keep_station=True)
    if state in (S.ALIGN, S.GATHER):
        return _offboard(
            Reference.TRACK_PAD, height_above_pad_m=waiting_height_m(cfg.hover_height_m, inp, cfg)
        )
    if state is S.LAND:
        if _battery_low(inp, cfg):  # land now: no waiting for a level deck
            if cfg.battery_land_j2:  # MPC-NE's own descent, J2 on, without the descent gate
                return dataclasses.replace(
                    _offboard(Reference.LAND_ON_PAD, j2_enabled=True, height_above_pad_m=0.0),
                    gate_descent=False,
                )
            return _offboard(Reference.LAND_ON_PAD, j2_enabled=False, height_above_pad_m=0.0)
        # the height is what the controller tracks if J2 is switched off below us (the pipeline
        # does so on any tick the predictor is not confident): wait there rather than dive
        wait_m = waiting_height_m(cfg.land_wait_height_m, inp, cfg)
        return _offboard(Reference.LAND_ON_PAD, j2_enabled=True, height_above_pad_m=wait_m)
    if state is S.REACQUIRE:
        h = _height_estimate(status, inp)
        # near the deck straight up first (a heaving deck must not catch the jerk-limited MPC climb),
        # then back over the pad's last known position, up to hover height
        if (
            cfg.reacquire_track_pad
            and h is not None
            and h >= waiting_height_m(cfg.land_wait_height_m, inp, cfg)
        ):
            return _offboard(
                Reference.TRACK_PAD, height_above_pad_m=waiting_height_m(cfg.hover_height_m, inp, cfg)
            )
        target = _reacquire_target_alt(status, inp, cfg)
        if target is not None and alt is not None and alt >= target:
            return _offboard(Reference.STOP, keep_station=True)
        return _offboard(Reference.CLIMB, climb_rate_m_s=cfg.climb_rate_m_s, keep_station=True)
    if state is S.TOUCHDOWN:
        return _offboard(Reference.PRESS_DOWN, descent_rate_m_s=cfg.touchdown_descent_m_s)
    if state is S.DISARM:
        return _offboard(Reference.PRESS_DOWN, descent_rate_m_s=cfg.touchdown_descent_m_s, want_armed=False)
    if state is S.HOLD:
        return _offboard(Reference.STOP)
    if state is S.STANDBY:  # hold setpoints once airborne, so the pilot can switch to OFFBOARD
        if inp.landed is Landed.IN_AIR:
            return MissionCommand(
                reference=Reference.STOP, stream=True, want_mode=ModeRequest.NONE, want_armed=None
            )
        return _SILENT
    if state is S.RELINQUISHED and inp.offboard:  # released while in OFFBOARD: hand it a hold
        return dataclasses.replace(_SILENT, want_mode=ModeRequest.HOLD)
    if state is S.LAND_NOW:
        return dataclasses.replace(_SILENT, want_mode=ModeRequest.LAND)
    if state is S.ABORTED:
        if inp.landed is Landed.ON_GROUND:
            return dataclasses.replace(_SILENT, want_armed=False)
        return dataclasses.replace(_SILENT, want_mode=ModeRequest.HOLD)
    return _SILENT  # PREFLIGHT, DONE, FAILSAFE, RELINQUISHED out of OFFBOARD
