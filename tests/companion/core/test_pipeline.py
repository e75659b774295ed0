"""The companion core as one pure step: mission, pad track, reference model, compute reporting."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace

import numpy as np
import pytest

from companion.config import Config
from companion.core.control.disturbance import WindEstimate
from companion.core.mission.records import Landed, MissionState, MpcHealth, Reference
from companion.core.pipeline import (
    CoreSetup,
    CoreState,
    VehicleStatus,
    _gust_holds_descent,
    _offset_from_hold_m,
    _pad_lost_grace_s,
    _steer_landing,
    _too_windy_to_wait,
    _trusted,
    adopt_tick,
    init_core,
    make_core,
    on_deck_observation,
    on_frame,
    pad_outside_image,
    report_compute,
    tick,
    update_heave,
)
from companion.core.records import DeckObservation, DeckPrediction, UavState
from companion.core.waves.records import RejectCounts, WaveHealth

CFG = dataclasses.replace(Config(), mission=dataclasses.replace(Config().mission, auto_engage=True))


def _uav(t_s: float, pos: tuple[float, float, float] = (0.0, 0.0, -3.0)) -> UavState:
    return UavState(
        t_s=t_s, pos_ned_m=pos, vel_ned_m_s=(0.0, 0.0, 0.0), roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0
    )


def _vehicle(t_s: float, uav: UavState | None) -> VehicleStatus:
    return VehicleStatus(
        t_s=t_s,
        uav=uav,
        heartbeat_age_s=0.0,
        telemetry_age_s=0.0,
        armed=True,
        offboard=True,
        landed=Landed.IN_AIR,
        battery_frac=0.9,
    )


def _obs(t_s: float, pos: tuple[float, float, float]) -> DeckObservation:
    return DeckObservation(
        t_s=t_s,
        pos_ned_m=pos,
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=0.0,
        tilt_noise_rad=0.01,
        pos_noise_m=0.02,
    )


def test_airborne_take_over_searches_by_climbing_then_tracks_the_pad() -> None:
    setup = make_core(CFG)
    state = init_core(setup, 0.0)
    state = on_frame(state, 0.0)
    state, out = tick(setup, state, _vehicle(0.05, _uav(0.05)))
    assert state.mission.state is MissionState.SEARCH
    assert out.command.reference is Reference.CLIMB
    assert out.setpoint is not None
    assert out.setpoint.vel_ned_m_s[2] < 0.0  # climbing: negative down velocity
    # the pad appears 3 m below and 1 m north: the next tick aligns, the MPC steers north
    for k in range(6):
        t = 0.1 + 0.033 * k
        state = on_deck_observation(setup, on_frame(state, t), _obs(t, (1.0, 0.0, 0.0)))
    state, out = tick(setup, state, _vehicle(0.3, _uav(0.3)))
    assert state.mission.state is MissionState.ALIGN
    state, out = tick(setup, state, _vehicle(0.35, _uav(0.35)))
    assert out.control is not None
    assert out.setpoint is not None
    assert out.setpoint.vel_ned_m_s[0] > 0.05, out.setpoint
    assert all(math.isfinite(v) for v in out.setpoint.vel_ned_m_s)


def test_pad_track_filters_position_and_ignores_out_of_order() -> None:
    setup = make_core(CFG)
    state = init_core(setup, 0.0)
    state = on_deck_observation(setup, state, _obs(1.0, (1.0, 0.0, 0.0)))
    state = on_deck_observation(setup, state, _obs(1.5, (2.0, 0.0, 0.0)))
    assert state.pad is not None
    tau = CFG.mission.pad_filter_tau_s
    expected = 1.0 + (1.0 - math.exp(-0.5 / tau)) * 1.0
    assert math.isclose(state.pad.pos_ned_m[0], expected, rel_tol=1e-9)
    before = state.pad
    state = on_deck_observation(setup, state, _obs(1.2, (9.0, 9.0, 9.0)))
    assert state.pad == before


def test_no_telemetry_gives_the_hold_setpoint_not_nan() -> None:
    setup = make_core(CFG)
    state = init_core(setup, 0.0)
    state = on_deck_observation(setup, on_frame(state, 0.0), _obs(0.0, (0.0, 0.0, 0.0)))
    state, _ = tick(setup, state, _vehicle(0.05, _uav(0.05)))
    state, out = tick(setup, state, _vehicle(0.1, None))
    assert out.setpoint is None or all(math.isfinite(v) for v in out.setpoint.vel_ned_m_s)


def test_overruns_count_up_and_reset() -> None:
    setup = make_core(CFG)
    state = init_core(setup, 0.0)
    state = on_deck_observation(setup, on_frame(state, 0.0), _obs(0.0, (0.0, 0.0, 0.0)))
    state, _ = tick(setup, state, _vehicle(0.05, _uav(0.05)))
    state, out = tick(setup, state, _vehicle(0.1, _uav(0.1)))
    assert out.control is not None
    budget = CFG.control.budget_s
    state = report_compute(setup, state, out, 2.0 * budget)
    state = report_compute(setup, state, out, 2.0 * budget)
    assert state.mpc_health is MpcHealth.OVERRUN
    assert state.mpc_overruns == 2
    state = report_compute(setup, state, out, 0.1 * budget)
    assert state.mpc_health is MpcHealth.OK
    assert state.mpc_overruns == 0


def _health(skill_1p0_rad: float, *, confident: bool, age_s: float = 0.0, ready: bool = True) -> WaveHealth:
    return WaveHealth(
        t_s=10.0,
        method="lsq-kf",
        ready=ready,
        confident=confident,
        reason="test",
        skill_0p5_rad=0.5 * skill_1p0_rad,
        skill_1p0_rad=skill_1p0_rad,
        n_skill_0p5=100,
        n_skill_1p0=100,
        fft_accuracy_hz=0.01,
        n_modes=(3, 3, 3),
        last_obs_age_s=age_s,
        n_observations=1000,
        n_identifications=5,
        rejected=RejectCounts(),
    )


def test_a_landing_keeps_trusting_a_skill_just_above_the_threshold() -> None:
    """Hysteresis: the gate opens at the estimator's threshold; once landing, a skill within
    confidence_keep_factor of it keeps J2 on, a worse or stale one does not."""
    threshold = CFG.waves.confident_skill_1p0_rad
    keep = CFG.mission.confidence_keep_factor
    slightly_worse = _health(1.1 * threshold, confident=False)
    assert not _trusted(slightly_worse, MissionState.GATHER, CFG)
    assert _trusted(slightly_worse, MissionState.LAND, CFG)
    assert not _trusted(_health(1.01 * keep * threshold, confident=False), MissionState.LAND, CFG)
    stale = _health(1.1 * threshold, confident=False, age_s=CFG.waves.stale_after_s + 0.1)
    assert not _trusted(stale, MissionState.LAND, CFG)
    assert not _trusted(_health(0.5 * threshold, confident=False, ready=False), MissionState.LAND, CFG)
    assert _trusted(_health(0.5 * threshold, confident=True), MissionState.GATHER, CFG)


def test_search_climbs_and_keeps_station_against_drift() -> None:
    """No pad in view: the search climbs, and a drift from where it began is flown back, capped."""
    setup = make_core(CFG)
    state = init_core(setup, 0.0)
    state, _ = tick(setup, on_frame(state, 0.05), _vehicle(0.05, _uav(0.05)))
    state, out = tick(setup, on_frame(state, 0.1), _vehicle(0.1, _uav(0.1)))
    assert state.mission.state is MissionState.SEARCH
    m = CFG.mission
    assert out.setpoint is not None
    assert out.setpoint.vel_ned_m_s == (0.0, 0.0, -m.climb_rate_m_s)
    drift_m = 0.5 * m.station_keeping_speed_max_m_s / m.station_keeping_gain_1_s
    state, out = tick(setup, on_frame(state, 0.15), _vehicle(0.15, _uav(0.15, (drift_m, 0.0, -3.5))))
    assert out.setpoint is not None
    assert math.isclose(out.setpoint.vel_ned_m_s[0], -m.station_keeping_gain_1_s * drift_m)
    state, out = tick(setup, on_frame(state, 0.2), _vehicle(0.2, _uav(0.2, (0.0, -10.0 * drift_m, -3.6))))
    assert out.setpoint is not None
    assert math.isclose(out.setpoint.vel_ned_m_s[1], m.station_keeping_speed_max_m_s)
    assert out.setpoint.vel_ned_m_s[2] == -m.climb_rate_m_s


def test_adopting_a_tick_keeps_what_arrived_meanwhile_and_takes_what_the_tick_owns() -> None:
    """The app ticks on a snapshot; frames keep coming. The merge keeps the newer frame time and
    takes the tick's mission, plan and station-keeping point (losing the point would re-anchor the
    search every tick: no station keeping in flight)."""
    setup = make_core(CFG)
    snapshot = on_frame(init_core(setup, 0.0), 0.05)
    ticked, _ = tick(setup, snapshot, _vehicle(0.05, _uav(0.05)))
    assert ticked.station_ned_m is not None
    current = on_frame(snapshot, 0.08)  # a frame arrived while the tick ran
    merged = adopt_tick(current, ticked)
    assert merged.last_frame_t_s == 0.08
    assert merged.mission == ticked.mission
    assert merged.station_ned_m == ticked.station_ned_m
    assert merged.plan is ticked.plan
    assert merged.control is ticked.control


def test_with_the_defaults_a_landed_vehicle_is_never_armed_nor_moved_in_60_simulated_s() -> None:
    """The core and the request rule against the lockstep SITL sitting on the ground: no setpoint,
    no arm or mode request, in a minute of simulated time (past the preflight timeout)."""
    from companion.core.mission.requests import AutopilotView, pending_requests
    from sitl_sim.autopilot import Px4Mode
    from sitl_sim.lockstep import LockstepSim

    cfg = Config()
    assert not cfg.mission.auto_engage
    sim = LockstepSim(cfg)
    setup = make_core(cfg)
    state = init_core(setup, sim.t_s)
    ticks = 0
    while sim.t_s < 60.0:
        sim.step(0.05)
        for frame in sim.camera_output():
            state = on_frame(state, frame.t_delivery_s)
        vehicle = VehicleStatus(
            t_s=sim.t_s,
            uav=sim.uav_state(),
            heartbeat_age_s=0.0,
            telemetry_age_s=0.0,
            armed=sim.armed,
            offboard=sim.mode is Px4Mode.OFFBOARD,
            landed=Landed.from_mav_landed_state(sim.landed_state),
            battery_frac=sim.battery().remaining_frac,
        )
        state, out = tick(setup, state, vehicle)
        ticks += 1
        assert out.setpoint is None, (sim.t_s, state.mission.state)
        view = AutopilotView(
            armed=sim.armed, offboard=False, holding=False, landing=False, setpoints_flowing=True
        )
        assert pending_requests(out.command, view) == (), (sim.t_s, out.command)
    assert ticks >= 1199
    assert state.mission.state is MissionState.STANDBY
    assert not sim.armed


def _leaning_uav(t_s: float, pitch_rad: float, vn: float = 0.0) -> UavState:
    return UavState(
        t_s=t_s,
        pos_ned_m=(0.0, 0.0, -3.0),
        vel_ned_m_s=(vn, 0.0, 0.0),
        roll_rad=0.0,
        pitch_rad=pitch_rad,
        yaw_rad=0.5,
        yaw_rate_rad_s=0.0,
    )


def test_the_wind_observer_runs_every_tick_and_acts_only_when_switched_on() -> None:
    """Searching (station keeping) while leaning into a wind and sliding downwind: off, the set point
    is the plain climb and keeps the heading; on, it gets a feed-forward against the slide and a
    heading rate towards the wind."""
    on = replace(CFG, wind=replace(CFG.wind, feed_forward=True, yaw_into_wind=True))
    off = replace(CFG, wind=replace(CFG.wind, feed_forward=False, yaw_into_wind=False))
    outs = {}
    for name, cfg in (("off", off), ("on", on)):
        setup = make_core(cfg)
        state = init_core(setup, 0.0)
        out = None
        for k in range(1, 40):
            t = 0.05 * k
            state, out = tick(setup, on_frame(state, t), _vehicle(t, _leaning_uav(t, -0.3, vn=-0.05 * k)))
        assert state.wind is not None
        assert state.wind.drag_m_s2 > 2.0
        assert out is not None
        assert out.setpoint is not None
        outs[name] = out.setpoint
    assert outs["off"].yaw_rate_rad_s == 0.0
    # leaning along the heading (0.5 rad) while sliding south: the drag observed comes from nearer north
    assert outs["on"].yaw_rate_rad_s < 0.0
    assert outs["on"].vel_ned_m_s[0] > outs["off"].vel_ned_m_s[0] + 0.1  # pushed back upwind
    assert outs["on"].vel_ned_m_s[2] == outs["off"].vel_ned_m_s[2]


@pytest.mark.parametrize(
    ("pitch_rad", "outside"),
    [(0.0, False), (-0.5, False), (-0.7, True), (0.7, True), (-1.7, True)],
)
def test_a_pad_straight_below_leaves_the_fixed_camera_s_image_past_its_half_field_of_view(
    pitch_rad: float, outside: bool
) -> None:
    """The default camera's long side is fore-aft: half field of view atan(960 / 1400) = 34.4 deg.
    A drone 3 m over the pad pitched 28.6 deg still sees it, at 40 deg either way it does not, and
    pitched past 90 deg the pad is behind the camera."""
    uav = replace(_leaning_uav(0.0, pitch_rad), yaw_rad=0.0)
    assert pad_outside_image(uav, (0.0, 0.0, 0.0), CFG) is outside


@pytest.mark.parametrize(
    ("k1", "pitch_rad", "outside"),
    [(0.0, -0.62, True), (-0.2, -0.62, False), (0.0, -0.58, False), (0.2, -0.58, True)],
)
def test_the_image_edge_test_projects_through_the_configured_lens_distortion(
    k1: float, pitch_rad: float, outside: bool
) -> None:
    """At 35.5 deg of pitch the pad is past the pinhole's 34.4 deg half field of view, but barrel
    distortion (k1 = -0.2) pulls it back in: x = tan 35.5 deg = 0.713 -> 0.713 (1 - 0.2 x^2) = 0.64,
    inside 960 / 1400 = 0.686. Pincushion (k1 = 0.2) pushes a pad at 33.2 deg (x = 0.655) out to 0.711."""
    cfg = replace(CFG, camera=replace(CFG.camera, distortion=(k1, 0.0, 0.0, 0.0, 0.0)))
    uav = replace(_leaning_uav(0.0, pitch_rad), yaw_rad=0.0)
    assert pad_outside_image(uav, (0.0, 0.0, 0.0), cfg) is outside


def test_the_lean_ride_out_grace_is_given_only_while_the_lean_hides_the_pad() -> None:
    on = replace(CFG, wind=replace(CFG.wind, lean_ride_out_s=3.0))
    off = replace(CFG, wind=replace(CFG.wind, lean_ride_out_s=0.0))
    gimbal = replace(on, camera=replace(on.camera, mount="gimbal"))
    leaning, level = _leaning_uav(0.05, -0.7), _leaning_uav(0.05, 0.0)
    for cfg, uav, grace in (
        (on, leaning, 3.0),
        (on, level, 0.0),
        (off, leaning, 0.0),
        (gimbal, leaning, 0.0),
    ):
        setup = make_core(cfg)
        state = on_deck_observation(setup, on_frame(init_core(setup, 0.0), 0.05), _obs(0.05, (0.0, 0.0, 0.0)))
        assert _pad_lost_grace_s(cfg, state, uav) == grace
    setup = make_core(on)
    assert _pad_lost_grace_s(on, init_core(setup, 0.0), leaning) == 0.0  # no pad track yet


def test_the_upwind_hold_steers_upwind_of_a_pad_seen_straight_below() -> None:
    """Leaning 0.3 rad nose down (north) into a north wind, 3 m over the pad: with the upwind hold the
    MPC makes for a point about 3 x tan(0.3) = 0.93 m north of the pad; without it, it stays over the pad."""
    base = replace(CFG.wind, feed_forward=False, yaw_into_wind=False)
    vn = {}
    for name, on in (("off", False), ("on", True)):
        setup = make_core(replace(CFG, wind=replace(base, upwind_hold=on)))
        state = init_core(setup, 0.0)
        out = None
        for k in range(1, 30):
            t = 0.05 * k
            state = on_deck_observation(setup, on_frame(state, t), _obs(t, (0.0, 0.0, 0.0)))
            uav = replace(_leaning_uav(t, -0.3), yaw_rad=0.0)
            state, out = tick(setup, state, _vehicle(t, uav))
        assert state.mission.state is MissionState.ALIGN
        assert out is not None
        assert out.setpoint is not None
        vn[name] = out.setpoint.vel_ned_m_s[0]
    assert abs(vn["off"]) < 0.05
    assert vn["on"] > 0.2, vn


def test_a_gust_holds_the_descent_off_above_the_commit_height_only() -> None:
    gate = replace(CFG, wind=replace(CFG.wind, lull_gate=True))
    setup = make_core(gate)
    state = on_deck_observation(setup, init_core(setup, 0.0), _obs(0.0, (0.0, 0.0, 0.0)))
    gusting = WindEstimate(
        t_s=0.0, vel_ned_m_s=(0.0, 0.0, 0.0), drag_ned_m_s2=(-6.0, 0.0), drag_mean_ned_m_s2=(-4.0, 0.0)
    )
    settled = replace(gusting, drag_ned_m_s2=(-4.2, 0.0))
    high, low = _uav(0.0, (0.0, 0.0, -3.0)), _uav(0.0, (0.0, 0.0, -0.5))
    assert _gust_holds_descent(gate, replace(state, wind=gusting), high)
    assert not _gust_holds_descent(gate, replace(state, wind=gusting), low)  # committed: no climb back
    assert not _gust_holds_descent(gate, replace(state, wind=settled), high)
    assert not _gust_holds_descent(CFG, replace(state, wind=gusting), high)  # the gate is off by default


def test_the_offset_counts_from_the_segment_between_the_pad_and_the_hold_point() -> None:
    hold = (1.5, 0.0)  # 1.5 m north (upwind) of the pad
    assert _offset_from_hold_m((0.75, 0.0), hold) == 0.0  # between the two: on the way down
    assert _offset_from_hold_m((1.5, 0.4), hold) == pytest.approx(0.4)
    assert _offset_from_hold_m((2.0, 0.0), hold) == pytest.approx(0.5)  # beyond the hold point
    assert _offset_from_hold_m((-0.3, 0.4), hold) == pytest.approx(0.5)  # downwind of the pad
    assert _offset_from_hold_m((0.3, 0.4), (0.0, 0.0)) == pytest.approx(0.5)  # no hold: from the pad


def test_heave_statistics_measure_a_sinusoidal_heave_and_forget_it() -> None:
    tau_s = 30.0
    stats = None
    for k in range(3000):  # 100 s at 30 Hz of a 2 m heave (std 2/sqrt 2 = 1.41 m) about z = -1 m
        t = k / 30.0
        stats = update_heave(stats, -1.0 + 2.0 * math.sin(2 * math.pi * t / 7.0), t, tau_s)
    assert stats is not None
    assert math.isclose(stats.std_m, 2.0 / math.sqrt(2.0), rel_tol=0.05), stats
    assert abs(stats.mean_z_ned_m + 1.0) < 0.1
    assert stats.observed_s == pytest.approx(2999 / 30.0)
    for k in range(int(5 * tau_s * 30)):  # the sea calms: five time constants later the heave is forgotten
        stats = update_heave(stats, -1.0, 100.0 + k / 30.0, tau_s)
    assert stats.std_m < 0.15


def test_the_waiting_drone_holds_its_height_over_the_mean_deck_not_the_heave() -> None:
    setup = make_core(CFG)
    state = init_core(setup, 0.0)
    for k in range(60):  # 2 s of a deck heaving 1 m: the estimator is not ready (held prediction)
        t = k / 30.0
        obs = _obs(t, (0.0, 0.0, math.sin(2 * math.pi * t / 4.0)))
        state = on_deck_observation(setup, on_frame(state, t), obs)
    assert state.pad is not None
    assert state.pad.heave is not None
    m = CFG.mission  # 2 s of observations: the prior heave (1 m) sets the waiting height, 4 m
    waiting_m = m.heave_clearance_m + m.heave_envelope_sigmas * max(
        state.pad.heave.std_m, m.heave_std_prior_m
    )
    target_z = state.pad.heave.waiting_deck_z_ned_m(m.heave_settle_s) - waiting_m
    state, out = tick(setup, state, _vehicle(2.0, _uav(2.0, (0.0, 0.0, target_z))))
    state, out = tick(setup, state, _vehicle(2.05, _uav(2.05, (0.0, 0.0, target_z))))
    assert state.mission.state is MissionState.ALIGN
    assert out.prediction is not None
    assert out.setpoint is not None
    assert abs(out.setpoint.vel_ned_m_s[2]) < 0.05, "the waiting drone chases the heave"
    assert out.prediction_source == "held"  # logged as the estimator gave it; the controller gets the mean
    assert out.control is not None
    assert out.control.trajectory is not None
    plan_z = out.control.trajectory.pos_ned_m[:, 2]
    assert plan_z.max() - plan_z.min() < 0.02, "the waiting plan follows the heave"


def test_until_the_heave_settles_the_waiting_deck_is_the_highest_pad_seen() -> None:
    tau_s, settle_s = 30.0, 10.0
    stats = None
    for k in range(60):  # 2 s from a crest (z = -2) into the trough of a 2 m, 8 s heave
        t = k / 30.0
        stats = update_heave(stats, -2.0 * math.cos(2 * math.pi * t / 8.0), t, tau_s)
    assert stats is not None
    assert stats.high_z_ned_m == pytest.approx(-2.0)
    assert stats.mean_z_ned_m > -1.8  # the first seconds' mean is the crest's slope, not the deck's mean
    assert stats.waiting_deck_z_ned_m(settle_s) == stats.high_z_ned_m  # not lower than the crest seen
    assert stats.waiting_deck_z_ned_m(1.0) == stats.mean_z_ned_m  # settled: the mean


def _aligning_state(setup: CoreSetup, heave_m: float) -> CoreState:
    state = init_core(setup, 0.0)
    for k in range(60):
        t = k / 30.0
        obs = _obs(t, (0.0, 0.0, heave_m * math.sin(2 * math.pi * t / 4.0)))
        state = on_deck_observation(setup, on_frame(state, t), obs)
    return state


@pytest.mark.parametrize("guard_m", [1.0, 0.0])
def test_a_crest_predicted_within_the_guard_raises_the_waiting_drone(guard_m: float) -> None:
    cfg = replace(CFG, mission=replace(CFG.mission, deck_guard_m=guard_m))
    setup = make_core(cfg)
    state = _aligning_state(setup, 0.0)  # a still deck at z = 0 so far: the drone waits 4 m over it
    assert state.pad is not None
    assert state.pad.heave is not None
    uav_z = state.pad.heave.waiting_deck_z_ned_m(cfg.mission.heave_settle_s) - 4.0
    n = setup.prediction_n
    dt = cfg.control.dt_pred_s
    zeros = np.zeros(n)

    def prediction(t0: float, crest_m: float) -> DeckPrediction:  # rising linearly to crest_m above
        z = np.linspace(0.0, -crest_m, n)
        return DeckPrediction(t0_s=t0, dt_s=dt, roll_rad=zeros, pitch_rad=zeros, z_ned_m=z)

    vz: dict[float, float] = {}
    for crest in (1.0, 3.5):  # 3.5 m: the gear (0.2 m) 0.3 m above the crest, inside a 1 m guard
        s = state
        for t in (2.0, 2.05, 2.1):
            s, out = tick(
                setup, s, _vehicle(t, _uav(t, (0.0, 0.0, uav_z))), truth_prediction=prediction(t, crest)
            )
        assert s.mission.state is MissionState.ALIGN
        assert out.setpoint is not None
        vz[crest] = out.setpoint.vel_ned_m_s[2]
    assert abs(vz[1.0]) < 0.05  # a crest that clears the guard changes nothing
    if guard_m > 0.0:
        assert vz[3.5] < -0.3, vz  # climbing away from the crest
    else:
        assert abs(vz[3.5]) < 0.05, vz


def _gated(**changes: float | bool) -> Config:
    return replace(CFG, mission=replace(CFG.mission, descent_gate=True, descent_gate_sigmas=0.0, **changes))


def _rolling(t0_s: float, n: int, level_at_s: float) -> DeckPrediction:
    """A still deck at z = 0 rolling through level at ``t0_s + level_at_s``, 0.3 rad/s."""
    t = 0.02 * np.arange(n)
    return DeckPrediction(
        t0_s=t0_s, dt_s=0.02, roll_rad=0.3 * (t - level_at_s), pitch_rad=np.zeros(n), z_ned_m=np.zeros(n)
    )


@pytest.mark.parametrize("gate", [False, True])
def test_the_descent_gate_waits_low_until_a_level_contact_is_within_reach(gate: bool) -> None:
    cfg = _gated() if gate else replace(CFG, mission=replace(CFG.mission, descent_gate=False))
    setup = make_core(cfg)
    state = _aligning_state(setup, 0.0)  # a still deck at z = 0
    assert state.pad is not None
    n = setup.prediction_n
    high = _uav(2.0, (0.0, 0.0, -2.7))  # the gear 2.5 m over the deck
    low = _uav(2.0, (0.0, 0.0, -0.7))  # the gear 0.5 m over it
    tilted = _rolling(2.0, n, level_at_s=10.0)  # level only far beyond the horizon
    level_soon = _rolling(2.0, n, level_at_s=1.0)
    s, landing, steer, height = _steer_landing(
        cfg, state, state.pad, tilted, low, True, 5.2, 2.0, gated=cfg.mission.descent_gate
    )
    if not gate:  # off: the landing tick lands on the prediction, as it always did
        assert (landing, steer, height) == (True, tilted, 5.2)
        return
    assert not landing
    assert not s.descent_committed
    assert height == cfg.mission.descent_gate_wait_height_m  # waits low over the mean deck
    assert steer.z_ned_m == pytest.approx(np.zeros(n))
    s, landing, _, _ = _steer_landing(
        cfg, state, state.pad, level_soon, high, True, 5.2, 2.0, gated=cfg.mission.descent_gate
    )
    assert not landing  # level in 1 s but 2.5 m up: out of reach
    s, landing, steer, height = _steer_landing(
        cfg, state, state.pad, level_soon, low, True, 5.2, 2.0, gated=cfg.mission.descent_gate
    )
    assert landing
    assert s.descent_committed
    assert (steer, height) == (level_soon, 5.2)


def test_a_committed_descent_waves_off_above_the_decision_height_only() -> None:
    cfg = _gated()
    setup = make_core(cfg)
    state = _aligning_state(setup, 0.0)
    assert state.pad is not None
    committed = replace(state, descent_committed=True)
    tilted = _rolling(2.0, setup.prediction_n, level_at_s=10.0)
    above = _uav(2.0, (0.0, 0.0, -1.0))  # the gear 0.8 m over the deck, above the 0.3 m decision height
    s, landing, _, _ = _steer_landing(
        cfg, committed, state.pad, tilted, above, True, 5.2, 2.0, gated=cfg.mission.descent_gate
    )
    assert (landing, s.descent_committed, s.wave_offs) == (False, False, 1)
    below = _uav(2.0, (0.0, 0.0, -0.4))  # the gear 0.2 m over it: finish the landing
    s, landing, _, _ = _steer_landing(
        cfg, committed, state.pad, tilted, below, True, 5.2, 2.0, gated=cfg.mission.descent_gate
    )
    assert (landing, s.descent_committed, s.wave_offs) == (True, True, 0)
    s, landing, _, _ = _steer_landing(cfg, committed, state.pad, tilted, above, False, 5.2, 2.0, gated=True)
    assert (landing, s.descent_committed, s.wave_offs) == (False, False, 0)  # not landing: forgotten


def test_the_descent_gate_does_not_wait_in_a_gale_when_a_drag_limit_is_set() -> None:
    gale = WindEstimate(t_s=0.0, vel_ned_m_s=(0.0, 0.0, 0.0), drag_mean_ned_m_s2=(-4.0, 3.0))  # 5 m/s^2
    breeze = replace(gale, drag_mean_ned_m_s2=(-2.4, 1.8))  # 3 m/s^2
    limited = _gated(descent_gate_max_drag_m_s2=4.6)
    assert _too_windy_to_wait(limited, gale)
    assert not _too_windy_to_wait(limited, breeze)
    assert not _too_windy_to_wait(limited, None)  # no estimate yet: the gate as configured
    assert not _too_windy_to_wait(limited, replace(gale, drag_mean_ned_m_s2=(math.nan, 0.0)))
    assert not _too_windy_to_wait(_gated(), gale)  # 0, the default: whatever the wind


@pytest.mark.parametrize("rate_deg_s", [0.0, 0.5])
def test_a_patient_descent_gate_takes_a_less_level_deck_after_a_long_wait(rate_deg_s: float) -> None:
    cfg = _gated(descent_gate_patience_deg_s=rate_deg_s, descent_gate_patience_delay_s=10.0)
    setup = make_core(cfg)
    state = _aligning_state(setup, 0.0)  # a still deck at z = 0
    assert state.pad is not None
    n = setup.prediction_n
    roll = np.full(n, math.radians(9.5))  # still, tilted 9.5 deg: over the 8 deg limit
    tilted = DeckPrediction(t0_s=2.0, dt_s=0.02, roll_rad=roll, pitch_rad=np.zeros(n), z_ned_m=np.zeros(n))
    low = _uav(2.0, (0.0, 0.0, -0.7))  # the gear 0.5 m over the deck
    landed = {}
    for waited_s in (1.0, 30.0):
        waiting = replace(state, mission=replace(state.mission, land_gate_s=2.0 - waited_s))
        _, landed[waited_s], _, _ = _steer_landing(
            cfg, waiting, state.pad, tilted, low, True, 5.2, 2.0, gated=True
        )
    assert not landed[1.0]
    assert landed[30.0] is (rate_deg_s > 0.0), landed  # 8 + 4 deg after 30 s: 9.5 deg will do


@pytest.mark.parametrize("sigmas", [0.0, 1.0])
def test_the_rising_deck_guard_allows_for_the_heave_forecast_std(sigmas: float) -> None:
    cfg = replace(CFG, mission=replace(CFG.mission, deck_guard_sigmas=sigmas))
    setup = make_core(cfg)
    state = _aligning_state(setup, 0.0)  # a still deck at z = 0 so far
    assert state.pad is not None
    n = setup.prediction_n
    zeros = np.zeros(n)
    crest = np.linspace(0.0, -1.5, n)  # rising to 1.5 m: clears a drone 4 m up by 2.5 - 0.2 m of gear
    forecast = DeckPrediction(
        t0_s=2.0,
        dt_s=0.02,
        roll_rad=zeros,
        pitch_rad=zeros,
        z_ned_m=crest,
        roll_std_rad=zeros,
        pitch_std_rad=zeros,
        z_std_m=np.full(n, 1.5),
    )
    uav = _uav(2.0, (0.0, 0.0, -4.0))
    _, landing, steer, _ = _steer_landing(cfg, state, state.pad, forecast, uav, False, 4.0, 2.0, gated=False)
    assert not landing
    # guard 1 m: the deck may come to 4 - 0.2 - 1 = 2.8 m under the drone's height reference
    top_m = -float(steer.z_ned_m.min())
    if sigmas > 0.0:  # 1.5 m + 1.5 m of std = 3 m: the wait raised by 0.2 m
        assert top_m == pytest.approx(0.2, abs=1e-6), top_m
    else:
        assert top_m == pytest.approx(0.0, abs=1e-6), top_m


def test_the_descent_gate_does_not_wait_once_the_gale_mean_reaches_the_wind_s_gale_limit() -> None:
    """wind.gale_drag_m_s2 reads the drag's gale mean (not the slow mean a gust moves), and only
    after wind.gale_min_observed_s of samples."""
    gale = WindEstimate(
        t_s=0.0,
        vel_ned_m_s=(0.0, 0.0, 0.0),
        drag_mean_ned_m_s2=(-2.4, 1.8),  # 3 m/s^2: a lull in the slow mean
        drag_gale_mean_ned_m_s2=(-4.0, 3.0),  # 5 m/s^2
        drag_observed_s=40.0,
    )
    cfg = _gated()
    on = replace(cfg, wind=replace(cfg.wind, gale_drag_m_s2=4.8))
    off = replace(cfg, wind=replace(cfg.wind, gale_drag_m_s2=0.0))
    assert _too_windy_to_wait(on, gale)
    assert not _too_windy_to_wait(off, gale)  # 0: off, whatever the wind
    assert not _too_windy_to_wait(on, replace(gale, drag_gale_mean_ned_m_s2=(-3.6, 2.7)))  # 4.5
    assert not _too_windy_to_wait(on, replace(gale, drag_observed_s=10.0))  # too short a mean yet
    gusty = replace(gale, drag_mean_ned_m_s2=(-4.0, 3.0), drag_gale_mean_ned_m_s2=(-2.4, 1.8))
    assert not _too_windy_to_wait(on, gusty)  # a gust lifts the slow mean, not the gale mean


@pytest.mark.parametrize("hold_m_s", [0.0, 0.3])
def test_a_drone_above_its_wait_does_not_sink_towards_a_rising_deck_with_wait_hold_rise(
    hold_m_s: float,
) -> None:
    cfg = replace(CFG, mission=replace(CFG.mission, wait_hold_rise_m_s=hold_m_s))
    setup = make_core(cfg)
    state = _aligning_state(setup, 0.0)  # a still deck at z = 0 so far
    assert state.pad is not None
    n = setup.prediction_n
    dt = cfg.control.dt_pred_s
    zeros = np.zeros(n)
    rising = -1.0 * dt * np.arange(n)  # rising at 1 m/s
    forecast = DeckPrediction(t0_s=2.0, dt_s=dt, roll_rad=zeros, pitch_rad=zeros, z_ned_m=rising)
    uav = _uav(2.0, (0.0, 0.0, -4.0))  # 4 m up, its wait 2 m over the deck
    _, landing, steer, _ = _steer_landing(cfg, state, state.pad, forecast, uav, False, 2.0, 2.0, gated=False)
    assert not landing
    reference_z = steer.z_ned_m - 2.0  # where the drone is told to be (NED)
    if hold_m_s > 0.0:
        assert reference_z.max() <= -4.0 + 1e-9, reference_z.max()  # holds its height
    else:
        assert reference_z.max() > -3.9, reference_z.max()  # sinks towards its wait


@pytest.mark.parametrize("hold", [False, True])
def test_a_drone_does_not_sink_before_the_heave_is_measured_with_hold_until_heave_settled(hold: bool) -> None:
    cfg = replace(CFG, mission=replace(CFG.mission, hold_until_heave_settled=hold))
    setup = make_core(cfg)
    state = _aligning_state(setup, 0.0)  # 2 s of a still deck at z = 0: under heave_settle_s
    assert state.pad is not None
    n = setup.prediction_n
    zeros = np.zeros(n)
    still = DeckPrediction(
        t0_s=2.0, dt_s=cfg.control.dt_pred_s, roll_rad=zeros, pitch_rad=zeros, z_ned_m=zeros
    )
    uav = _uav(2.0, (0.0, 0.0, -6.0))  # 6 m up, its wait 4 m over the deck
    _, _, steer, _ = _steer_landing(cfg, state, state.pad, still, uav, False, 4.0, 2.0, gated=False)
    reference_z = float(steer.z_ned_m.max()) - 4.0
    assert reference_z == pytest.approx(-6.0 if hold else -4.0, abs=0.05), reference_z
