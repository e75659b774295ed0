"""The companion process: asyncio tasks wiring the MAVLink link, the camera frames, vision, the
deck-motion estimator, the MPC and the mission (all in :mod:`companion.core.pipeline`) to the
setpoint stream. The same core functions fly in the lockstep simulator (:mod:`sitl_sim.episode`).

Tasks (one ``asyncio.TaskGroup``; every task referenced; a failing task ends the group, and the
shutdown below still runs):

- ``heartbeat``: our HEARTBEAT at ``[link] heartbeat_rate_hz``;
- ``setpoints``: :class:`~companion.io.setpoint_streamer.SetpointStreamer`, never waiting on compute;
- ``frames``: reads the frame socket (``[link] frame_url``, :mod:`companion.io.frame_wire`), keeps
  only the newest frame for vision (a slow detector drops frames, it never queues them);
- ``vision``: AprilTag detection + PnP in an executor thread, fusion with the telemetry buffer at the
  frame's capture time, the deck observation into the core;
- ``control``: every ``1 / control.rate_hz`` s on the clock grid: the mission + MPC tick in an executor
  thread, its compute time reported back (overruns are MPC faults for the mission), the setpoint
  handed to the streamer, the mission's mode/arming wishes reconciled with the HEARTBEAT through
  COMMAND_LONG, identifications started in their own executor thread when due;
- ``watchdog``: systemd WATCHDOG=1 while the control loop is alive (``Type=notify`` units).

Shutdown (SIGTERM, the stop event, or a failed task): if we were commanding an armed vehicle in
OFFBOARD, ask AUTO.LOITER (hold) while the setpoint stream still runs, then stop streaming, close
the flight log and the link.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
import os
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Coroutine
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from companion import __version__
from companion.config.loader import dump_toml
from companion.config.model import Config
from companion.core.clock import Clock
from companion.core.mission.records import (
    Landed,
    MissionCommand,
    MissionState,
    MpcHealth,
    Transition,
)
from companion.core.mission.requests import AutopilotView, Request, pending_requests
from companion.core.pipeline import (
    CoreSetup,
    CoreState,
    TickOutput,
    VehicleStatus,
    adopt_tick,
    apply_identification,
    identification_window,
    init_core,
    make_core,
    on_deck_observation,
    on_frame,
    report_compute,
    tick,
)
from companion.core.records import PadPoseInCamera, RecordError, UavState
from companion.core.vision.detect import TagDetector
from companion.core.vision.errors import VisionError
from companion.core.vision.pipeline import FrameStep, TrackState, make_context, process_frame
from companion.core.vision.pose import PoseEstimate
from companion.core.vision.world import deck_observation, interpolate_uav_state
from companion.core.waves import IdentifiedModes, ObservationWindow, WavesError
from companion.io.calibration import camera_model_from_config
from companion.io.clock import WallClock
from companion.io.errors import LinkError, LinkUrlError
from companion.io.frame_wire import FrameDecoder, WireImage
from companion.io.mavlink_link import MavlinkLink
from companion.io.sd_notify import SdNotifier
from companion.io.setpoint_streamer import SetpointStreamer
from companion.io.telemetry import Heartbeat, Px4AutoSubMode, Px4MainMode
from companion.io.transports import Transport, make_transport

__all__ = ["AppReport", "CompanionApp", "FrameSource", "parse_frame_url"]

_log = logging.getLogger(__name__)

_COMMAND_RETRY_S = 1.0  # the same mode/arming request is not re-sent faster than this
_OFFBOARD_PRESTREAM_S = 0.5  # setpoints must have flowed this long before asking for OFFBOARD
_FRAME_RECONNECT_S = 0.5
_GIL_SWITCH_INTERVAL_S = 0.0005
_VISION_NICE = 8  # nice increments of the worker threads (the loop thread keeps its own)
_CONTROL_NICE = 3
_WALL_OVERRUN_FACTOR = 3.0  # a tick later than 3 budgets (150 ms at 50 ms) is an overrun regardless
_FRAME_CHUNK_BYTES = 1 << 22
_MAX_TICK_FAILURES = 20  # consecutive control-tick exceptions before the app gives up commanding
_HOLD_REQUEST_TIMEOUT_S = 2.0


@dataclass(frozen=True, kw_only=True)
class FrameSource:
    """Where frames come from. ``tcp``: the SITL's frame socket (capture times in the autopilot's
    boot time); ``device``: an OpenCV camera on this computer (capture times on our clock)."""

    kind: str
    host: str = ""
    port: int = 0
    device: int | str = 0


def parse_frame_url(url: str) -> FrameSource:
    """``tcp:HOST:PORT`` or ``device:/dev/video0`` (or ``device:0``, a V4L2 index)."""
    scheme, _, rest = url.partition(":")
    if scheme == "device" and rest:
        return FrameSource(kind="device", device=int(rest) if rest.isdigit() else rest)
    host, _, port = rest.rpartition(":")
    if scheme != "tcp" or not host or not port.isdigit():
        raise LinkUrlError(f"frame url {url!r} is not tcp:HOST:PORT or device:PATH")
    return FrameSource(kind="tcp", host=host, port=int(port))


def _lower_priority(increment: int) -> None:
    """Thread initializer: raise this worker thread's nice value (Linux: per-thread priority)."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + increment)
    except (OSError, AttributeError) as err:  # not Linux, or not permitted: keep the default
        _log.debug("worker priority unchanged", extra={"error": str(err)})


def _worker_pool(name: str, nice_increment: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(
        max_workers=1, thread_name_prefix=name, initializer=_lower_priority, initargs=(nice_increment,)
    )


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


class _StopRequestedError(Exception):
    """Raised by the stopper task to end the task group on a stop request."""


@dataclass(frozen=True, kw_only=True)
class AppReport:
    """What the run did, for ``zerotilt run --report-json`` and the ``zerotilt sim`` landing report.

    Times are on the companion clock; ``land_gate_s`` is the landing gate's first opening (the first
    entry into LAND: later openings after aborts do not restart the count) and ``land_gate_boot_s``
    the same in the autopilot's boot time (so it can be compared with the SITL's touchdown time). ``mpc_ms``:
    wall-clock latency of the control ticks that ran the MPC; ``mpc_cpu_ms``: their CPU time.
    """

    mission_state: str
    outcome: str
    attempts: int
    aborts: int
    land_gate_s: float | None
    land_gate_boot_s: float | None
    touchdown_s: float | None
    setpoint_interval_ms: dict[str, float]
    setpoints_sent: int
    holds_sent: int
    mpc_ms: dict[str, float | None]
    mpc_cpu_ms: dict[str, float | None]
    frames: int
    observations: int
    vision_rejected: int
    rejections: dict[str, int]
    link: dict[str, Any]
    transitions: tuple[dict[str, Any], ...]
    log: str | None
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class _Counters:
    frames: int = 0
    frames_dropped: int = 0
    observations: int = 0
    vision_rejected: int = 0
    rejections: Counter[str] = field(default_factory=Counter)
    tick_failures: int = 0
    mpc_ms: list[float] = field(default_factory=list)
    mpc_cpu_ms: list[float] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    ident_started: int = 0
    ident_applied: int = 0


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
        frame_source: FrameSource | None = None,
        exit_on_terminal_s: float | None = None,
        notifier: SdNotifier | None = None,
        command: str = "run",
    ) -> None:
        self.cfg = cfg
        self.clock: Clock = clock if clock is not None else WallClock()
        link_transport = transport or make_transport(cfg.link.url, udp_peer=cfg.link.udp_peer)
        self.link = MavlinkLink(cfg.link, link_transport, self.clock)
        self.frame_source = frame_source or parse_frame_url(cfg.link.frame_url)
        self.setup: CoreSetup = make_core(cfg, method=method)
        self.state: CoreState = init_core(self.setup, self.clock.now_s(), seed=cfg.sim.seed)
        self.streamer = SetpointStreamer(
            self.link.send_velocity_setpoint,
            self.clock,
            rate_hz=cfg.link.setpoint_rate_hz,
            stale_s=cfg.link.setpoint_stale_s,
        )
        self.streamer.set_active(False)  # nothing is streamed before the mission asks for it
        self._exit_on_terminal_s = exit_on_terminal_s
        self._notifier = notifier or SdNotifier()
        self._command = command
        self._counters = _Counters()
        self._latest_frame: WireImage | PadPoseInCamera | None = None
        self._frame_ready = asyncio.Event()
        self._track = TrackState()
        self._vision_ctx = make_context(cfg.camera, cfg.vision, camera_model_from_config(cfg.camera))
        self._detector = TagDetector(self._vision_ctx.detector_settings)
        # the event loop (setpoint stream, telemetry) keeps the process's priority; the CPU-heavy
        # workers run nicer, so on a busy computer the stream gets the core first
        self._vision_pool = _worker_pool("vision", _VISION_NICE)
        self._control_pool = _worker_pool("control", _CONTROL_NICE)
        self._identify_pool = _worker_pool("identify", _VISION_NICE)
        self._identify_task: asyncio.Task[None] | None = None
        self._command_task: asyncio.Task[None] | None = None
        self._last_request_s: dict[str, float] = {}
        self._stream_active_since_s: float | None = None
        self._last_command: MissionCommand | None = None
        self._last_tick_s = -math.inf
        self._terminal_since_s: float | None = None
        self._stop: asyncio.Event | None = None
        self._logger: Any = None
        self._error: str | None = None

    # -- the run ----------------------------------------------------------------------------------
    async def run(self, stop: asyncio.Event) -> AppReport:
        """Fly until ``stop`` is set (or the mission ends, with ``exit_on_terminal_s``)."""
        self._stop = stop
        # the event loop shares the GIL with the vision and MPC threads; a short switch interval
        # bounds how long the loop (setpoint stream, telemetry) waits for it after each syscall
        sys.setswitchinterval(_GIL_SWITCH_INTERVAL_S)
        self._open_flight_log()
        await self.link.start()
        try:
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self.link.run_heartbeat(), name="heartbeat")
                tg.create_task(self.streamer.run(), name="setpoints")
                tg.create_task(self._frames(), name="frames")
                tg.create_task(self._vision(), name="vision")
                tg.create_task(self._control(), name="control")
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
            for task in (self._identify_task, self._command_task):
                if task is not None:
                    task.cancel()
            await self._close_flight_log()
            self.link.close()
            for pool in (self._vision_pool, self._control_pool, self._identify_pool):
                pool.shutdown(wait=False, cancel_futures=True)
        return self.report()

    async def _stopper(self, stop: asyncio.Event) -> None:
        await stop.wait()
        await self._ask_hold()  # while the setpoint stream still runs
        raise _StopRequestedError

    async def _ask_hold(self) -> None:
        """If we are streaming setpoints to an armed vehicle, ask it to hold (AUTO.LOITER). Not
        conditional on the HEARTBEAT showing OFFBOARD: the switch may be newer than the last beat."""
        hb = self.link.telemetry.heartbeat
        if not (self.streamer.active and hb is not None and hb.armed):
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
        if self.frame_source.kind == "device":
            await self._device_frames()
        else:
            await self._socket_frames()

    async def _device_frames(self) -> None:
        """Frames from an OpenCV camera (reopened after it stops), stamped on our clock."""
        from companion.io.camera import CameraError, DeviceCameraSource

        cam = self.cfg.camera
        while True:
            source = DeviceCameraSource(
                self.frame_source.device,
                clock=self.clock.now_s,
                width_px=cam.width_px,
                height_px=cam.height_px,
                latency_s=cam.latency_s,
                frame_timeout_s=self.cfg.mission.frame_timeout_s,
            )
            try:
                async for frame in source:
                    self._on_frame(WireImage(seq=frame.seq, t_capture_s=frame.t_capture_s, image=frame.image))
            except CameraError as err:
                _log.warning("camera device stopped", extra={"error": str(err)})
            await asyncio.sleep(_FRAME_RECONNECT_S)

    async def _socket_frames(self) -> None:
        """Frames from the camera socket (reconnecting while it is not up), capture times mapped
        from the autopilot's boot time. Plain reads, no ``wait_for``: Python 3.11's ``wait_for``
        can swallow a cancellation when the read completes at the same moment, which under a
        continuous stream hangs the shutdown."""
        src = self.frame_source
        host, port = src.host, src.port
        tel = self.link.telemetry
        while True:
            try:
                reader, writer = await asyncio.open_connection(host, port)
            except OSError as err:
                _log.debug("camera socket not up", extra={"address": f"{host}:{port}", "error": str(err)})
                await asyncio.sleep(_FRAME_RECONNECT_S)
                continue
            _log.info("camera socket connected", extra={"address": f"{host}:{port}"})
            decoder = FrameDecoder()
            try:
                # no read timeout: a silent camera (pose mode sends nothing while the pad is out
                # of view) is not a broken socket; the mission watches the frame age
                while chunk := await reader.read(_FRAME_CHUNK_BYTES):
                    for raw in decoder.feed(chunk):
                        if isinstance(raw, WireImage):
                            self._on_frame(replace(raw, t_capture_s=tel.boot_to_local_s(raw.t_capture_s)))
                        else:
                            self._on_frame(replace(raw, t_s=tel.boot_to_local_s(raw.t_s)))
            except ConnectionError as err:
                _log.warning("camera socket lost", extra={"error": repr(err)})
            finally:
                writer.close()
            await asyncio.sleep(_FRAME_RECONNECT_S)

    def _on_frame(self, msg: WireImage | PadPoseInCamera) -> None:
        """A frame (capture time already on our clock) arrived."""
        now = self.clock.now_s()
        self._counters.frames += 1
        self.state = on_frame(self.state, now)
        self._log_frame_event(now, msg.t_capture_s if isinstance(msg, WireImage) else msg.t_s, "arrived")
        if self._latest_frame is not None:
            self._counters.frames_dropped += 1  # vision is busy: only the newest frame is kept
        self._latest_frame = msg
        self._frame_ready.set()

    async def _vision(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            await self._frame_ready.wait()
            self._frame_ready.clear()
            msg, self._latest_frame = self._latest_frame, None
            if msg is None:
                continue
            if isinstance(msg, WireImage):
                t_local = msg.t_capture_s
                step: FrameStep = await loop.run_in_executor(
                    self._vision_pool,
                    process_frame,
                    msg.image,
                    t_local,
                    self._track,
                    self._vision_ctx,
                    self._detector,
                )
                self._track = step.state
                if not isinstance(step.outcome, PoseEstimate):
                    self._reject(step.outcome.reason.value, t_local)
                    continue
                pose, cov = step.outcome.pose, step.outcome.cov_rvec_tvec
                if self._logger is not None:
                    self._logger.log_image(t_local, msg.image)
            else:
                pose, cov = msg, None
            await self._fuse(pose, cov)

    def _reject(self, reason: str, t_capture_s: float) -> None:
        self._counters.vision_rejected += 1
        self._counters.rejections[reason] += 1
        self._log_frame_event(self.clock.now_s(), t_capture_s, "no_pad", reason)

    async def _fuse(self, pose: PadPoseInCamera, cov: Any) -> None:
        tel = self.link.telemetry
        latest = tel.latest_state()
        if latest is not None and latest.t_s < pose.t_s:
            await asyncio.sleep(0.02)  # the telemetry of the capture instant is still on its way
        uav = interpolate_uav_state(tel.samples_around(pose.t_s), pose.t_s)
        if not isinstance(uav, UavState):
            self._reject(uav.reason.value, pose.t_s)
            return
        try:
            obs = deck_observation(pose, uav, self.cfg.camera, cov_rvec_tvec=cov)
        except (VisionError, RecordError) as err:
            self._reject(type(err).__name__, pose.t_s)
            _log.debug("deck observation rejected", extra={"error": str(err)})
            return
        self._counters.observations += 1
        self.state = on_deck_observation(self.setup, self.state, obs)
        self._log_record(pose)
        self._log_record(obs)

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
        )

    async def _control(self) -> None:
        loop = asyncio.get_running_loop()
        period_s = 1.0 / self.cfg.control.rate_hz
        next_s = self.clock.now_s()
        while True:
            now_s = self.clock.now_s()
            vehicle = self._vehicle(now_s)
            snapshot, seen = self.state, self._core_counts()
            t0 = time.perf_counter()
            try:
                new, out, cpu_s = await loop.run_in_executor(
                    self._control_pool, _timed_tick, self.setup, snapshot, vehicle
                )
            except (ArithmeticError, ValueError, LookupError, TypeError, RuntimeError) as err:
                self._on_tick_failure(err, now_s)
                self._log_tick(vehicle, seen, None, error=f"{type(err).__name__}: {err}")
            else:
                wall_s = time.perf_counter() - t0
                self._counters.tick_failures = 0
                # frames and identifications may have updated the rest of the core state meanwhile
                self.state = adopt_tick(self.state, new)
                self._log_prediction(out, snapshot)
                compute_s = _budget_time(wall_s, cpu_s, self.cfg)
                self.state = report_compute(self.setup, self.state, out, compute_s)
                self._log_tick(vehicle, seen, out, compute_s=compute_s, wall_s=wall_s, cpu_s=cpu_s)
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

    def _on_tick_failure(self, err: Exception, now_s: float) -> None:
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
            self._log_transition(tr)
        if out.setpoint is None:
            self.streamer.set_active(False)
            self._stream_active_since_s = None
        else:
            if not self.streamer.active:
                self.streamer.set_active(True)
                self._stream_active_since_s = now_s
            self.streamer.update(out.setpoint)
            self._log_record(out.setpoint)
        if vehicle.uav is not None:
            self._log_record(vehicle.uav)
        self._last_command = out.command
        self._reconcile(out.command, self.link.telemetry.heartbeat, now_s)
        if out.transitions and self.state.mission.state.terminal and self._terminal_since_s is None:
            self._terminal_since_s = now_s
        if (
            self._terminal_since_s is not None
            and self._exit_on_terminal_s is not None
            and now_s - self._terminal_since_s >= self._exit_on_terminal_s
            and self._stop is not None
        ):
            self._stop.set()

    def _reconcile(self, cmd: MissionCommand, hb: Heartbeat | None, now_s: float) -> None:
        """Turn the mission's wishes into at most one COMMAND_LONG in flight, each kind retried no
        faster than every second."""
        if hb is None or (self._command_task is not None and not self._command_task.done()):
            return
        action = self._next_action(cmd, hb, now_s)
        if action is None:
            return
        name, make = action
        if now_s - self._last_request_s.get(name, -math.inf) < _COMMAND_RETRY_S:
            return
        self._last_request_s[name] = now_s
        self._command_task = asyncio.create_task(self._request(name, make), name=f"command-{name}")

    def _next_action(
        self, cmd: MissionCommand, hb: Heartbeat, now_s: float
    ) -> tuple[str, Callable[[], Coroutine[Any, Any, object]]] | None:
        since = self._stream_active_since_s
        autopilot = AutopilotView(
            armed=hb.armed,
            offboard=hb.offboard,
            holding=(hb.px4_main_mode, hb.px4_sub_mode) == (Px4MainMode.AUTO, Px4AutoSubMode.LOITER),
            landing=(hb.px4_main_mode, hb.px4_sub_mode) == (Px4MainMode.AUTO, Px4AutoSubMode.LAND),
            setpoints_flowing=since is not None and now_s - since >= _OFFBOARD_PRESTREAM_S,
        )
        pending = pending_requests(cmd, autopilot)
        if not pending:
            return None
        request = pending[0]  # one request in flight at a time
        link = self.link
        calls = {
            Request.OFFBOARD: link.set_offboard,
            Request.HOLD: link.hold,
            Request.LAND: link.land,
            Request.ARM: link.arm,
            Request.DISARM: link.disarm,
        }
        return request.value, calls[request]

    async def _request(self, name: str, make: Callable[[], Coroutine[Any, Any, object]]) -> None:
        try:
            await make()
            _log.info("autopilot accepted", extra={"request": name})
        except LinkError as err:
            _log.warning("autopilot request failed", extra={"request": name, "error": str(err)})

    def _maybe_identify(self, now_s: float) -> None:
        if self._identify_task is not None and not self._identify_task.done():
            return
        self.state, window = identification_window(self.setup, self.state, now_s)
        if window is not None:
            self._counters.ident_started += 1
            if self._logger is not None:
                from companion.io.flight_log import IdentificationStarted

                self._logger.log(
                    IdentificationStarted(
                        t_s=now_s, method=self.setup.estimator.method, n_observations=self.state.waves.n_obs
                    )
                )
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
        if self._logger is not None:
            from companion.io.flight_log import identification_record

            self._logger.log(
                identification_record(
                    self.clock.now_s(), modes, t_started_s=t_started_s, n_observations=n_before
                )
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

    # -- flight log ---------------------------------------------------------------------------------
    def _open_flight_log(self) -> None:
        logs = self.cfg.logs
        if not logs.enabled:
            return
        from companion.io.flight_log import FlightLogger, RunInfo, epoch_offset_ns_now, new_log_path

        info = RunInfo(
            software_version=__version__,
            config_toml=dump_toml(self.cfg),
            command=self._command,
            epoch_offset_ns=epoch_offset_ns_now(self.clock.now_s()),
        )
        self._logger = FlightLogger(new_log_path(logs.directory, self._command), run_info=info, cfg=logs)
        from companion.io.flight_log import CoreStart, core_code_digest

        self._logger.log(
            CoreStart(
                t_s=self.state.mission.started_s,  # init_core's time: no tick has run yet
                method=self.setup.controller.name,
                waves_method=self.setup.estimator.method,
                seed=self.cfg.sim.seed,
                prediction_n=self.setup.prediction_n,
                code_digest=core_code_digest(),
            )
        )

    async def _close_flight_log(self) -> None:
        if self._logger is not None:
            await self._logger.aclose()

    def _log_record(self, record: Any) -> None:
        if self._logger is not None:
            self._logger.log(record)

    def _log_prediction(self, out: TickOutput, snapshot: CoreState) -> None:
        """The prediction the tick used, keyed by the snapshot's counts so replay can re-make it; a
        held (not-yet-ready) prediction is logged under its own method name."""
        if self._logger is None or out.prediction is None:
            return
        from companion.io.flight_log import PredictionRecord

        est = out.prediction_source == "estimator"
        self._logger.log(
            PredictionRecord(
                t_s=out.t_s,
                method=self.setup.estimator.method if est else out.prediction_source,
                prediction=out.prediction,
                n_observations=snapshot.waves.n_obs,
                n_identifications=snapshot.waves.n_ident,
            )
        )

    def _core_counts(self) -> tuple[int, int, int, int]:
        """The core events the current state has seen: frames arrived, deck observations,
        identifications begun and applied (the keys a logged tick's snapshot is replayed at)."""
        c = self._counters
        return (c.frames, c.observations, c.ident_started, c.ident_applied)

    def _log_frame_event(self, t_s: float, t_capture_s: float, event: str, reason: str = "") -> None:
        if self._logger is None:
            return
        from companion.io.flight_log import FrameEvent

        try:
            record = FrameEvent(t_s=t_s, t_capture_s=t_capture_s, event=event, reason=reason)
        except RecordError as err:  # never let logging stop the frames task
            _log.debug("frame event not logged", extra={"error": str(err)})
            return
        self._logger.log(record)

    def _log_tick(
        self,
        vehicle: VehicleStatus,
        seen: tuple[int, int, int, int],
        out: TickOutput | None,
        *,
        compute_s: float = 0.0,
        wall_s: float = 0.0,
        cpu_s: float = 0.0,
        error: str = "",
    ) -> None:
        """What the tick was given (``vehicle``, the snapshot's core-event counts ``seen``) and what
        came of it (``out``, None when it raised ``error``), for replay."""
        if self._logger is None:
            return
        from companion.io.flight_log import ControlTick

        reason = "" if out is None or out.control is None else out.control.reason.value
        self._logger.log(
            ControlTick(
                vehicle=vehicle,
                n_frames=seen[0],
                n_observations=seen[1],
                n_ident_started=seen[2],
                n_ident_applied=seen[3],
                setpoint=None if out is None else out.setpoint,
                command=None if out is None else out.command,
                prediction_source="" if out is None else out.prediction_source,
                hold_reason=reason,
                compute_s=compute_s,
                wall_s=wall_s,
                cpu_s=cpu_s,
                error=error,
            )
        )

    def _log_transition(self, tr: Transition) -> None:
        if self._logger is None:
            return
        from companion.io.flight_log import MissionTransition

        self._logger.log(
            MissionTransition(
                t_s=tr.t_s, from_state=tr.from_state.value, to_state=tr.to_state.value, reason=tr.reason
            )
        )

    # -- report -------------------------------------------------------------------------------------
    def report(self) -> AppReport:
        m = self.state.mission
        offset = self.link.telemetry.clock_offset.offset_s
        gate_s = next((tr.t_s for tr in self._counters.transitions if tr.to_state is MissionState.LAND), None)
        gate_boot = None if gate_s is None or offset is None else gate_s - offset
        mpc_ms = _percentiles(self._counters.mpc_ms)
        mpc_cpu_ms = _percentiles(self._counters.mpc_cpu_ms)
        log_path = None if self._logger is None else str(Path(self._logger.path).resolve())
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
            mpc_ms=mpc_ms,
            mpc_cpu_ms=mpc_cpu_ms,
            frames=self._counters.frames,
            observations=self._counters.observations,
            vision_rejected=self._counters.vision_rejected,
            rejections=dict(self._counters.rejections),
            link=self.link.report(),
            transitions=tuple(
                {"t_s": t.t_s, "from": t.from_state.value, "to": t.to_state.value, "reason": t.reason}
                for t in self._counters.transitions
            ),
            log=log_path,
            error=self._error,
        )


def _percentiles(values_ms: list[float]) -> dict[str, float | None]:
    arr = np.asarray(values_ms, dtype=np.float64)
    if not arr.size:
        return {"p50": None, "p99": None}
    p50, p99 = np.percentile(arr, [50.0, 99.0])
    return {"p50": float(p50), "p99": float(p99)}
