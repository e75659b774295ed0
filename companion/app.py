"""The companion process: the wiring of the parts that fly one landing.

The parts, each in its own module: the MAVLink link (:mod:`companion.io.mavlink_link`), a camera
source (:func:`companion.io.camera.make_camera_source`, consumed as an async iterator), the vision
worker, the functional core (:mod:`companion.core.pipeline`: fusion, deck-motion estimator, MPC,
mission), the setpoint streamer, the request reconciler (:mod:`companion.io.request_reconciler`),
the flight recorder (:mod:`companion.io.recorder`) and systemd's notifier. The same core functions
fly in the lockstep simulator (:mod:`sitl_sim.episode`).

Tasks (one ``asyncio.TaskGroup``; every task referenced; a failing task ends the group, and the
shutdown below still runs):

- ``heartbeat``: our HEARTBEAT at ``[link] heartbeat_rate_hz``;
- ``setpoints``: :class:`~companion.io.setpoint_streamer.SetpointStreamer`, never waiting on compute;
- ``frames``: the camera's messages, capture times mapped to our clock; only the newest frame is
  kept for vision (a slow detector drops frames, it never queues them);
- ``vision``: AprilTag detection + PnP in an executor thread, then the core's fusion step;
- ``control``: every ``1 / control.rate_hz`` s on the clock grid: the mission + MPC tick in an
  executor thread, its compute time reported back (overruns are MPC faults for the mission), the
  setpoint handed to the streamer, the mission's mode/arming wishes to the reconciler,
  identifications started in their own executor thread when due;
- ``operator``: the engage/release commands from the ground station, answered with COMMAND_ACK
  (:mod:`companion.io.ground_station`, which also tells the ground station each transition, the
  deck values and the landing target);
- ``watchdog``: systemd WATCHDOG=1 while the control loop is alive (``Type=notify`` units).

Shutdown (SIGTERM, the stop event, or a failed task): if we were commanding an armed vehicle in
OFFBOARD, ask AUTO.LOITER (hold) while the setpoint stream still runs, then stop streaming, close
the flight log and the link.
"""

from __future__ import annotations

import asyncio
import logging
import math
import sys
import time
from dataclasses import replace
from typing import Any

from companion.config.model import Config
from companion.config.sections.camera import CameraConfig
from companion.core.clock import Clock
from companion.core.mission.records import Landed, MissionState, MpcHealth
from companion.core.pipeline import (
    CoreSetup,
    CoreState,
    FusionRejected,
    TickOutput,
    VehicleStatus,
    adopt_tick,
    apply_identification,
    deck_tilt_rad,
    fuse_pad_pose,
    identification_window,
    init_core,
    make_core,
    on_frame,
    planned_touchdown_tilt_rad,
    report_compute,
    tick,
)
from companion.core.records import PadPoseInCamera
from companion.core.vision.pipeline import TrackState, make_context
from companion.core.vision.pose import PoseEstimate
from companion.core.waves import IdentifiedModes, ObservationWindow, WavesError
from companion.io.calibration import camera_model_from_config
from companion.io.camera import (
    CameraError,
    CameraImage,
    CameraMessage,
    CameraSettings,
    CameraSource,
    TimeBase,
    VisionWorker,
    make_camera_source,
    reopening,
)
from companion.io.clock import WallClock
from companion.io.errors import LinkError
from companion.io.ground_station import GroundStation, OperatorCommands
from companion.io.mavlink_link import MavlinkLink
from companion.io.recorder import FlightRecorder, NullRecorder, open_recorder
from companion.io.request_reconciler import RequestReconciler
from companion.io.run_report import AppReport, RunCounters, percentiles
from companion.io.sd_notify import SdNotifier
from companion.io.setpoint_streamer import SetpointStreamer
from companion.io.telemetry import TelemetryBuffer
from companion.io.transports import Transport, make_transport
from companion.io.workers import worker_pool

__all__ = ["NO_GIMBAL_ATTITUDE", "AppReport", "CompanionApp", "camera_settings", "camera_tilt_at_capture"]

_log = logging.getLogger(__name__)

_COMMAND_RETRY_S = 1.0  # the same mode/arming request is not re-sent faster than this
_OFFBOARD_PRESTREAM_S = 0.5  # setpoints must have flowed this long before asking for OFFBOARD
_FRAME_RECONNECT_S = 0.5
_FUSION_WAIT_S = 0.02  # the telemetry of a capture instant may still be on its way
_GIL_SWITCH_INTERVAL_S = 0.0005
_VISION_NICE = 8  # nice increments of the worker threads (the loop thread keeps its own)
_CONTROL_NICE = 3
_WALL_OVERRUN_FACTOR = 3.0  # a tick later than 3 budgets (150 ms at 50 ms) is an overrun regardless
_MAX_TICK_FAILURES = 20  # consecutive control-tick exceptions before the app gives up commanding
_HOLD_REQUEST_TIMEOUT_S = 2.0


def _timed_tick(
    setup: CoreSetup, state: CoreState, vehicle: VehicleStatus
) -> tuple[CoreState, TickOutput, float]:
    """:func:`tick` and the CPU time its thread spent on it (s); runs in the control thread."""
    c0 = time.thread_time()
    new, out = tick(setup, state, vehicle)
    return new, out, time.thread_time() - c0


def _budget_time(wall_s: float, cpu_s: float, cfg: Config) -> float:
    """The compute time held against ``control.budget_s``: the tick's own CPU time, unless the
    wall-clock latency is so long (beyond ``_WALL_OVERRUN_FACTOR`` budgets) that the setpoint is
    late whatever the cause. On a dedicated flight computer the two agree; on a shared machine
    the wall time also counts the wait for a free core, which says nothing about the solver."""
    if wall_s > _WALL_OVERRUN_FACTOR * cfg.control.budget_s:
        return wall_s
    return cpu_s


NO_GIMBAL_ATTITUDE = "no_gimbal_attitude"


def camera_tilt_at_capture(
    cam: CameraConfig, telemetry: TelemetryBuffer, t_s: float
) -> tuple[float, float] | str | None:
    """The camera's (roll, pitch) to fuse a frame captured at ``t_s`` (companion clock) with: None
    for a camera fixed to the body (the drone's attitude is used); with ``camera.mount = "gimbal"``
    the platform's tilt from the gimbal's reports around ``t_s``, or :data:`NO_GIMBAL_ATTITUDE`
    when there is none (the frame is rejected: fusing it with the drone's tilt would put the deck
    off by that tilt)."""
    if cam.mount != "gimbal":
        return None
    tilt = telemetry.gimbal_tilt_at(t_s, cam.gimbal_max_gap_s)
    return NO_GIMBAL_ATTITUDE if tilt is None else tilt


def camera_settings(cfg: Config, clock: Clock) -> CameraSettings:
    """The camera source settings of ``cfg``: sizes, timeouts, ``[camera] latency_s`` (a device
    frame's capture time = its arrival - latency), the frame rate of file sources."""
    return CameraSettings(
        clock=clock.now_s,
        width_px=cfg.camera.width_px,
        height_px=cfg.camera.height_px,
        latency_s=cfg.camera.latency_s,
        frame_timeout_s=cfg.mission.frame_timeout_s,
        rate_hz=cfg.vision.frame_rate_hz,
    )


class _StopRequestedError(Exception):
    """Raised by the stopper task to end the task group on a stop request."""


class CompanionApp:
    """One flight of the companion. ``report = await app.run(stop)``; set ``stop`` to end it.

    ``exit_on_terminal_s``: end by itself this long after the mission reached a terminal state
    (``zerotilt sim``); None keeps running until stopped (the vehicle service).
    """

    def __init__(
        self,
        cfg: Config,
        *,
        method: str = "mpc-ne",
        clock: Clock | None = None,
        transport: Transport | None = None,
        camera: CameraSource | None = None,
        exit_on_terminal_s: float | None = None,
        notifier: SdNotifier | None = None,
        command: str = "run",
    ) -> None:
        self.cfg = cfg
        self.clock: Clock = clock if clock is not None else WallClock()
        link_transport = transport or make_transport(cfg.link.url, udp_peer=cfg.link.udp_peer)
        self.link = MavlinkLink(cfg.link, link_transport, self.clock)
        self.camera = camera or make_camera_source(cfg.link.frame_url, camera_settings(cfg, self.clock))
        self.setup: CoreSetup = make_core(cfg, method=method)
        self.state: CoreState = init_core(self.setup, self.clock.now_s(), seed=cfg.sim.seed)
        self.streamer = SetpointStreamer(
            self.link.send_velocity_setpoint,
            self.clock,
            rate_hz=cfg.link.setpoint_rate_hz,
            stale_s=cfg.link.setpoint_stale_s,
        )
        self.streamer.set_active(False)  # nothing is streamed before the mission asks for it
        self.ground = GroundStation(
            self.link,
            values_rate_hz=cfg.mission.gcs_values_rate_hz,
            landing_target=cfg.mission.gcs_landing_target,
            pad_size_m=cfg.vision.pad_size_m,
        )
        self.operator = OperatorCommands(self.link, self.ground)
        self.requests = RequestReconciler(
            self.link, retry_s=_COMMAND_RETRY_S, prestream_s=_OFFBOARD_PRESTREAM_S
        )
        self.recorder: FlightRecorder = NullRecorder()  # the log opens when the run starts
        self._command = command
        self._exit_on_terminal_s = exit_on_terminal_s
        self._notifier = notifier or SdNotifier()
        self._counters = RunCounters()
        self._latest_frame: CameraMessage | None = None
        self._frame_ready = asyncio.Event()
        # the event loop (setpoint stream, telemetry) keeps the process's priority; the CPU-heavy
        # workers run nicer, so on a busy computer the stream gets the core first
        self._vision_pool = worker_pool("vision", _VISION_NICE)
        self._control_pool = worker_pool("control", _CONTROL_NICE)
        self._identify_pool = worker_pool("identify", _VISION_NICE)
        self._vision = VisionWorker(
            make_context(cfg.camera, cfg.vision, camera_model_from_config(cfg.camera)),
            executor=self._vision_pool,
        )
        self._track = TrackState()
        self._last_camera_error = ""
        self._identify_task: asyncio.Task[None] | None = None
        self._stream_active_since_s: float | None = None
        self._last_tick_s = -math.inf
        self._terminal_since_s: float | None = None
        self._stop: asyncio.Event | None = None
        self._error: str | None = None

    # -- the run ----------------------------------------------------------------------------------
    async def run(self, stop: asyncio.Event) -> AppReport:
        """Fly until ``stop`` is set (or the mission ends, with ``exit_on_terminal_s``)."""
        self._stop = stop
        # the event loop shares the GIL with the vision and MPC threads; a short switch interval
        # bounds how long the loop (setpoint stream, telemetry) waits for it after each syscall
        sys.setswitchinterval(_GIL_SWITCH_INTERVAL_S)
        self.recorder = open_recorder(
            self.cfg, command=self._command, setup=self.setup, state=self.state, t_now_s=self.clock.now_s()
        )
        await self.link.start()
        try:
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self.link.run_heartbeat(), name="heartbeat")
                tg.create_task(self.streamer.run(), name="setpoints")
                tg.create_task(self._frames(), name="frames")
                tg.create_task(self._vision_loop(), name="vision")
                tg.create_task(self._control(), name="control")
                tg.create_task(self._operator(), name="operator")
                tg.create_task(self._watchdog(), name="watchdog")
                tg.create_task(self._stopper(stop), name="stopper")
        except* _StopRequestedError:
            _log.info("companion stopping", extra={"mission": self.state.mission.state.value})
        except* Exception as group:
            for err in group.exceptions:
                _log.error("companion task failed", exc_info=err)
            self._error = "; ".join(f"{type(e).__name__}: {e}" for e in group.exceptions)
            await self._ask_hold()
        finally:
            self._notifier.stopping()
            self.requests.cancel()
            if self._identify_task is not None:
                self._identify_task.cancel()
            await self.recorder.aclose()
            self.link.close()
            for pool in (self._vision_pool, self._control_pool, self._identify_pool):
                pool.shutdown(wait=False, cancel_futures=True)
        return self.report()

    async def _stopper(self, stop: asyncio.Event) -> None:
        await stop.wait()
        await self._ask_hold()  # while the setpoint stream still runs
        raise _StopRequestedError

    async def _ask_hold(self) -> None:
        """If we are commanding an armed vehicle (engaged and streaming, or it is in OFFBOARD), ask
        it to hold (AUTO.LOITER). Not conditional on the HEARTBEAT showing OFFBOARD alone: the switch
        may be newer than the last beat. Never while merely standing by: the pilot is flying."""
        hb = self.link.telemetry.heartbeat
        engaged = self.state.mission.state.commanding or (hb is not None and hb.offboard)
        if not (self.streamer.active and engaged and hb is not None and hb.armed):
            return
        try:
            async with asyncio.timeout(_HOLD_REQUEST_TIMEOUT_S):
                await self.link.hold()
            _log.info("asked the autopilot to hold")
        except (LinkError, TimeoutError) as err:
            _log.error("hold request failed; PX4 offboard-loss failsafe will act", extra={"error": str(err)})
        self.streamer.set_active(False)

    # -- frames and vision ------------------------------------------------------------------------
    async def _frames(self) -> None:
        """The camera's messages for the whole run (reopened after each stop)."""
        async for msg in reopening(self.camera, retry_s=_FRAME_RECONNECT_S, on_stop=self._camera_stopped):
            self._on_frame(self._to_local(msg))

    def _camera_stopped(self, err: CameraError) -> None:
        """Counted; logged as a warning, except a repeat of the last failure (a camera that is not
        up yet is retried every ``_FRAME_RECONNECT_S``: one warning, then debug lines)."""
        self._counters.camera_stops += 1
        text = str(err)
        level = logging.DEBUG if text == self._last_camera_error else logging.WARNING
        self._last_camera_error = text
        _log.log(level, "camera stopped", extra={"error": text, "stops": self._counters.camera_stops})

    def _to_local(self, msg: CameraMessage) -> CameraMessage:
        """``msg`` with its capture time on our clock."""
        if self.camera.time_base is TimeBase.LOCAL:
            return msg
        to_local = self.link.telemetry.boot_to_local_s
        if isinstance(msg, CameraImage):
            return replace(msg, t_capture_s=to_local(msg.t_capture_s))
        return replace(msg, t_s=to_local(msg.t_s))

    def _on_frame(self, msg: CameraMessage) -> None:
        """A frame (capture time already on our clock) arrived."""
        now = self.clock.now_s()
        self._counters.frames += 1
        self.state = on_frame(self.state, now)
        self.recorder.frame_event(
            now, msg.t_capture_s if isinstance(msg, CameraImage) else msg.t_s, "arrived"
        )
        if self._latest_frame is not None:
            self._counters.frames_dropped += 1  # vision is busy: only the newest frame is kept
        self._latest_frame = msg
        self._frame_ready.set()

    async def _vision_loop(self) -> None:
        while True:
            await self._frame_ready.wait()
            self._frame_ready.clear()
            msg, self._latest_frame = self._latest_frame, None
            if msg is None:
                continue
            if isinstance(msg, CameraImage):
                step = await self._vision.process(msg.image, msg.t_capture_s, self._track)
                self._track = step.state
                if not isinstance(step.outcome, PoseEstimate):
                    self._reject(step.outcome.reason.value, msg.t_capture_s)
                    continue
                pose, cov = step.outcome.pose, step.outcome.cov_rvec_tvec
                self.recorder.image(msg.t_capture_s, msg.image)
            else:
                pose, cov = msg, None
            await self._fuse(pose, cov)

    def _reject(self, reason: str, t_capture_s: float) -> None:
        self._counters.vision_rejected += 1
        self._counters.rejections[reason] += 1
        self.recorder.frame_event(self.clock.now_s(), t_capture_s, "no_pad", reason)

    async def _fuse(self, pose: PadPoseInCamera, cov: Any) -> None:
        tel = self.link.telemetry
        latest = tel.latest_state()
        if latest is not None and latest.t_s < pose.t_s:
            await asyncio.sleep(_FUSION_WAIT_S)
        tilt = camera_tilt_at_capture(self.cfg.camera, tel, pose.t_s)
        if isinstance(tilt, str):
            self._reject(tilt, pose.t_s)
            return
        self.state, result = fuse_pad_pose(
            self.setup,
            self.state,
            pose,
            tel.samples_around(pose.t_s),
            cov_rvec_tvec=cov,
            camera_tilt_rad=tilt,
        )
        if isinstance(result, FusionRejected):
            self._reject(result.reason, pose.t_s)
            if result.detail:
                _log.debug("deck observation rejected", extra={"error": result.detail})
            return
        self._counters.observations += 1
        self.recorder.record(pose)
        self.recorder.record(result)
        self.ground.detection(pose, result)

    async def _operator(self) -> None:
        """The ground station's engage and release commands, answered at once."""
        tel = self.link.telemetry
        with self.link.commands() as commands:
            async for cmd in commands:
                landed = Landed.from_mav_landed_state(tel.landed_state)
                frame_age_s = self.clock.now_s() - self.state.last_frame_t_s
                ready = frame_age_s <= self.cfg.mission.frame_timeout_s
                self.operator.handle(cmd, self.state.mission.state, landed, camera_ready=ready)

    # -- control ----------------------------------------------------------------------------------
    def _vehicle(self, now_s: float) -> VehicleStatus:
        tel = self.link.telemetry
        hb = tel.heartbeat
        battery = tel.battery
        return VehicleStatus(
            t_s=now_s,
            uav=tel.latest_state(),
            heartbeat_age_s=max(0.0, tel.heartbeat_age_s(now_s)),
            telemetry_age_s=max(0.0, tel.state_age_s(now_s)),
            armed=hb is not None and hb.armed,
            offboard=hb is not None and hb.offboard,
            landed=Landed.from_mav_landed_state(tel.landed_state),
            battery_frac=None if battery is None else battery.remaining_frac,
            engage_count=self.operator.engage_count,
            release_count=self.operator.release_count,
        )

    async def _control(self) -> None:
        loop = asyncio.get_running_loop()
        period_s = 1.0 / self.cfg.control.rate_hz
        next_s = self.clock.now_s()
        while True:
            now_s = self.clock.now_s()
            vehicle = self._vehicle(now_s)
            snapshot, seen = self.state, self._counters.core_counts()
            t0 = time.perf_counter()
            try:
                new, out, cpu_s = await loop.run_in_executor(
                    self._control_pool, _timed_tick, self.setup, snapshot, vehicle
                )
            except (ArithmeticError, ValueError, LookupError, TypeError, RuntimeError) as err:
                self._on_tick_failure(err)
                self.recorder.tick(vehicle, seen, None, error=f"{type(err).__name__}: {err}")
            else:
                wall_s = time.perf_counter() - t0
                self._counters.tick_failures = 0
                # frames and identifications may have updated the rest of the core state meanwhile
                self.state = adopt_tick(self.state, new)
                self.recorder.prediction(out, snapshot)
                compute_s = _budget_time(wall_s, cpu_s, self.cfg)
                self.state = report_compute(self.setup, self.state, out, compute_s)
                self.recorder.tick(vehicle, seen, out, compute_s=compute_s, wall_s=wall_s, cpu_s=cpu_s)
                if out.control is not None:
                    self._counters.mpc_ms.append(1e3 * wall_s)
                    self._counters.mpc_cpu_ms.append(1e3 * cpu_s)
                self._carry_out(out, vehicle, now_s)
            self._last_tick_s = self.clock.now_s()
            self._maybe_identify(now_s)
            next_s += period_s
            now_s = self.clock.now_s()
            next_s = max(next_s, now_s)
            await asyncio.sleep(next_s - now_s)

    def _on_tick_failure(self, err: Exception) -> None:
        """A tick raised: the streamer falls back to hold (its output goes stale); the next tick
        sees the MPC as failed. Repeated failures end the commanding altogether."""
        self._counters.tick_failures += 1
        _log.error("control tick failed", exc_info=err, extra={"consecutive": self._counters.tick_failures})
        self.state = replace(self.state, mpc_health=MpcHealth.FAILED)
        if self._counters.tick_failures >= _MAX_TICK_FAILURES and self._stop is not None:
            self._error = f"control tick failed {self._counters.tick_failures} times: {err}"
            self._stop.set()

    def _carry_out(self, out: TickOutput, vehicle: VehicleStatus, now_s: float) -> None:
        for tr in out.transitions:
            self._counters.transitions.append(tr)
            _log.info(
                "mission transition",
                extra={"from": tr.from_state.value, "to": tr.to_state.value, "reason": tr.reason},
            )
            self._notifier.status(f"mission {tr.to_state.value}: {tr.reason}")
            self.recorder.transition(tr)
            self.ground.transition(tr)
        if out.setpoint is None:
            self.streamer.set_active(False)
            self._stream_active_since_s = None
        else:
            if not self.streamer.active:
                self.streamer.set_active(True)
                self._stream_active_since_s = now_s
            self.streamer.update(out.setpoint)
            self.recorder.record(out.setpoint)
        if vehicle.uav is not None:
            self.recorder.record(vehicle.uav)
        self.ground.tick(
            now_s,
            self.state.mission.state,
            deck_tilt_rad=deck_tilt_rad(self.state),
            touchdown_tilt_rad=planned_touchdown_tilt_rad(self.state),
            skill_rad=out.health.skill_1p0_rad,
            trusted=out.health.confident,
            log_problem=self.recorder.problem(),
        )
        self.requests.update(
            out.command, self.link.telemetry.heartbeat, now_s, streaming_since_s=self._stream_active_since_s
        )
        if out.transitions and self.state.mission.state.terminal and self._terminal_since_s is None:
            self._terminal_since_s = now_s
        if (
            self._terminal_since_s is not None
            and self._exit_on_terminal_s is not None
            and now_s - self._terminal_since_s >= self._exit_on_terminal_s
            and self._stop is not None
        ):
            self._stop.set()

    def _maybe_identify(self, now_s: float) -> None:
        if self._identify_task is not None and not self._identify_task.done():
            return
        self.state, window = identification_window(self.setup, self.state, now_s)
        if window is not None:
            self._counters.ident_started += 1
            self.recorder.identification_started(now_s, self.state.waves.n_obs)
            self._identify_task = asyncio.create_task(self._identify(window, now_s), name="identify")

    async def _identify(self, window: ObservationWindow, t_started_s: float) -> None:
        loop = asyncio.get_running_loop()
        try:
            modes: IdentifiedModes = await loop.run_in_executor(
                self._identify_pool, self.setup.estimator.identify, window
            )
        except WavesError as err:
            _log.warning("identification failed", extra={"error": str(err)})
            return
        n_before = self.state.waves.n_obs
        self.state = apply_identification(self.setup, self.state, modes)
        self._counters.ident_applied += 1
        self.recorder.identification(
            self.clock.now_s(), modes, t_started_s=t_started_s, n_observations=n_before
        )

    async def _watchdog(self) -> None:
        notifier = self._notifier
        await self.link.wait_heartbeat(timeout_s=math.inf)
        notifier.ready(f"link up ({self.cfg.link.url})")
        period_s = notifier.watchdog_period_s
        if period_s is None:
            return
        while True:
            if self.clock.now_s() - self._last_tick_s < 2.0 * period_s:
                notifier.watchdog()  # only while the control loop is alive
            await asyncio.sleep(period_s)

    # -- report -------------------------------------------------------------------------------------
    def report(self) -> AppReport:
        m = self.state.mission
        c = self._counters
        offset = self.link.telemetry.clock_offset.offset_s
        gate_s = next((tr.t_s for tr in c.transitions if tr.to_state is MissionState.LAND), None)
        gate_boot = None if gate_s is None or offset is None else gate_s - offset
        return AppReport(
            mission_state=m.state.value,
            outcome=m.outcome.value,
            attempts=m.attempts,
            aborts=m.reacquires + m.confidence_drops + m.mpc_faults,
            land_gate_s=gate_s,
            land_gate_boot_s=gate_boot,
            touchdown_s=m.touchdown_s,
            setpoint_interval_ms=self.streamer.interval_stats().as_dict(),
            setpoints_sent=self.streamer.sent,
            holds_sent=self.streamer.holds_sent,
            mpc_ms=percentiles(c.mpc_ms),
            mpc_cpu_ms=percentiles(c.mpc_cpu_ms),
            frames=c.frames,
            observations=c.observations,
            vision_rejected=c.vision_rejected,
            rejections=dict(c.rejections),
            wave_offs=self.state.wave_offs,
            link=self.link.report(),
            transitions=tuple(
                {"t_s": t.t_s, "from": t.from_state.value, "to": t.to_state.value, "reason": t.reason}
                for t in c.transitions
            ),
            log=self.recorder.path,
            error=self._error,
            log_problem=self.recorder.problem(),
            log_dropped=self.recorder.dropped(),
            ground_station=self.ground.report(),
            camera=self.camera_report(),
        )

    def camera_report(self) -> dict[str, int]:
        """Frames counted by the intake and the camera source's own fault counters."""
        c = self._counters
        counts = {"frames": c.frames, "frames_dropped_busy": c.frames_dropped, "camera_stops": c.camera_stops}
        return counts | self.camera.counters()
