"""The landing mission state machine: the happy path, every abort path, and invariants."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.sections.mission import MissionConfig
from companion.core.mission import (
    Landed,
    MissionCommand,
    MissionInput,
    MissionInputError,
    MissionState,
    MissionStatus,
    MissionStep,
    ModeRequest,
    MpcHealth,
    Outcome,
    Reference,
    initial_status,
    step,
)
from companion.core.records import UavState

S = MissionState
SILENT = MissionCommand(reference=Reference.NONE, stream=False, want_mode=ModeRequest.NONE, want_armed=None)
CFG = MissionConfig(auto_engage=True)  # the machine's flight logic, engaging by itself
PILOT = MissionConfig()  # the default: the operator engages
DT = 0.05  # 20 Hz ticks


def _uav(alt_m: float) -> UavState:
    return UavState(t_s=0.0, pos_ned_m=(0.0, 0.0, -alt_m), vel_ned_m_s=(0.0, 0.0, 0.0), roll_rad=0.0,
                    pitch_rad=0.0, yaw_rad=0.0)  # fmt: skip


class Flight:
    """Drives the machine tick by tick from a healthy default input; ``world`` fields are sticky."""

    def __init__(self, cfg: MissionConfig = CFG, **world: Any) -> None:
        self.cfg = cfg
        self.t_s = 0.0
        self.status: MissionStatus = initial_status(0.0)
        self.log: list[MissionStep] = []
        self.world: dict[str, Any] = {
            "heartbeat_age_s": 0.1,
            "telemetry_age_s": 0.02,
            "frame_age_s": 0.03,
            "alt_m": 0.0,
            "armed": False,
            "offboard": False,
            "landed": Landed.ON_GROUND,
            "pad_obs_age_s": math.inf,
            "height_above_pad_m": None,
            "pad_offset_horiz_m": None,
            "pad_rel_speed_horiz_m_s": None,
            "predictor_confident": False,
            "mpc": MpcHealth.OK,
            "battery_frac": 0.9,
            "heave_observed_s": 60.0,  # a still deck, measured
        } | world

    def set(self, **changes: Any) -> None:
        self.world |= changes

    def over_pad(self, height_m: float, offset_m: float = 0.1, speed_m_s: float = 0.05) -> None:
        """The pad in view ``height_m`` below a drone flying at pad altitude 0 + height_m."""
        self.set(alt_m=height_m, pad_obs_age_s=0.03, height_above_pad_m=height_m,
                 pad_offset_horiz_m=offset_m, pad_rel_speed_horiz_m_s=speed_m_s)  # fmt: skip

    def lose_pad(self, age_s: float) -> None:
        self.set(pad_obs_age_s=age_s, height_above_pad_m=None, pad_offset_horiz_m=None,
                 pad_rel_speed_horiz_m_s=None)  # fmt: skip

    def tick(self, n: int = 1) -> MissionStep:
        for _ in range(n):
            self.t_s += DT
            w = dict(self.world)
            alt = w.pop("alt_m")
            out = step(self.status, MissionInput(t_s=self.t_s, uav=_uav(alt), **w), self.cfg)
            self.status = out.status
            self.log.append(out)
        return self.log[-1]

    def run_until(self, state: MissionState, max_s: float = 60.0) -> MissionStep:
        for _ in range(int(max_s / DT)):
            out = self.tick()
            if out.status.state is state:
                return out
        raise AssertionError(f"never reached {state} in {max_s} s; now {self.status.state}: {self.reasons()}")

    def states(self) -> list[MissionState]:
        seq = [S.PREFLIGHT]
        for out in self.log:
            seq.extend(t.to_state for t in out.transitions)
        return seq

    def reasons(self) -> list[str]:
        return [t.reason for out in self.log for t in out.transitions]


def _airborne_in_gather() -> Flight:
    f = Flight(landed=Landed.IN_AIR, armed=True, offboard=True)
    f.over_pad(CFG.hover_height_m)
    f.run_until(S.GATHER)
    return f


def _descending() -> Flight:
    f = _airborne_in_gather()
    f.set(predictor_confident=True)
    f.run_until(S.LAND)
    f.over_pad(2.0)
    f.tick()
    return f


def test_happy_path_from_the_ground_to_disarmed_on_the_pad() -> None:
    f = Flight()
    out = f.tick()
    assert out.status.state is S.TAKEOFF
    cmd = out.command
    assert (cmd.reference, cmd.stream, cmd.want_mode, cmd.want_armed) == (
        Reference.CLIMB, True, ModeRequest.OFFBOARD, True,
    )  # fmt: skip
    assert cmd.climb_rate_m_s == CFG.climb_rate_m_s
    f.set(armed=True, offboard=True, landed=Landed.IN_AIR, alt_m=CFG.takeoff_alt_m + 0.1)
    assert f.tick().status.state is S.SEARCH
    assert f.tick().command.reference is Reference.CLIMB
    f.over_pad(CFG.hover_height_m)
    out = f.tick()
    assert out.status.state is S.ALIGN
    assert (out.command.reference, out.command.height_above_pad_m) == (
        Reference.TRACK_PAD,
        CFG.hover_height_m,
    )
    out = f.run_until(S.GATHER)
    assert out.status.entered_s - f.log[-2].status.entered_s >= CFG.align_settle_s - 1e-9
    f.tick(20)
    assert f.status.state is S.GATHER  # waits until the predictor is confident
    f.set(predictor_confident=True)
    out = f.tick()
    assert out.status.state is S.LAND
    assert (out.command.reference, out.command.j2_enabled) == (Reference.LAND_ON_PAD, True)
    # should J2 be switched off below us (prediction not trusted on a tick), wait, do not dive
    assert out.command.height_above_pad_m == CFG.land_wait_height_m
    f.over_pad(0.2)
    f.set(landed=Landed.ON_GROUND)
    out = f.tick()
    assert (out.status.state, out.command.reference) == (S.TOUCHDOWN, Reference.PRESS_DOWN)
    out = f.run_until(S.DISARM)
    assert out.command.want_armed is False
    assert out.command.stream  # setpoints keep flowing until disarmed: PX4 must not see a loss
    f.set(armed=False)
    out = f.tick()
    assert out.status.state is S.DONE
    assert out.status.outcome is Outcome.LANDED
    assert (out.command.stream, out.command.want_mode, out.command.want_armed) == (
        False,
        ModeRequest.NONE,
        None,
    )
    assert f.states() == [S.PREFLIGHT, S.TAKEOFF, S.SEARCH, S.ALIGN, S.GATHER, S.LAND, S.TOUCHDOWN, S.DISARM,
                          S.DONE]  # fmt: skip
    assert out.status.attempts == 1
    assert out.status.land_gate_s is not None
    assert out.status.touchdown_s is not None
    assert out.status.touchdown_s > out.status.land_gate_s


def test_in_the_air_the_companion_takes_over_without_arming() -> None:
    f = Flight(landed=Landed.IN_AIR, armed=True, alt_m=5.0)
    out = f.tick()
    assert out.status.state is S.SEARCH
    assert out.command.want_armed is None
    assert "taking over" in out.transitions[0].reason


def test_preflight_waits_for_frames_and_gives_up_naming_the_camera() -> None:
    f = Flight(frame_age_s=math.inf)
    f.tick(int(CFG.preflight_timeout_s / DT) - 2)
    assert f.status.state is S.PREFLIGHT
    assert not f.log[-1].command.stream  # nothing is commanded before preflight passes
    out = f.run_until(S.ABORTED, max_s=1.0)
    assert "no camera frame" in out.transitions[0].reason
    assert out.command.want_armed is False  # on the ground: make sure we stay disarmed


def test_search_climbs_to_the_ceiling_then_stops_and_times_out_to_autopilot_hold() -> None:
    f = Flight(landed=Landed.IN_AIR, armed=True, offboard=True, alt_m=5.0)
    assert f.tick().command.reference is Reference.CLIMB
    f.set(alt_m=CFG.search_alt_max_m)
    assert f.tick().command.reference is Reference.STOP
    out = f.run_until(S.ABORTED, max_s=CFG.search_timeout_s + 1.0)
    assert "search_timeout_s" in out.transitions[0].reason
    assert (out.command.stream, out.command.want_mode) == (False, ModeRequest.HOLD)


def test_pad_lost_during_descent_climbs_back_and_reacquires() -> None:
    f = _descending()
    f.lose_pad(CFG.pad_lost_descent_s / 2)
    f.tick(3)
    assert f.status.state is S.LAND  # a short dropout is tolerated
    f.lose_pad(CFG.pad_lost_descent_s + 0.1)
    out = f.tick()
    assert out.status.state is S.REACQUIRE
    assert out.status.reacquires == 1
    # the pad was last seen 2 m below: above land_wait_height_m, back up to hover height over the
    # pad's last known position, with the MPC and J2 off
    assert (out.command.reference, out.command.height_above_pad_m, out.command.j2_enabled) == (
        Reference.TRACK_PAD, CFG.hover_height_m, False,
    )  # fmt: skip
    f.set(alt_m=CFG.hover_height_m)  # climbed back; pad still unseen for a moment
    f.over_pad(CFG.hover_height_m)
    f.set(predictor_confident=False)
    out = f.tick()
    assert out.status.state is S.ALIGN
    assert out.transitions[0].reason == "pad reacquired at hover height"


def test_back_at_hover_height_with_a_trusted_predictor_the_gate_decides_without_aligning() -> None:
    f = _descending()
    f.lose_pad(CFG.pad_lost_descent_s + 0.1)
    f.run_until(S.REACQUIRE, max_s=0.2)
    f.over_pad(CFG.hover_height_m, offset_m=CFG.land_offset_max_m - 0.05)  # off-centre for a resume
    out = f.tick()
    assert (out.status.state, out.command.reference) == (S.GATHER, Reference.TRACK_PAD)
    out = f.tick()
    assert out.status.state is S.LAND  # GATHER's own gate: confident and within land_offset_max_m
    assert out.status.attempts == 2


def _lost_low_over_the_pad(cfg: MissionConfig = CFG) -> Flight:
    """Descending, then the pad out of view 0.9 m over it: REACQUIRE, climbing."""
    f = Flight(cfg, landed=Landed.IN_AIR, armed=True, offboard=True)
    f.over_pad(cfg.hover_height_m)
    f.set(predictor_confident=True)
    f.run_until(S.LAND)
    f.over_pad(0.9)
    f.tick()
    f.lose_pad(cfg.pad_lost_descent_s + 0.1)
    f.run_until(S.REACQUIRE, max_s=0.2)
    return f


def test_lost_near_the_deck_reacquire_climbs_straight_up_before_tracking_the_pad() -> None:
    f = _lost_low_over_the_pad()  # last seen 0.9 m over the pad, below land_wait_height_m
    cmd = f.log[-1].command
    assert (cmd.reference, cmd.climb_rate_m_s, cmd.keep_station) == (
        Reference.CLIMB,
        CFG.climb_rate_m_s,
        True,
    )
    f.set(alt_m=CFG.land_wait_height_m + 0.1)  # still unseen, but clear of the deck
    assert f.tick().command.reference is Reference.TRACK_PAD


def test_a_pad_steadily_back_in_view_resumes_the_descent_from_the_climb() -> None:
    f = _lost_low_over_the_pad()
    gate_s, attempts = f.status.land_gate_s, f.status.attempts
    f.over_pad(1.4, offset_m=0.2)  # back in view 0.5 m higher, well below hover height
    first_seen_s = f.t_s + DT
    f.tick(int(CFG.reacquire_resume_s / DT) - 1)
    assert f.status.state is S.REACQUIRE  # not yet steady for reacquire_resume_s
    assert f.log[-1].command.reference is Reference.TRACK_PAD
    out = f.run_until(S.LAND, max_s=3 * DT)
    assert out.transitions[0].from_state is S.REACQUIRE
    assert "resuming the descent" in out.transitions[0].reason
    assert out.status.entered_s - first_seen_s >= CFG.reacquire_resume_s - 1e-9
    assert (out.command.reference, out.command.j2_enabled) == (Reference.LAND_ON_PAD, True)
    assert S.ALIGN not in f.states() [f.states().index(S.REACQUIRE):]  # fmt: skip
    assert out.status.reacquires == 1  # the loss was still spent
    assert (out.status.land_gate_s, out.status.attempts) == (gate_s, attempts)  # same attempt


def test_a_reacquired_pad_off_centre_or_an_untrusted_predictor_climbs_to_hover_height() -> None:
    between = 0.5 * (CFG.reacquire_resume_offset_m + CFG.land_offset_max_m)
    for world in ({"pad_offset_horiz_m": between}, {"predictor_confident": False},
                  {"pad_rel_speed_horiz_m_s": CFG.land_speed_max_m_s + 0.1}):  # fmt: skip
        f = _lost_low_over_the_pad()
        f.over_pad(1.4)
        f.set(**world)
        f.tick(int(3 * CFG.reacquire_resume_s / DT))
        assert f.status.state is S.REACQUIRE, world
        f.over_pad(CFG.hover_height_m)
        f.set(**world)
        assert f.tick().status.state is (S.ALIGN if world == {"predictor_confident": False} else S.GATHER)


def test_a_flickering_pad_does_not_resume_the_descent() -> None:
    f = _lost_low_over_the_pad()
    for _ in range(int(4 * CFG.reacquire_resume_s / DT) // 4):  # seen for 3 ticks, gone for 1
        f.over_pad(1.4)
        f.tick(3)
        f.lose_pad(CFG.reacquire_seen_age_s + 0.05)
        f.tick()
    assert f.status.state is S.REACQUIRE


def test_resumed_descents_still_spend_the_reacquire_budget() -> None:
    f = _lost_low_over_the_pad()
    for _ in range(CFG.max_reacquire):
        f.over_pad(1.4)
        f.run_until(S.LAND, max_s=CFG.reacquire_resume_s + 0.2)
        f.over_pad(0.9)
        f.tick()
        f.lose_pad(CFG.pad_lost_descent_s + 0.1)
        out = f.tick()
    assert out.status.state is S.ABORTED
    assert (
        f"reacquires retries exhausted ({CFG.max_reacquire} of {CFG.max_reacquire})"
        in out.transitions[0].reason
    )


def test_without_resume_and_tracking_reacquire_climbs_straight_to_hover_height_and_aligns() -> None:
    cfg = dataclasses.replace(CFG, reacquire_resume=False, reacquire_track_pad=False)
    f = _lost_low_over_the_pad(cfg)
    f.over_pad(1.4)
    f.tick(int(3 * cfg.reacquire_resume_s / DT))
    cmd = f.log[-1].command
    assert (f.status.state, cmd.reference, cmd.keep_station) == (S.REACQUIRE, Reference.CLIMB, True)
    f.set(mpc=MpcHealth.FAILED)  # the MPC does not steer the straight climb: no HOLD
    f.over_pad(cfg.hover_height_m)
    assert f.tick().status.state is S.ALIGN
    assert f.tick().status.state is S.HOLD  # ... but it does steer ALIGN


def test_an_mpc_failure_while_tracking_back_up_holds() -> None:
    f = _lost_low_over_the_pad()
    f.set(mpc=MpcHealth.FAILED)
    out = f.tick()
    assert (out.status.state, out.command.reference) == (S.HOLD, Reference.STOP)
    assert out.status.reacquires == 1


def test_reacquire_retries_are_bounded() -> None:
    cfg = dataclasses.replace(CFG, max_reacquire=1)
    f = Flight(cfg, landed=Landed.IN_AIR, armed=True, offboard=True)
    f.over_pad(cfg.hover_height_m)
    f.set(predictor_confident=True)
    for attempt in range(2):
        f.run_until(S.LAND)
        f.over_pad(2.0)
        f.tick()
        f.lose_pad(cfg.pad_lost_descent_s + 0.1)
        out = f.tick()
        if attempt == 0:
            assert out.status.state is S.REACQUIRE
            f.over_pad(cfg.hover_height_m)
    assert out.status.state is S.ABORTED
    assert "reacquires retries exhausted (1 of 1)" in out.transitions[0].reason
    assert out.status.outcome is Outcome.ABORTED


def test_below_the_blind_height_a_lost_pad_does_not_abort_the_landing() -> None:
    f = _descending()
    f.over_pad(CFG.blind_height_m - 0.1)
    f.tick()
    f.lose_pad(5.0)  # the camera is too close to see the tags
    f.set(height_above_pad_m=None)
    f.tick(40)
    assert f.status.state is S.LAND


def test_drifting_off_the_pad_during_descent_climbs_back() -> None:
    f = _descending()
    f.over_pad(1.5, offset_m=CFG.land_offset_max_m + 0.2)
    out = f.tick()
    assert out.status.state is S.REACQUIRE
    assert "drifted" in out.transitions[0].reason


def test_the_wind_drift_allowance_widens_the_drift_limit_during_descent() -> None:
    f = _descending()
    f.set(drift_allowance_m=0.3)
    f.over_pad(1.5, offset_m=CFG.land_offset_max_m + 0.2)  # within the limit plus the allowance
    assert f.tick().status.state is S.LAND
    f.over_pad(1.5, offset_m=CFG.land_offset_max_m + 0.35)
    out = f.tick()
    assert out.status.state is S.REACQUIRE
    assert "wind allowance 0.30 m" in out.transitions[0].reason


def test_a_pad_loss_the_lean_explains_is_ridden_out_for_the_grace_then_climbs_back() -> None:
    f = _descending()
    f.over_pad(1.5)
    f.set(pad_obs_age_s=CFG.pad_lost_descent_s + 0.5, pad_lost_grace_s=3.0)  # the pad track goes on
    f.tick(3)
    assert f.status.state is S.LAND
    f.set(pad_obs_age_s=3.1)
    out = f.tick()
    assert out.status.state is S.REACQUIRE
    assert "pad lost for 3.10 s" in out.transitions[0].reason
    g = _descending()
    g.over_pad(1.5)
    g.set(pad_obs_age_s=CFG.pad_lost_descent_s + 0.5, pad_lost_grace_s=3.0, pad_offset_horiz_m=0.9)
    assert g.tick().status.state is S.REACQUIRE  # the drift is still checked while riding out
    assert "drifted 0.90 m" in g.reasons()[-1]


def test_a_pad_loss_the_lean_explains_keeps_align_from_searching_within_the_grace() -> None:
    f = _airborne_in_gather()
    f.set(pad_obs_age_s=CFG.pad_lost_align_s + 1.0, pad_lost_grace_s=4.0)
    f.tick(3)
    assert f.status.state is S.GATHER
    f.set(pad_lost_grace_s=0.0)  # the lean no longer explains it: the configured limit
    assert f.tick().status.state is S.SEARCH


def test_confidence_drop_returns_to_waiting_only_after_it_lasts() -> None:
    f = _descending()
    f.set(predictor_confident=False)
    f.tick(int(CFG.confidence_lost_s / DT) - 2)
    assert f.status.state is S.LAND
    f.set(predictor_confident=True)  # flicker back: timer resets
    f.tick()
    f.set(predictor_confident=False)
    f.tick(int(CFG.confidence_lost_s / DT) - 2)
    assert f.status.state is S.LAND
    out = f.run_until(S.GATHER, max_s=1.0)
    assert out.status.confidence_drops == 1
    assert out.command.j2_enabled is False
    assert out.command.height_above_pad_m == CFG.hover_height_m


def test_mpc_failure_holds_then_resumes_and_repeated_faults_abort() -> None:
    f = _airborne_in_gather()
    f.set(mpc=MpcHealth.FAILED)
    out = f.tick()
    assert (out.status.state, out.command.reference) == (S.HOLD, Reference.STOP)
    assert out.command.want_mode is ModeRequest.OFFBOARD
    f.tick(10)
    assert f.status.state is S.HOLD
    f.set(mpc=MpcHealth.OK)
    out = f.run_until(S.ALIGN, max_s=CFG.mpc_recover_s + 0.2)
    assert out.status.mpc_faults == 1
    for _ in range(CFG.max_mpc_faults - 1):
        f.set(mpc=MpcHealth.FAILED)
        f.run_until(S.HOLD, max_s=0.2)
        f.set(mpc=MpcHealth.OK)
        f.run_until(S.ALIGN, max_s=CFG.mpc_recover_s + 0.2)
    f.set(mpc_consecutive_overruns=CFG.mpc_overrun_limit)
    out = f.tick()
    assert out.status.state is S.ABORTED
    assert "mpc_overrun_limit" in out.transitions[0].reason


def test_mpc_overruns_below_the_limit_are_tolerated() -> None:
    f = _airborne_in_gather()
    f.set(mpc=MpcHealth.OVERRUN, mpc_consecutive_overruns=CFG.mpc_overrun_limit - 1)
    f.tick(10)
    assert f.status.state is S.GATHER


@pytest.mark.parametrize("field", ["heartbeat_age_s", "telemetry_age_s"])
def test_link_loss_stops_commanding_and_stays_stopped(field: str) -> None:
    f = _descending()
    f.set(**{field: 5.0})
    out = f.tick()
    assert out.status.state is S.FAILSAFE
    assert out.status.outcome is Outcome.FAILSAFE
    assert (out.command.stream, out.command.want_mode, out.command.want_armed) == (
        False,
        ModeRequest.NONE,
        None,
    )
    assert "autopilot failsafe" in out.transitions[0].reason
    f.set(**{field: 0.01})  # the link returns: the autopilot's failsafe stays in charge
    f.tick(20)
    assert f.status.state is S.FAILSAFE
    assert not f.log[-1].command.stream


def test_low_battery_lands_now_with_the_autopilot_and_ends_as_emergency() -> None:
    f = _airborne_in_gather()
    f.set(battery_frac=CFG.battery_land_frac - 0.01)
    out = f.tick()
    assert out.status.state is S.LAND_NOW
    assert (out.command.stream, out.command.want_mode) == (False, ModeRequest.LAND)
    f.set(landed=Landed.ON_GROUND, armed=False)
    out = f.tick()
    assert out.status.state is S.DONE
    assert out.status.outcome is Outcome.EMERGENCY_LANDED


def test_low_battery_during_descent_finishes_on_the_pad_without_waiting() -> None:
    f = _descending()
    f.set(battery_frac=0.05)
    out = f.tick()
    assert out.status.state is S.LAND
    assert out.command.j2_enabled is False
    assert out.command.height_above_pad_m == 0.0  # straight down onto the pad


def test_low_battery_with_battery_land_j2_lands_with_j2_and_without_the_descent_gate() -> None:
    f = _descending()
    assert f.tick().command.gate_descent  # a normal descent: the gate may wait for a level deck
    f.cfg = dataclasses.replace(f.cfg, battery_land_j2=True)
    f.set(battery_frac=0.05)
    out = f.tick()
    assert out.status.state is S.LAND
    assert (out.command.j2_enabled, out.command.gate_descent) == (True, False)
    assert out.command.height_above_pad_m == 0.0


def test_autopilot_leaving_offboard_relinquishes_control() -> None:
    f = _airborne_in_gather()
    f.set(offboard=False)
    out = f.tick()
    assert out.status.state is S.RELINQUISHED
    assert not out.command.stream
    assert out.command.want_mode is ModeRequest.NONE


def test_a_bounce_after_contact_goes_back_to_landing_without_a_new_attempt() -> None:
    f = _descending()
    f.set(landed=Landed.ON_GROUND)
    f.tick()
    f.set(landed=Landed.IN_AIR)
    out = f.tick()
    assert out.status.state is S.LAND
    assert out.status.attempts == 1


def test_input_record_refuses_nan_and_negative_ages() -> None:
    base: dict[str, Any] = {
        "t_s": 1.0, "heartbeat_age_s": 0.1, "telemetry_age_s": 0.1, "frame_age_s": 0.1, "uav": None,
        "armed": False, "offboard": False, "landed": Landed.UNKNOWN, "pad_obs_age_s": math.inf,
    }  # fmt: skip
    MissionInput(**base)
    for key, bad in (("frame_age_s", math.nan), ("heartbeat_age_s", -1.0), ("t_s", math.inf),
                     ("height_above_pad_m", math.nan), ("battery_frac", 1.5)):  # fmt: skip
        with pytest.raises(MissionInputError, match=key):
            MissionInput(**(base | {key: bad}))


ages = st.one_of(st.floats(0.0, 10.0), st.just(math.inf))
opt_pos = st.one_of(st.none(), st.floats(0.0, 20.0))
inputs = st.fixed_dictionaries(
    {
        "heartbeat_age_s": ages,
        "telemetry_age_s": ages,
        "frame_age_s": ages,
        "alt_m": st.floats(-1.0, 30.0),
        "armed": st.booleans(),
        "offboard": st.booleans(),
        "landed": st.sampled_from(Landed),
        "pad_obs_age_s": ages,
        "height_above_pad_m": opt_pos,
        "pad_offset_horiz_m": opt_pos,
        "pad_rel_speed_horiz_m_s": opt_pos,
        "predictor_confident": st.booleans(),
        "mpc": st.sampled_from(MpcHealth),
        "mpc_consecutive_overruns": st.integers(0, 10),
        "battery_frac": st.one_of(st.none(), st.floats(0.0, 1.0)),
    }
)


@settings(max_examples=200, deadline=None)
@given(seq=st.lists(st.tuples(st.integers(1, 60), inputs), min_size=1, max_size=25))
def test_any_input_sequence_keeps_the_safety_invariants(seq: list[tuple[int, dict[str, Any]]]) -> None:
    f = Flight()
    terminal_at: MissionState | None = None
    for repeats, world in seq:
        f.set(**world)
        for _ in range(repeats):
            out = f.tick()
            state, cmd = out.status.state, out.command
            assert len(out.transitions) <= 1
            if terminal_at is not None:
                assert state is terminal_at, "terminal states are absorbing"
            if state.terminal:
                terminal_at = state
            if state in (S.PREFLIGHT, S.FAILSAFE, S.RELINQUISHED, S.DONE, S.LAND_NOW, S.ABORTED):
                assert not cmd.stream
            if cmd.stream:
                assert cmd.want_mode is ModeRequest.OFFBOARD
            assert cmd.j2_enabled is False or state is S.LAND
            assert cmd.want_armed is not True or state is S.TAKEOFF
            s = out.status
            assert s.reacquires <= CFG.max_reacquire
            assert s.confidence_drops <= CFG.max_confidence_drops
            assert s.mpc_faults <= CFG.max_mpc_faults
            assert (s.outcome is Outcome.NONE) == (not state.terminal)


def test_hold_resumes_when_the_idle_mpc_shows_no_new_fault() -> None:
    f = _airborne_in_gather()
    f.set(mpc=MpcHealth.OVERRUN, mpc_consecutive_overruns=CFG.mpc_overrun_limit)
    assert f.tick().status.state is S.HOLD
    f.set(mpc=MpcHealth.IDLE, mpc_consecutive_overruns=0)  # the MPC is not run while holding
    out = f.run_until(S.ALIGN, max_s=CFG.mpc_recover_s + 0.2)
    assert out.status.mpc_faults == 1


def test_mav_landed_state_reduces_to_three_values() -> None:
    from companion.core.mission.records import Landed

    assert Landed.from_mav_landed_state(1) is Landed.ON_GROUND
    assert [Landed.from_mav_landed_state(v) for v in (2, 3, 4)] == [Landed.IN_AIR] * 3
    assert Landed.from_mav_landed_state(0) is Landed.UNKNOWN
    assert Landed.from_mav_landed_state(99) is Landed.UNKNOWN


# -- engaging (auto_engage off, the default) -------------------------------------------------------
def test_by_default_the_mission_never_arms_nor_streams_on_the_ground() -> None:
    f = Flight(PILOT)
    for _ in range(int(120.0 / DT)):  # two minutes, past every preflight and take-off timeout
        out = f.tick()
        assert out.command.want_armed is not True, f.reasons()
        assert not out.command.stream, f.reasons()
        assert out.command.want_mode is ModeRequest.NONE
    assert f.status.state is S.STANDBY
    assert "never arming" in f.reasons()[0]


def test_airborne_standby_streams_holds_and_the_pilots_offboard_switch_engages() -> None:
    f = Flight(PILOT, landed=Landed.IN_AIR, armed=True, alt_m=5.0)
    out = f.tick(3)
    assert f.status.state is S.STANDBY
    assert out.command.stream
    assert out.command.reference is Reference.STOP
    assert out.command.want_mode is ModeRequest.NONE  # the pilot decides, not us
    f.set(offboard=True)
    out = f.tick()
    assert out.status.state is S.SEARCH
    assert "pilot's switch to OFFBOARD" in f.reasons()[-1]


def test_the_ground_stations_engage_command_takes_over_and_asks_offboard() -> None:
    f = Flight(PILOT, landed=Landed.IN_AIR, armed=True, alt_m=5.0)
    f.tick(3)
    f.set(engage_count=1)
    out = f.tick()
    assert out.status.state is S.SEARCH
    assert out.command.want_mode is ModeRequest.OFFBOARD
    assert "engage command" in f.reasons()[-1]
    f.set(offboard=True)
    assert f.tick(5).status.state is S.SEARCH  # the same command is not a new engage


def test_an_engage_on_the_ground_is_ignored() -> None:
    f = Flight(PILOT)
    f.tick(3)
    f.set(engage_count=1, offboard=True, armed=True)
    out = f.tick(20)
    assert out.status.state is S.STANDBY
    assert not out.command.stream


def test_release_relinquishes_asks_a_hold_then_waits_for_a_new_engage() -> None:
    f = Flight(PILOT, landed=Landed.IN_AIR, armed=True, alt_m=5.0)
    f.tick(2)
    f.set(offboard=True)
    f.run_until(S.SEARCH)
    f.set(release_count=1)
    out = f.tick()
    assert out.status.state is S.RELINQUISHED
    assert out.command.want_mode is ModeRequest.HOLD  # never left in OFFBOARD without setpoints
    f.set(offboard=False)
    out = f.tick()
    assert out.status.state is S.STANDBY
    assert f.tick(40).status.state is S.STANDBY  # never takes control back by itself
    f.set(offboard=True)
    assert f.tick().status.state is S.SEARCH


def test_after_a_link_loss_control_comes_back_only_on_a_new_engage() -> None:
    f = Flight(PILOT, landed=Landed.IN_AIR, armed=True, alt_m=5.0)
    f.tick(2)
    f.set(offboard=True)
    f.run_until(S.SEARCH)
    f.set(telemetry_age_s=PILOT.link_loss_timeout_s + 0.1)
    out = f.tick()
    assert out.status.state is S.FAILSAFE
    assert out.command == SILENT
    f.set(telemetry_age_s=0.02)  # link back, but PX4 still in OFFBOARD: stay silent
    assert f.tick(5).command == SILENT
    f.set(offboard=False)  # PX4's own failsafe took over
    out = f.tick()
    assert out.status.state is S.STANDBY
    assert f.tick(40).status.state is S.STANDBY
    f.set(engage_count=1)
    assert f.tick().status.state is S.SEARCH


@pytest.mark.parametrize("age_s", [0.51, 0.9])
def test_telemetry_gaps_shorter_than_com_of_loss_t_do_not_end_the_landing(age_s: float) -> None:
    f = _airborne_in_gather()
    f.set(telemetry_age_s=age_s)
    assert f.tick().status.state is S.GATHER
    f.set(telemetry_age_s=1.01)
    assert f.tick().status.state is S.FAILSAFE


def test_auto_engage_keeps_failsafe_final() -> None:
    f = _airborne_in_gather()
    f.set(telemetry_age_s=5.0)
    f.tick()
    f.set(telemetry_age_s=0.02, offboard=False)
    assert f.tick(20).status.state is S.FAILSAFE


def test_waiting_heights_clear_the_observed_heave_envelope() -> None:
    heave_std_m = 1.5  # a rough sea: crests ~4.5 m above the mean deck
    envelope_m = CFG.heave_clearance_m + CFG.heave_envelope_sigmas * heave_std_m  # 5.5 m
    f = Flight(landed=Landed.IN_AIR, armed=True, offboard=True, heave_std_m=heave_std_m)
    f.over_pad(CFG.hover_height_m)
    out = f.run_until(S.ALIGN, max_s=1.0)
    assert out.command.height_above_pad_m == pytest.approx(envelope_m)
    f.tick(int(2 * CFG.align_settle_s / DT))
    assert f.status.state is S.ALIGN, "aligned at the configured 3 m while the heave asks for 5.5 m"
    f.over_pad(envelope_m)
    f.run_until(S.GATHER, max_s=CFG.align_settle_s + 1.0)
    f.set(predictor_confident=True)
    out = f.run_until(S.LAND)
    assert out.command.height_above_pad_m == pytest.approx(envelope_m)  # the J2-off wait, raised too
    calm = Flight(landed=Landed.IN_AIR, armed=True, offboard=True, heave_std_m=0.05)
    calm.over_pad(CFG.hover_height_m)
    unknown = Flight(landed=Landed.IN_AIR, armed=True, offboard=True, heave_std_m=0.05, heave_observed_s=2.0)
    unknown.over_pad(CFG.hover_height_m)
    prior_m = CFG.heave_clearance_m + CFG.heave_envelope_sigmas * CFG.heave_std_prior_m
    assert unknown.run_until(S.ALIGN, max_s=1.0).command.height_above_pad_m == pytest.approx(prior_m)
    assert (
        calm.run_until(S.ALIGN, max_s=1.0).command.height_above_pad_m == CFG.hover_height_m
    )  # as configured


def test_the_height_above_the_mean_deck_decides_the_alignment() -> None:
    f = Flight(landed=Landed.IN_AIR, armed=True, offboard=True, heave_std_m=0.1)
    f.over_pad(CFG.hover_height_m + 1.5)  # the filtered pad is in a trough...
    f.set(height_above_deck_mean_m=CFG.hover_height_m)  # ...but over the mean deck the drone is there
    f.run_until(S.GATHER, max_s=CFG.align_settle_s + 1.0)


def test_a_bad_heave_statistic_is_refused() -> None:
    with pytest.raises(MissionInputError, match="heave_std_m"):
        MissionInput(t_s=0.0, heartbeat_age_s=0.0, telemetry_age_s=0.0, frame_age_s=0.0, uav=None,
                     armed=False, offboard=False, landed=Landed.IN_AIR, pad_obs_age_s=0.0,
                     heave_std_m=math.nan)  # fmt: skip


def test_align_comes_in_from_downwind_before_it_tracks_the_pad() -> None:
    """Wind from the north, the approach point 1 m south of the pad: a drone starting upwind (north)
    of the pad is sent to the point and cannot gather there; once it is downwind it tracks the pad
    and gathers over it; a new ALIGN (after a search) comes in again; without a point, no leg."""
    from companion.core.mission import approach_target_offset_ne_m

    point = (-1.0, 0.0)
    f = Flight(landed=Landed.IN_AIR, armed=True, offboard=True, approach_offset_ne_m=point)
    f.over_pad(CFG.hover_height_m, offset_m=0.1)
    f.set(uav_from_pad_ne_m=(0.1, 0.0))
    out = f.run_until(S.ALIGN)
    inp = MissionInput(
        t_s=f.t_s, uav=_uav(CFG.hover_height_m), **{k: v for k, v in f.world.items() if k != "alt_m"}
    )
    assert approach_target_offset_ne_m(out.status, inp) == point
    f.tick(int((CFG.align_settle_s + 1.0) / DT))  # centred over the pad but the leg is not flown
    assert f.status.state is S.ALIGN
    assert not f.status.approach_done
    f.set(uav_from_pad_ne_m=(-0.8, 0.1), pad_offset_horiz_m=0.81)  # 0.8 m downwind: within align_offset_m
    f.tick()
    assert f.status.approach_done
    assert approach_target_offset_ne_m(f.status, inp) == (0.0, 0.0)
    f.set(uav_from_pad_ne_m=(0.05, 0.0), pad_offset_horiz_m=0.05)
    f.run_until(S.GATHER)
    f.lose_pad(CFG.pad_lost_align_s + 0.1)
    f.run_until(S.SEARCH)
    f.over_pad(CFG.hover_height_m)
    f.run_until(S.ALIGN)
    assert not f.status.approach_done  # the next ALIGN flies the leg again
    g = Flight(landed=Landed.IN_AIR, armed=True, offboard=True, uav_from_pad_ne_m=(0.1, 0.0))
    g.over_pad(CFG.hover_height_m)
    g.run_until(S.GATHER)  # light air: no point, no leg
