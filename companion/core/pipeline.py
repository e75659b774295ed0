"""The companion's whole functional core, one step at a time: the same code flies and is simulated.

The asyncio app (:mod:`companion.app`) and the lockstep landing runner (:mod:`sitl_sim.episode`)
both drive exactly these functions; only where inputs come from and where outputs go differ.

Per camera frame
    :func:`on_frame` (a frame arrived, pad found or not); :func:`fuse_pad_pose` (the pad's pose in
    the camera, fused with the vehicle's state at the capture instant into a world-frame deck
    observation) or, with a world-frame observation already, :func:`on_deck_observation` feed the
    deck-motion estimator and the pad-position filter.
Every ``fft_interval_s``
    ``setup.estimator.identify_due / begin_identification / identify / apply_identification`` —
    the heavy ``identify`` is pure and thread-safe, so the app runs it in an executor; see
    :func:`identification_window` and :func:`apply_identification`.
Per control tick (``control.rate_hz``)
    :func:`tick`: the mission state machine decides what to do from a :class:`VehicleStatus`, the
    estimator's health and the pad track; the reference it asks for becomes a
    :class:`~companion.core.records.VelocitySetpoint` (the MPC for tracking and landing). The caller
    measures how long the tick's compute took and reports it with :func:`report_compute`, which the
    mission sees as MPC health on the next tick.

Nothing here reads a clock, sleeps, or touches a socket; every time is passed in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from companion.config.model import Config
from companion.core.control.anchor import plan_anchored_state
from companion.core.control.disturbance import (
    WindEstimate,
    drift_allowance_m,
    feed_forward_m_s,
    heading_into_wind_rad,
    in_gale,
    in_gust,
    observe_disturbance,
    upwind_hold_ne_m,
    yaw_rate_into_wind_rad_s,
)
from companion.core.control.methods import LandingMethod, make_method
from companion.core.control.records import (
    ControllerState,
    ControlOutput,
    ControlReference,
    HoldReason,
    PredictedTrajectory,
)
from companion.core.control.tracker import plan_reusable
from companion.core.mission import machine as mission
from companion.core.mission.descent_gate import descent_window, patient_tilt_limit_rad
from companion.core.mission.records import (
    Landed,
    MissionCommand,
    MissionInput,
    MissionState,
    MissionStatus,
    MpcHealth,
    Reference,
    Transition,
)
from companion.core.records import (
    DeckObservation,
    DeckPrediction,
    PadPoseInCamera,
    RecordError,
    UavState,
    VelocitySetpoint,
)
from companion.core.touchdown import deck_tilt_rad as tilt_of
from companion.core.vision.camera_model import intrinsics_from_config, project_px
from companion.core.vision.errors import VisionError
from companion.core.vision.geometry import camera_pose_in_world
from companion.core.vision.world import deck_observation, interpolate_uav_state
from companion.core.waves import (
    IdentifiedModes,
    NotReady,
    ObservationWindow,
    WaveEstimator,
    WaveHealth,
    WavesState,
)
from companion.core.waves import make_estimator as make_wave_estimator

__all__ = [
    "CoreSetup",
    "CoreState",
    "FusionRejected",
    "HeaveStats",
    "PadTrack",
    "TickOutput",
    "VehicleStatus",
    "adopt_tick",
    "apply_identification",
    "deck_tilt_rad",
    "fuse_pad_pose",
    "identification_window",
    "init_core",
    "make_core",
    "on_deck_observation",
    "on_frame",
    "planned_touchdown_tilt_rad",
    "report_compute",
    "tick",
    "update_heave",
]


@dataclass(frozen=True, kw_only=True)
class CoreSetup:
    """Everything fixed for a flight: the config, the deck-motion estimator and the landing method.

    ``prediction_n`` samples at ``control.dt_pred_s`` cover the horizon the method needs (the MPC's
    M_p steps; the touchdown planners look further ahead)."""

    cfg: Config
    estimator: WaveEstimator
    controller: LandingMethod
    prediction_n: int


def make_core(cfg: Config, *, method: str = "mpc-ne", waves_method: str | None = None) -> CoreSetup:
    """Build the core for landing ``method`` (``mpc-ne``, ``standard``, ``shrinking-horizon``,
    ``oracle``) and deck-motion ``waves_method`` (default ``cfg.waves.method``)."""
    controller = make_method(method, cfg.control)
    n = math.ceil(controller.prediction_horizon_s / cfg.control.dt_pred_s - 1e-9) + 1
    return CoreSetup(
        cfg=cfg,
        estimator=make_wave_estimator(cfg.waves, waves_method),
        controller=controller,
        prediction_n=max(n, cfg.control.horizon_steps + 1),
    )


@dataclass(frozen=True, kw_only=True, slots=True)
class HeaveStats:
    """Running statistics of the observed pad height over ~``mission.heave_window_s``.

    Every observation has weight 1 and older weights decay by a = exp(-dt/tau), so the statistics
    forget on the time scale tau whatever the frame rate, and are unbiased from the first seconds
    (normalised by the weights' sum ``weight``). ``mean_z_ned_m``: the weighted mean pad z (NED, m);
    ``std_m``: the weighted standard deviation of the observations about it, the heave's scale
    (observation noise included: a few cm). ``high_z_ned_m``: the highest pad seen (least NED z)
    since the first observation.
    """

    mean_z_ned_m: float
    var_m2: float
    weight: float
    first_t_s: float
    last_t_s: float
    high_z_ned_m: float = math.inf

    def waiting_deck_z_ned_m(self, settle_s: float) -> float:
        """The deck height (NED z, m) a waiting drone holds its height over: the mean pad height, but
        until ``settle_s`` of observations no lower than the highest pad seen. The mean of the first
        seconds of a 7 s sea is the trough's or the crest's, not the mean: a drone holding its height
        over a trough descends into the next crest (rough, tuning seeds: 3 of 6 first contacts in
        the first 5 s)."""
        if self.observed_s >= settle_s:
            return self.mean_z_ned_m
        return min(self.mean_z_ned_m, self.high_z_ned_m)

    @property
    def observed_s(self) -> float:
        """How long the pad height has been observed."""
        return self.last_t_s - self.first_t_s

    @property
    def std_m(self) -> float:
        return math.sqrt(max(self.var_m2, 0.0))


def update_heave(stats: HeaveStats | None, z_ned_m: float, t_s: float, tau_s: float) -> HeaveStats:
    """``stats`` after one more pad height ``z_ned_m``, observed at ``t_s``: West's
    incremental weighted mean and variance (W' = a W + 1, m' = m + (z - m)/W',
    v' = (a W v + (z - m)(z - m'))/W')."""
    if stats is None:
        return HeaveStats(
            mean_z_ned_m=z_ned_m, var_m2=0.0, weight=1.0, first_t_s=t_s, last_t_s=t_s, high_z_ned_m=z_ned_m
        )
    a = math.exp(-max(t_s - stats.last_t_s, 0.0) / tau_s)
    w_old = a * stats.weight
    w_new = w_old + 1.0
    delta = z_ned_m - stats.mean_z_ned_m
    mean = stats.mean_z_ned_m + delta / w_new
    var = (w_old * stats.var_m2 + delta * (z_ned_m - mean)) / w_new
    return HeaveStats(
        mean_z_ned_m=mean,
        var_m2=var,
        weight=w_new,
        first_t_s=stats.first_t_s,
        last_t_s=max(t_s, stats.last_t_s),
        high_z_ned_m=min(stats.high_z_ned_m, z_ned_m),
    )


@dataclass(frozen=True, kw_only=True, slots=True)
class PadTrack:
    """The pad's filtered world position (NED, m) and the time and pose of its last observation.

    ``pos_ned_m`` low-pass filters the observed pad centre (heave and noise averaged out) with time
    constant ``mission.pad_filter_tau_s``; ``vel_ned_m_s`` is its drift rate. ``heave``: the running
    statistics of the observed pad height (``mission.heave_window_s``), for heave-aware waiting.
    """

    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    last: DeckObservation
    heave: HeaveStats | None = None


@dataclass(frozen=True, kw_only=True)
class CoreState:
    """The whole memory of the core between steps. Immutable; every function returns a new one."""

    waves: WavesState
    control: ControllerState
    mission: MissionStatus
    pad: PadTrack | None = None
    last_frame_t_s: float = -math.inf
    mpc_health: MpcHealth = MpcHealth.IDLE
    mpc_overruns: int = 0
    plan: PredictedTrajectory | None = None
    station_ned_m: tuple[float, float] | None = None
    wind: WindEstimate | None = None
    descent_committed: bool = False
    wave_offs: int = 0


def init_core(setup: CoreSetup, t_s: float, *, seed: int = 0) -> CoreState:
    """The core before the first frame or tick, at companion time ``t_s``. ``seed`` feeds the
    baselines that draw random numbers (standard MPC's random descent delay)."""
    return CoreState(
        waves=setup.estimator.init(),
        control=setup.controller.initial_state(seed),
        mission=mission.initial_status(t_s),
    )


def on_frame(state: CoreState, t_s: float) -> CoreState:
    """A camera frame arrived at ``t_s`` (whether or not the pad was found in it)."""
    return replace(state, last_frame_t_s=max(state.last_frame_t_s, t_s))


def on_deck_observation(setup: CoreSetup, state: CoreState, obs: DeckObservation) -> CoreState:
    """Feed one world-frame deck observation to the estimator and the pad track."""
    waves = setup.estimator.observe(state.waves, obs)
    m = setup.cfg.mission
    return replace(state, waves=waves, pad=_track_pad(state.pad, obs, m.pad_filter_tau_s, m.heave_window_s))


@dataclass(frozen=True, kw_only=True, slots=True)
class FusionRejected:
    """A pad pose that gave no deck observation, and why (the telemetry did not bracket the capture
    time: the interpolation's reason; or the pose was not usable: the error's class name)."""

    reason: str
    detail: str = ""


def fuse_pad_pose(
    setup: CoreSetup,
    state: CoreState,
    pose: PadPoseInCamera,
    samples: Sequence[UavState],
    *,
    cov_rvec_tvec: npt.NDArray[np.float64] | None = None,
    camera_tilt_rad: tuple[float, float] | None = None,
) -> tuple[CoreState, DeckObservation | FusionRejected]:
    """Pose -> deck observation -> estimator: the vehicle's state at the capture time
    (interpolated in ``samples``, the telemetry around ``pose.t_s``) turns the pad's pose in the
    camera into a world-frame :class:`DeckObservation`, which :func:`on_deck_observation` takes in.
    ``cov_rvec_tvec`` (6, 6): the pose's covariance when vision measured it; ``camera_tilt_rad``:
    a gimballed camera's platform (roll, pitch) at capture (see :func:`deck_observation`). The state
    is unchanged when the pose is rejected."""
    uav = interpolate_uav_state(samples, pose.t_s)
    if not isinstance(uav, UavState):
        return state, FusionRejected(reason=uav.reason.value)
    try:
        obs = deck_observation(
            pose, uav, setup.cfg.camera, cov_rvec_tvec=cov_rvec_tvec, camera_tilt_rad=camera_tilt_rad
        )
    except (VisionError, RecordError) as err:
        return state, FusionRejected(reason=type(err).__name__, detail=str(err))
    return on_deck_observation(setup, state, obs), obs


def _track_pad(track: PadTrack | None, obs: DeckObservation, tau_s: float, heave_tau_s: float) -> PadTrack:
    if track is None:
        heave = update_heave(None, obs.pos_ned_m[2], obs.t_s, heave_tau_s)
        return PadTrack(pos_ned_m=obs.pos_ned_m, vel_ned_m_s=(0.0, 0.0, 0.0), last=obs, heave=heave)
    dt_s = obs.t_s - track.last.t_s
    if dt_s <= 0.0:
        return track  # out-of-order or duplicate: the estimator counts it, the track ignores it
    heave = update_heave(track.heave, obs.pos_ned_m[2], obs.t_s, heave_tau_s)
    w = 1.0 - math.exp(-dt_s / tau_s)
    new_pos = tuple(p + w * (o - p) for p, o in zip(track.pos_ned_m, obs.pos_ned_m, strict=True))
    inst_vel = tuple((n - p) / dt_s for n, p in zip(new_pos, track.pos_ned_m, strict=True))
    vel = tuple(v + w * (iv - v) for v, iv in zip(track.vel_ned_m_s, inst_vel, strict=True))
    return PadTrack(
        pos_ned_m=(new_pos[0], new_pos[1], new_pos[2]),
        vel_ned_m_s=(vel[0], vel[1], vel[2]),
        last=obs,
        heave=heave,
    )


def identification_window(
    setup: CoreSetup, state: CoreState, t_s: float
) -> tuple[CoreState, ObservationWindow | None]:
    """If an identification is due at ``t_s``, mark it started and return its window (else None).
    Run ``setup.estimator.identify(window)`` (heavy, pure) wherever suits, then
    :func:`apply_identification`."""
    if not setup.estimator.identify_due(state.waves, t_s):
        return state, None
    waves, window = setup.estimator.begin_identification(state.waves, t_s)
    return replace(state, waves=waves), window


def apply_identification(setup: CoreSetup, state: CoreState, modes: IdentifiedModes) -> CoreState:
    """Take an identification's result into the estimator (cheap)."""
    return replace(state, waves=setup.estimator.apply_identification(state.waves, modes))


@dataclass(frozen=True, kw_only=True, slots=True)
class VehicleStatus:
    """What the autopilot link (or the lockstep simulator) says about the vehicle at ``t_s``.

    Ages are seconds on the companion clock (``math.inf``: never). ``uav`` is the newest telemetry
    sample (NED). ``battery_frac`` in [0, 1] or None when unknown. ``engage_count`` and
    ``release_count``: the operator's engage and release commands received so far.
    """

    t_s: float
    uav: UavState | None
    heartbeat_age_s: float
    telemetry_age_s: float
    armed: bool
    offboard: bool
    landed: Landed
    battery_frac: float | None = None
    engage_count: int = 0
    release_count: int = 0


@dataclass(frozen=True, kw_only=True)
class TickOutput:
    """What one control tick produced.

    ``setpoint`` is what to stream now, or None when the mission says stop commanding (link lost,
    relinquished, done). ``command`` carries the mode/arming requests for the shell to carry out.
    ``prediction_source`` says where ``prediction`` came from: ``estimator``, ``held`` (the last
    observed deck pose held constant, before the estimator is ready) or ``truth``; "" when none.
    """

    t_s: float
    setpoint: VelocitySetpoint | None
    command: MissionCommand
    transitions: tuple[Transition, ...]
    health: WaveHealth
    prediction: DeckPrediction | None
    control: ControlOutput | None
    prediction_source: str = ""


def tick(
    setup: CoreSetup,
    state: CoreState,
    vehicle: VehicleStatus,
    *,
    truth_prediction: DeckPrediction | None = None,
) -> tuple[CoreState, TickOutput]:
    """One control tick at ``vehicle.t_s``.

    ``truth_prediction`` replaces the estimator's prediction (numerical comparisons and the oracle:
    the true future of the deck); in flight it is None.
    """
    t_s = vehicle.t_s
    if vehicle.uav is not None:
        state = replace(state, wind=observe_disturbance(state.wind, vehicle.uav, setup.cfg.wind))
    health = setup.estimator.health(state.waves, t_s)
    inp = _mission_input(state, vehicle, health, setup.cfg, truth_known=truth_prediction is not None)
    step = mission.step(state.mission, inp, setup.cfg.mission)
    command = step.command
    state = replace(state, mission=step.status)
    setpoint: VelocitySetpoint | None
    prediction: DeckPrediction | None = None
    source = ""
    control: ControlOutput | None = None
    ref = command.reference
    if ref not in (Reference.TRACK_PAD, Reference.LAND_ON_PAD):
        state = replace(state, plan=None)  # the next MPC engagement starts from the measured state
    if not command.keep_station:
        state = replace(state, station_ned_m=None)
    elif state.station_ned_m is None and vehicle.uav is not None:
        state = replace(state, station_ned_m=(vehicle.uav.pos_ned_m[0], vehicle.uav.pos_ned_m[1]))
    if not command.stream or ref is Reference.NONE:
        setpoint = None
    elif ref in (Reference.STOP, Reference.CLIMB):
        vn, ve = _station_keeping(setup, state, vehicle.uav)
        vd = -command.climb_rate_m_s if ref is Reference.CLIMB else 0.0
        yaw_rate = _station_yaw_rate(setup, state, vehicle.uav)
        setpoint = VelocitySetpoint(t_s=t_s, vel_ned_m_s=(vn, ve, vd), yaw_rate_rad_s=yaw_rate)
    elif ref is Reference.PRESS_DOWN:
        setpoint = VelocitySetpoint(
            t_s=t_s, vel_ned_m_s=(0.0, 0.0, command.descent_rate_m_s), yaw_rate_rad_s=0.0
        )
    elif vehicle.uav is None or state.pad is None:
        setpoint = VelocitySetpoint.hold_at(t_s)
    else:
        # never descend on a prediction the estimator does not trust, nor (wind.lull_gate) in a gust
        landing = (
            ref is Reference.LAND_ON_PAD
            and command.j2_enabled
            and inp.predictor_confident
            and not _gust_holds_descent(setup.cfg, state, vehicle.uav)
        )
        prediction, source, seen = _tick_prediction(setup, state, t_s, truth_prediction, landing=landing)
        track = state.pad
        gated = (
            setup.cfg.mission.descent_gate
            and command.gate_descent
            and setup.controller.name in _GATED_METHODS
            and not _too_windy_to_wait(setup.cfg, state.wind)
        )
        state, landing, steer_by, height_m = _steer_landing(
            setup.cfg,
            state,
            track,
            seen,
            vehicle.uav,
            landing,
            command.height_above_pad_m,
            t_s,
            gated=gated,
        )
        aim_n, aim_e = _aim_offset_ne_m(setup.cfg, state, inp, vehicle.uav)
        pad = track.pos_ned_m
        reference = ControlReference(
            pad_pos_ned_m=(pad[0] + aim_n, pad[1] + aim_e, pad[2]),
            yaw_rad=_reference_heading(setup, state, vehicle.uav),
            height_above_deck_m=height_m,
        )
        uav = plan_anchored_state(vehicle.uav, state.plan, t_s, setup.cfg.control.dt_pred_s)
        control = setup.controller.step(state.control, uav, reference, steer_by, landing, t_s)
        state = replace(state, control=control.state, plan=control.trajectory)
        setpoint = control.setpoint
    state, setpoint = _with_wind(setup, state, setpoint, ref)
    return state, TickOutput(
        t_s=t_s,
        setpoint=setpoint,
        command=command,
        transitions=step.transitions,
        health=health,
        prediction=prediction,
        control=control,
        prediction_source=source,
    )


def _aim_offset_ne_m(cfg: Config, state: CoreState, inp: MissionInput, uav: UavState) -> tuple[float, float]:
    """Where the MPC aims relative to the pad (north, east; m): the approach point on ALIGN's approach
    leg from downwind, else the hold point (:func:`_hold_offset_ne_m`)."""
    aim = mission.approach_target_offset_ne_m(state.mission, inp)
    return aim if aim != (0.0, 0.0) else _hold_offset_ne_m(cfg, state, uav)


def _gust_holds_descent(cfg: Config, state: CoreState, uav: UavState) -> bool:
    """``wind.lull_gate``: a gust is on (:func:`~companion.core.control.disturbance.in_gust`) and the
    drone is still above ``wind.lull_commit_height_m`` over the filtered pad, so the descent waits."""
    if not cfg.wind.lull_gate or state.pad is None:
        return False
    height = state.pad.pos_ned_m[2] - uav.pos_ned_m[2]
    return height > cfg.wind.lull_commit_height_m and in_gust(state.wind, cfg.wind)


def _hold_offset_ne_m(cfg: Config, state: CoreState, uav: UavState | None) -> tuple[float, float]:
    """Where the drone holds relative to the pad while tracking it (north, east; m): the upwind hold
    (:func:`~companion.core.control.disturbance.upwind_hold_ne_m`) at its height above the filtered pad;
    over the pad in LAND without ``wind.upwind_hold_descent``."""
    if uav is None or state.pad is None:
        return 0.0, 0.0
    if state.mission.state is MissionState.LAND and not cfg.wind.upwind_hold_descent:
        return 0.0, 0.0
    return upwind_hold_ne_m(state.wind, state.pad.pos_ned_m[2] - uav.pos_ned_m[2], cfg.wind)


def pad_outside_image(uav: UavState, pad_pos_ned_m: tuple[float, float, float], cfg: Config) -> bool:
    """Whether the pad's centre at ``pad_pos_ned_m`` (NED, m) projects outside the camera's image (or
    behind it) for a camera fixed to the drone at ``uav``'s position and attitude (``[camera]``'s
    intrinsics, its plumb-bob distortion included, and mount): a drone leaning hard into the wind
    turns its camera off a pad that is still below it."""
    r_ned_cam, p_cam = camera_pose_in_world(
        uav.pos_ned_m, (uav.roll_rad, uav.pitch_rad, uav.yaw_rad), cfg.camera
    )
    pad_cam = r_ned_cam.T @ (np.asarray(pad_pos_ned_m, dtype=np.float64) - p_cam)
    if not pad_cam[2] > 1e-6:
        return True
    cam = cfg.camera
    u, v = project_px(intrinsics_from_config(cam), pad_cam, np.zeros(3), np.zeros(3))[0]
    return not (0.0 <= u < cam.width_px and 0.0 <= v < cam.height_px)


def _pad_lost_grace_s(cfg: Config, state: CoreState, uav: UavState | None) -> float:
    """``wind.lean_ride_out_s`` while the filtered pad lies outside the fixed camera's image at the
    drone's attitude (:func:`pad_outside_image`: the loss is the lean's, not the pad estimate's), else
    0 (the mission's own limits); 0 with the option off, without a pad track or with a gimbal."""
    grace = cfg.wind.lean_ride_out_s
    if not grace > 0.0 or uav is None or state.pad is None or cfg.camera.mount != "fixed":
        return 0.0
    return grace if pad_outside_image(uav, state.pad.pos_ned_m, cfg) else 0.0


def _offset_from_hold_m(rel_ne: tuple[float, float], hold_ne: tuple[float, float]) -> float:
    """The drone's horizontal distance (m) from the segment between the pad and the hold point: anywhere
    on it the pad is in view and under the drone's way down, so neither ALIGN's centring nor LAND's
    drift check counts the lag between the two against the drone."""
    ln = hold_ne[0] * hold_ne[0] + hold_ne[1] * hold_ne[1]
    k = 0.0 if ln <= 0.0 else max(0.0, min(1.0, (rel_ne[0] * hold_ne[0] + rel_ne[1] * hold_ne[1]) / ln))
    return math.hypot(rel_ne[0] - k * hold_ne[0], rel_ne[1] - k * hold_ne[1])


def _without_heave(
    prediction: DeckPrediction, pad: PadTrack, height_m: float | None, uav: UavState, cfg: Config
) -> DeckPrediction:
    """``prediction`` with its heave replaced by the deck a waiting drone holds its height over
    (:meth:`HeaveStats.waiting_deck_z_ned_m`). Chasing the heave gains nothing while waiting (the
    waiting height clears its envelope, :func:`companion.core.mission.machine.waiting_height_m`),
    and a deck heaving at 3 m/s cannot be followed within the drone's vertical speed limits.

    Rising-deck guard: where the predicted deck at any later step of the horizon would come within
    ``mission.deck_guard_m`` of the landing gear of a drone ``height_m`` above the waiting deck, the
    waiting deck is raised to keep that clearance (a crest beyond the envelope is climbed away from
    as soon as the prediction sees it; identical to the plain wait otherwise). The deck under a
    drone ``r`` off the pad centre rises up to ``r tan(tilt)`` above the pad (rough, tuning seeds: a
    drone waiting beside the pad met the rolling deck's edge, 2 m above the pad); with
    ``mission.deck_guard_sigmas`` the deck is taken that many of its heave forecast's std higher;
    with ``mission.wait_hold_rise_m_s`` a drone above its wait does not descend towards a deck rising
    faster than that, and with ``mission.hold_until_heave_settled`` not at all before the heave has
    been observed for ``heave_settle_s``.
    Not applied to a height within the guard of the deck (a descent to land now)."""
    if pad.heave is None:
        return prediction
    wait_z = pad.heave.waiting_deck_z_ned_m(cfg.mission.heave_settle_s)
    unsettled = pad.heave.observed_s < cfg.mission.heave_settle_s
    if height_m is not None and cfg.mission.hold_until_heave_settled and unsettled:
        wait_z = min(wait_z, uav.pos_ned_m[2] + height_m)  # heave unmeasured: no lower than now
    z = np.full(prediction.n, wait_z)
    margin_m = None if height_m is None else height_m - cfg.control.gear_height_m - cfg.mission.deck_guard_m
    if margin_m is not None and margin_m > 0.0 and cfg.mission.deck_guard_m > 0.0:  # not a descent to land
        lever_m = math.hypot(uav.pos_ned_m[0] - pad.pos_ned_m[0], uav.pos_ned_m[1] - pad.pos_ned_m[1])
        tilt = tilt_of(prediction.roll_rad, prediction.pitch_rad)
        under = prediction.z_ned_m - lever_m * np.tan(np.minimum(tilt, 1.2))  # the deck under the drone
        if cfg.mission.deck_guard_sigmas > 0.0 and prediction.z_std_m is not None:
            under = under - cfg.mission.deck_guard_sigmas * prediction.z_std_m  # its upper bound
        ahead = np.minimum.accumulate(under[::-1])[::-1]  # highest deck from each step on
        z = np.minimum(z, ahead + margin_m)
        if height_m is not None and _deck_rising_m_s(prediction) > cfg.mission.wait_hold_rise_m_s > 0.0:
            z = np.minimum(z, uav.pos_ned_m[2] + height_m)  # no lower than the drone is now
    return replace(prediction, z_ned_m=z, z_std_m=None)


def _deck_rising_m_s(prediction: DeckPrediction, over_s: float = 0.1) -> float:
    """The predicted deck's upward speed (m/s) over the first ``over_s`` of ``prediction``."""
    k = min(max(round(over_s / prediction.dt_s), 1), prediction.n - 1)
    if k < 1:
        return 0.0
    return -float(prediction.z_ned_m[k] - prediction.z_ned_m[0]) / (k * prediction.dt_s)


_GATED_METHODS = frozenset({"mpc-ne"})
"""The landing methods ``mission.descent_gate`` applies to: MPC-NE. The touchdown planners choose
their own touchdown time (the oracle is the limit reported against) and standard MPC is the paper's
baseline, so they see the landing flag as the mission gives it."""


def _too_windy_to_wait(cfg: Config, wind: WindEstimate | None) -> bool:
    """Whether the wind is too strong for the descent gate's wait: a gale (``wind.gale_drag_m_s2``
    against the drag's gale mean, :func:`~companion.core.control.disturbance.in_gale`), or the drag's
    slow mean at or above ``mission.descent_gate_max_drag_m_s2`` (0: never). In a gale, waiting for a
    level window lets the wind drift the drone past LAND's offset limit, and each climb back to
    reacquire costs a retry."""
    if in_gale(wind, cfg.wind):
        return True
    limit = cfg.mission.descent_gate_max_drag_m_s2
    if not limit > 0.0 or wind is None:
        return False
    mean = wind.drag_mean_m_s2
    return math.isfinite(mean) and mean >= limit


def _steer_landing(
    cfg: Config,
    state: CoreState,
    track: PadTrack,
    prediction: DeckPrediction,
    uav: UavState,
    landing: bool,
    height_m: float,
    t_s: float,
    *,
    gated: bool,
) -> tuple[CoreState, bool, DeckPrediction, float]:
    """Whether this tick lands (J2 on), the prediction the controller steers by and the height it
    holds over it: the prediction itself when landing; else the wait at ``height_m`` (the mission's)
    over the mean deck (:func:`_without_heave`). ``gated`` (``mission.descent_gate`` for the methods in
    :data:`_GATED_METHODS`; :mod:`companion.core.mission.descent_gate`): a landing tick descends only
    on a reachable level contact, and otherwise waits ``descent_gate_wait_height_m`` over the mean
    deck, low enough to reach a crest in about a second (the rising-deck guard climbing away from
    higher ones).

    The gate commits when :func:`descent_window` finds a contact. A committed descent goes on below
    ``descent_gate_decision_m`` or while a contact within ``descent_gate_keep_factor`` times the tilt
    limit is predicted; otherwise it waves off (counted in ``state.wave_offs``) and waits again."""
    m = cfg.mission
    if gated and landing:
        state, landing = _descent_gate(cfg, state, prediction, uav, t_s)
        if not landing:
            height_m = m.descent_gate_wait_height_m
    elif state.descent_committed:
        state = replace(state, descent_committed=False)
    if landing:
        return state, True, prediction, height_m
    return state, False, _without_heave(prediction, track, height_m, uav, cfg), height_m


def _descent_gate(
    cfg: Config, state: CoreState, prediction: DeckPrediction, uav: UavState, t_s: float
) -> tuple[CoreState, bool]:
    """The descent gate's decision on a landing tick (see :func:`_steer_landing`): the state with the
    commitment and wave-offs updated, and whether to descend."""
    m = cfg.mission
    gear_z = uav.pos_ned_m[2] + cfg.control.gear_height_m
    gate_s = state.mission.land_gate_s
    limit = patient_tilt_limit_rad(m, 0.0 if gate_s is None else t_s - gate_s)
    if state.descent_committed:
        if float(prediction.z_ned_m[0]) - gear_z <= m.descent_gate_decision_m:
            return state, True
        keep = limit * m.descent_gate_keep_factor
        if descent_window(m, prediction, t_s, gear_z, tilt_limit_rad=keep) is not None:
            return state, True
        return replace(state, descent_committed=False, wave_offs=state.wave_offs + 1), False
    if descent_window(m, prediction, t_s, gear_z, tilt_limit_rad=limit) is not None:
        return replace(state, descent_committed=True), True
    return state, False


def _reference_heading(setup: CoreSetup, state: CoreState, uav: UavState) -> float:
    """The MPC's heading reference: into the wind (``wind.yaw_into_wind``) or the current heading."""
    if not setup.cfg.wind.yaw_into_wind:
        return uav.yaw_rad
    return heading_into_wind_rad(state.wind, uav.yaw_rad, setup.cfg.wind)


def _station_yaw_rate(setup: CoreSetup, state: CoreState, uav: UavState | None) -> float:
    """Heading rate while station keeping: into the wind (``wind.yaw_into_wind``) or none."""
    if not setup.cfg.wind.yaw_into_wind or uav is None:
        return 0.0
    return yaw_rate_into_wind_rad_s(state.wind, uav.yaw_rad, setup.cfg.wind)


def _with_wind(
    setup: CoreSetup, state: CoreState, sp: VelocitySetpoint | None, ref: Reference
) -> tuple[CoreState, VelocitySetpoint | None]:
    """``sp`` with the disturbance observer's feed-forward added horizontally (``wind.feed_forward``;
    not to hold fallbacks, not in the mission's HOLD, whose contract is zero velocity, nor on the
    deck), and the state remembering what was sent."""
    active = ref is not Reference.PRESS_DOWN and state.mission.state is not MissionState.HOLD
    if sp is not None and not sp.hold and setup.cfg.wind.feed_forward and active:
        fn, fe = feed_forward_m_s(state.wind, setup.cfg.wind)
        v = sp.vel_ned_m_s
        sp = replace(sp, vel_ned_m_s=(v[0] + fn, v[1] + fe, v[2]))
    if state.wind is None:
        return state, sp
    sent = None if sp is None else (sp.vel_ned_m_s[0], sp.vel_ned_m_s[1])
    return replace(state, wind=replace(state.wind, last_setpoint_ne_m_s=sent)), sp


def adopt_tick(current: CoreState, ticked: CoreState) -> CoreState:
    """``current`` with the fields :func:`tick` owns taken from ``ticked`` (the state a tick returned).

    The app runs a tick on a snapshot while frames, observations and identifications go on updating
    the rest of the state (waves, pad track, frame time); this merges the two halves. The tick owns
    the mission, the controller state, the last plan, the station-keeping point, the wind estimate and
    the descent gate's commitment and wave-off count."""
    return replace(
        current,
        mission=ticked.mission,
        control=ticked.control,
        plan=ticked.plan,
        station_ned_m=ticked.station_ned_m,
        wind=ticked.wind,
        descent_committed=ticked.descent_committed,
        wave_offs=ticked.wave_offs,
    )


def report_compute(setup: CoreSetup, state: CoreState, output: TickOutput, elapsed_s: float) -> CoreState:
    """Tell the core how long the tick's compute took (``elapsed_s``, measured by the caller) so the
    mission sees overruns; a controller that held because its solver failed counts as FAILED."""
    if output.control is None:
        return replace(state, mpc_health=MpcHealth.IDLE, mpc_overruns=0)
    if output.control.reason is HoldReason.SOLVER_FAILURE:
        return replace(state, mpc_health=MpcHealth.FAILED, mpc_overruns=state.mpc_overruns)
    if not math.isfinite(elapsed_s) or elapsed_s > setup.cfg.control.budget_s:
        return replace(state, mpc_health=MpcHealth.OVERRUN, mpc_overruns=state.mpc_overruns + 1)
    return replace(state, mpc_health=MpcHealth.OK, mpc_overruns=0)


def planned_touchdown_tilt_rad(state: CoreState, *, contact_m: float = 0.05) -> float | None:
    """The predicted deck tilt (rad) where the current plan first comes within ``contact_m`` of the
    pad's filtered height: the touchdown the MPC is planning; None without a plan that reaches it."""
    plan, pad = state.plan, state.pad
    if plan is None or pad is None or state.mission.state is not MissionState.LAND:
        return None
    reached = np.flatnonzero(plan.pos_ned_m[:, 2] >= pad.pos_ned_m[2] - contact_m)
    if not reached.size:
        return None
    return float(np.sqrt(max(0.0, float(plan.deck_tilt_sq_rad2[reached[0]]))))


def deck_tilt_rad(state: CoreState) -> float | None:
    """The deck's tilt at its last observation, rad: arccos(cos(roll) cos(pitch))."""
    if state.pad is None:
        return None
    last = state.pad.last
    return math.acos(max(-1.0, min(1.0, math.cos(last.roll_rad) * math.cos(last.pitch_rad))))


def _prediction(setup: CoreSetup, state: CoreState, t_s: float) -> tuple[DeckPrediction, str]:
    """The estimator's prediction over the MPC horizon, or — before it is ready — the last
    observed deck pose held constant (enough to track the pad; landing is gated on confidence);
    with its source, ``estimator`` or ``held``."""
    c = setup.cfg.control
    pred = setup.estimator.predict(state.waves, t_s, c.dt_pred_s, setup.prediction_n)
    if not isinstance(pred, NotReady):
        return pred, "estimator"
    return _held_prediction(setup, state, t_s), "held"


def _tick_prediction(
    setup: CoreSetup, state: CoreState, t_s: float, truth: DeckPrediction | None, *, landing: bool
) -> tuple[DeckPrediction | None, str, DeckPrediction]:
    """The tick's prediction (None when none was made) with its source, and what the tick steers by:
    the true future when given, the estimator's (:func:`_prediction`), or, on a tick whose forecast
    is skipped (:func:`_forecast_skipped`), none and the held deck pose."""
    if truth is not None:
        return truth, "truth", truth
    if not landing and _forecast_skipped(setup, state, t_s):
        return None, "", _held_prediction(setup, state, t_s)
    prediction, source = _prediction(setup, state, t_s)
    return prediction, source, prediction


def _held_prediction(setup: CoreSetup, state: CoreState, t_s: float) -> DeckPrediction:
    """The last observed deck pose held constant over the MPC horizon."""
    if state.pad is None:
        raise ValueError("no pad observation to hold")  # tick() checks state.pad first
    c = setup.cfg.control
    n = setup.prediction_n
    last = state.pad.last
    return DeckPrediction(
        t0_s=t_s,
        dt_s=c.dt_pred_s,
        roll_rad=np.full(n, last.roll_rad),
        pitch_rad=np.full(n, last.pitch_rad),
        z_ned_m=np.full(n, state.pad.pos_ned_m[2]),
    )


_FORECAST_SKIPPING_METHODS = frozenset({"mpc-ne"})
"""The landing methods whose far steps (``control.far_replan_s``) roll the last plan out on any
tick that does not land (:func:`~companion.core.control.tracker.plan_reusable`), whatever the
prediction: ``control.far_forecast`` = false skips the forecast on those ticks."""


def _forecast_skipped(setup: CoreSetup, state: CoreState, t_s: float) -> bool:
    """``control.far_forecast`` off, an MPC-NE tick that does not land (J2 off) and will roll the last
    plan out: its set point and plan do not read the deck forecast (the rolled-out plan's deck tilt
    is reporting only), so the estimator is not asked for one. The controller steers by the held deck
    pose instead; should the roll-out fail (a non-finite plan) it would solve on that pose."""
    return (
        not setup.cfg.control.far_forecast
        and setup.controller.name in _FORECAST_SKIPPING_METHODS
        and plan_reusable(state.control, t_s)
    )


def _station_keeping(setup: CoreSetup, state: CoreState, uav: UavState | None) -> tuple[float, float]:
    """Horizontal velocity (north, east; m/s) back towards ``state.station_ned_m`` — where the current
    climb or stop began — proportional to the drift and capped; zero without a position."""
    m = setup.cfg.mission
    if uav is None or state.station_ned_m is None:
        return 0.0, 0.0
    vn = -m.station_keeping_gain_1_s * (uav.pos_ned_m[0] - state.station_ned_m[0])
    ve = -m.station_keeping_gain_1_s * (uav.pos_ned_m[1] - state.station_ned_m[1])
    speed = math.hypot(vn, ve)
    cap = m.station_keeping_speed_max_m_s
    scale = cap / speed if speed > cap else 1.0
    return vn * scale, ve * scale


_LANDING_STATES = frozenset({MissionState.LAND, MissionState.TOUCHDOWN})


def _trusted(health: WaveHealth, current: MissionState, cfg: Config) -> bool:
    """Whether the prediction may steer a landing: the estimator's own ``confident``, or — already
    landing — a skill within ``mission.confidence_keep_factor`` of the confidence thresholds
    (hysteresis), as long as the estimator is ready and its observations are fresh."""
    if health.confident:
        return True
    if current not in _LANDING_STATES or not health.ready:
        return False
    keep = cfg.mission.confidence_keep_factor
    return (
        health.last_obs_age_s <= cfg.waves.stale_after_s
        and health.skill_0p5_rad <= keep * cfg.waves.confident_skill_0p5_rad
        and health.skill_1p0_rad <= keep * cfg.waves.confident_skill_1p0_rad
    )


def _mission_input(
    state: CoreState, vehicle: VehicleStatus, health: WaveHealth, cfg: Config, *, truth_known: bool
) -> MissionInput:
    t_s = vehicle.t_s
    uav = vehicle.uav
    pad = state.pad
    height = offset = rel_speed = height_mean = None
    heave_std = heave_s = 0.0
    pad_age = math.inf
    rel_ne: tuple[float, float] | None = None
    if pad is not None:
        pad_age = max(0.0, t_s - pad.last.t_s)
        if pad.heave is not None:
            heave_std, heave_s = pad.heave.std_m, pad.heave.observed_s
        if uav is not None:
            rel_ne = (uav.pos_ned_m[0] - pad.pos_ned_m[0], uav.pos_ned_m[1] - pad.pos_ned_m[1])
            height = pad.pos_ned_m[2] - uav.pos_ned_m[2]
            if pad.heave is not None:
                height_mean = pad.heave.waiting_deck_z_ned_m(cfg.mission.heave_settle_s) - uav.pos_ned_m[2]
            offset = _offset_from_hold_m(rel_ne, _hold_offset_ne_m(cfg, state, uav))
            rel_speed = math.hypot(
                uav.vel_ned_m_s[0] - pad.vel_ned_m_s[0], uav.vel_ned_m_s[1] - pad.vel_ned_m_s[1]
            )
    return MissionInput(
        t_s=t_s,
        heartbeat_age_s=vehicle.heartbeat_age_s,
        telemetry_age_s=vehicle.telemetry_age_s,
        frame_age_s=max(0.0, t_s - state.last_frame_t_s),
        uav=uav,
        armed=vehicle.armed,
        offboard=vehicle.offboard,
        landed=vehicle.landed,
        pad_obs_age_s=pad_age,
        height_above_pad_m=height,
        pad_offset_horiz_m=offset,
        pad_rel_speed_horiz_m_s=rel_speed,
        predictor_confident=truth_known or _trusted(health, state.mission.state, cfg),
        predictor_skill_rad=health.skill_1p0_rad,
        mpc=state.mpc_health,
        mpc_consecutive_overruns=state.mpc_overruns,
        battery_frac=vehicle.battery_frac,
        engage_count=vehicle.engage_count,
        release_count=vehicle.release_count,
        heave_std_m=heave_std,
        heave_observed_s=heave_s,
        height_above_deck_mean_m=height_mean,
        approach_offset_ne_m=_approach_point(state, cfg),
        uav_from_pad_ne_m=rel_ne,
        drift_allowance_m=drift_allowance_m(state.wind, cfg.wind),
        pad_lost_grace_s=_pad_lost_grace_s(cfg, state, uav),
    )


def _approach_point(state: CoreState, cfg: Config) -> tuple[float, float] | None:
    """The approach from downwind's starting point relative to the pad (north, east; m):
    ``wind.approach_offset_m`` along the observed drag; None with the approach off or in light air."""
    w = cfg.wind
    est = state.wind
    if not w.approach_from_downwind or est is None:
        return None
    drag = est.drag_m_s2
    if not (math.isfinite(drag) and drag >= w.yaw_min_drag_m_s2):
        return None
    k = w.approach_offset_m / drag
    return k * est.drag_ned_m_s2[0], k * est.drag_ned_m_s2[1]
