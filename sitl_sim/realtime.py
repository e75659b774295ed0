"""Real-time driver: the same world and MAVLink link as the lockstep API, paced by the wall clock.

UDP MAVLink 2 like PX4 SITL's MAVLink instances, one locked endpoint each (:class:`MavlinkInstance`):

- onboard: bound to ``mavlink_bind_host:mavlink_bind_port`` (PX4: 14580), announcing itself to
  ``mavlink_remote_host:mavlink_remote_port`` (the companion, PX4: 14540);
- ground station (``mavlink_gcs_enabled``): bound to ``mavlink_gcs_bind_port`` (PX4: 18570; any free
  port when that one is taken), announcing itself to ``mavlink_gcs_remote_host:mavlink_gcs_remote_port``
  (QGroundControl listens on 14550).

Each endpoint locks to the first address whose HEARTBEAT (signed, with signing on) arrives (the
onboard one, with ``mavlink_lock_remote``, to its remote from the start) and never follows another
sender: strays are counted, not read, not answered. Each has its own
telemetry streams at the configured rates. A message one instance receives that is not addressed
to the autopilot alone is forwarded unchanged to the other instances (PX4's MAVLink forwarding), so
a ground station's command to the companion reaches it, and the companion's STATUSTEXT reaches
the ground station. Camera outputs go to
every client of a TCP frame socket (``frame_host:frame_port``) in the :mod:`companion.io.frame_wire`
format, at their delivery time, with their capture times in the boot-time base of time_boot_ms.

Rendered frames (image mode) are drawn on one worker thread from the moment they are captured and
sent at their delivery time or when drawn, whichever is later, in capture order; the event loop never
waits for the renderer (at most ``_MAX_RENDERS_IN_FLIGHT`` frames are queued; more are dropped and
counted). With no frame client connected nothing is drawn.

Timing: simulated time = loop clock - start. Each tick advances the world in ``physics_dt_s`` steps up
to the clock and polls telemetry after every step, so a late tick catches up with correctly stamped
messages and the configured rates hold on average. A slow frame client loses frames (counted), it never
stalls the loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.config.model import Config
from companion.io.errors import TransportError
from companion.io.frame_wire import encode_image, encode_pose
from companion.io.transports import UdpTransport, UdpUrl
from sitl_sim.boat import DeckMotionLike
from sitl_sim.camera import SimFrame
from sitl_sim.mavlink_link import Px4MavlinkLink
from sitl_sim.world import SitlWorld

__all__ = ["MavlinkInstance", "RealtimeCounters", "RealtimeSitl"]

_LOG = logging.getLogger(__name__)
_FRAME_BUFFER_LIMIT_BYTES = 16 * 1024 * 1024
_MAX_RENDERS_IN_FLIGHT = 4


@dataclass(slots=True)
class RealtimeCounters:
    ticks: int = 0
    late_steps: int = 0
    tx_datagrams: int = 0
    forwarded: int = 0
    frames_sent: int = 0
    frames_dropped_slow_client: int = 0
    frames_dropped_render_backlog: int = 0
    render_errors: int = 0


class MavlinkInstance:
    """One MAVLink endpoint of the SITL: a locked UDP transport and its own :class:`Px4MavlinkLink`."""

    def __init__(
        self,
        owner: RealtimeSitl,
        *,
        name: str,
        bind: tuple[str, int],
        remote: tuple[str, int],
        link_id: int,
        lock_remote: bool = False,
    ) -> None:
        self.name = name
        self._owner = owner
        self.bind = bind
        self.remote = remote
        self.link = Px4MavlinkLink(owner.world, lock_peer=True, signing_link_id=link_id, params=owner.params)
        self.transport = UdpTransport(
            UdpUrl(listen=True, host=bind[0], port=bind[1]),
            peer=remote if lock_remote else None,
            default_remote=remote,
        )
        self.address: tuple[str, int] = bind

    async def open(self, *, any_port_if_taken: bool = False) -> None:
        try:
            await self.transport.open(self._on_bytes)
        except TransportError:
            if not any_port_if_taken:
                raise
            _LOG.warning(
                "mavlink port taken, using any free port", extra={"instance": self.name, "port": self.bind[1]}
            )
            self.transport = UdpTransport(
                UdpUrl(listen=True, host=self.bind[0], port=0), default_remote=self.remote
            )
            await self.transport.open(self._on_bytes)
        self.address = self.transport.local_address

    @property
    def peer(self) -> tuple[str, int] | None:
        return self.transport.peer

    def _on_bytes(self, data: bytes) -> None:
        replies = self.link.receive(data)
        if self.link.peer_system is not None:
            self.transport.lock_peer()  # no-op once locked
        self.send(replies)
        forward = self.link.take_forward()
        if forward:
            self._owner.forward_from(self, forward)

    def send(self, packets: list[bytes]) -> None:
        for pkt in packets:
            self.transport.send(pkt)
        self._owner.counters.tx_datagrams += len(packets)

    def close(self) -> None:
        self.transport.close()


class RealtimeSitl:
    """The SITL in wall-clock time. ``await start()``, then ``await run(stop_event)``; or ``async with``."""

    def __init__(
        self, cfg: Config, *, deck: DeckMotionLike | None = None, camera_mode: str | None = None
    ) -> None:
        self.cfg = cfg
        self.world = SitlWorld(cfg, deck=deck, camera_mode=camera_mode)
        self.counters = RealtimeCounters()
        self.params: dict[str, float] = {}  # PARAM_SET values of this session, one set for every instance
        c = cfg.sim
        self.onboard = MavlinkInstance(
            self,
            name="onboard",
            bind=(c.mavlink_bind_host, c.mavlink_bind_port),
            remote=(c.mavlink_remote_host, c.mavlink_remote_port),
            link_id=0,
            lock_remote=c.mavlink_lock_remote,
        )
        self.instances = [self.onboard]
        if c.mavlink_gcs_enabled:
            self.gcs: MavlinkInstance | None = MavlinkInstance(
                self,
                name="gcs",
                bind=(c.mavlink_bind_host, c.mavlink_gcs_bind_port),
                remote=(c.mavlink_gcs_remote_host, c.mavlink_gcs_remote_port),
                link_id=1,
            )
            self.instances.append(self.gcs)
        else:
            self.gcs = None
        self.link = self.onboard.link
        self._started = False
        self._server: asyncio.Server | None = None
        self._clients: list[asyncio.StreamWriter] = []
        self._client_tasks: set[asyncio.Task[None]] = set()
        self._t0: float = 0.0
        self.frame_address: tuple[str, int] = (c.frame_host, c.frame_port)
        cam = self.world.camera
        self._render_pool = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="sitl-render")
            if cam is not None and cam.mode == "image"
            else None
        )
        self._renders: dict[int, asyncio.Future[npt.NDArray[np.uint8]]] = {}
        self._last_submitted_seq = 0
        self._to_publish: asyncio.Queue[tuple[SimFrame, asyncio.Future[npt.NDArray[np.uint8]]]] = (
            asyncio.Queue()
        )
        self._publisher: asyncio.Task[None] | None = None

    # ------------------------------------------------------------------ set-up
    async def start(self) -> None:
        """Bind the UDP endpoints and the frame server (port 0 = any free port; see the addresses)."""
        loop = asyncio.get_running_loop()
        await self.onboard.open()
        if self.gcs is not None:
            await self.gcs.open(any_port_if_taken=True)
        self._started = True
        if self.world.camera is not None:
            self._server = await asyncio.start_server(self._on_client, *self.frame_address)
            fsock = self._server.sockets[0].getsockname()
            self.frame_address = (str(fsock[0]), int(fsock[1]))
        if self._render_pool is not None:
            self._publisher = asyncio.create_task(self._publish_rendered(), name="sitl-frame-publisher")
        self._t0 = loop.time()

    async def close(self) -> None:
        if self._publisher is not None:
            self._publisher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._publisher
        if self._render_pool is not None:
            self._render_pool.shutdown(wait=False, cancel_futures=True)
        for instance in self.instances:
            instance.close()
        if self._server is not None:
            self._server.close()
        for w in self._clients:
            w.close()
        self._clients.clear()
        if self._client_tasks:  # their reads end at EOF now that the sockets are closed
            await asyncio.wait(self._client_tasks, timeout=2.0)
        if self._server is not None:
            await self._server.wait_closed()

    async def __aenter__(self) -> RealtimeSitl:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._client_tasks.add(task)
            task.add_done_callback(self._client_tasks.discard)
        self._clients.append(writer)
        _LOG.debug("frame client connected", extra={"peer": str(writer.get_extra_info("peername"))})
        with contextlib.suppress(ConnectionError):
            await reader.read()  # returns at EOF: the client went away
        if writer in self._clients:
            self._clients.remove(writer)
        writer.close()

    # ------------------------------------------------------------------ I/O
    @property
    def mavlink_address(self) -> tuple[str, int]:
        """The onboard (companion) endpoint's bound address."""
        return self.onboard.address

    @property
    def remote(self) -> tuple[str, int]:
        """Where the onboard endpoint sends: its locked peer, or the configured remote before."""
        return self.onboard.peer or self.onboard.remote

    def forward_from(self, source: MavlinkInstance, frames: list[bytes]) -> None:
        """Pass frames ``source`` received to every other instance's peer, unchanged."""
        for instance in self.instances:
            if instance is not source:
                instance.send(frames)
                self.counters.forwarded += len(frames)

    def _write(self, data: bytes) -> None:
        for w in list(self._clients):
            if w.is_closing():
                self._clients.remove(w)
                continue
            if w.transport.get_write_buffer_size() > _FRAME_BUFFER_LIMIT_BYTES:
                self.counters.frames_dropped_slow_client += 1
                continue
            w.write(data)
            self.counters.frames_sent += 1

    def _submit_renders(self) -> None:
        cam = self.world.camera
        if self._render_pool is None or cam is None:
            return
        loop = asyncio.get_running_loop()
        for fr in self.world.captured_frames():
            if fr.seq <= self._last_submitted_seq or fr.render_job is None:
                continue
            self._last_submitted_seq = fr.seq
            if not self._clients:
                continue  # nobody would see it: do not draw it
            if len(self._renders) >= _MAX_RENDERS_IN_FLIGHT:
                self.counters.frames_dropped_render_backlog += 1
                continue
            self._renders[fr.seq] = loop.run_in_executor(self._render_pool, cam.render, fr.render_job)

    def _publish(self, frames: list[SimFrame]) -> None:
        for fr in frames:
            if fr.pose is not None:
                self._write(encode_pose(fr.seq, fr.pose))
            elif fr.image is not None:
                self._write(encode_image(fr.seq, fr.t_capture_s, fr.image))
            elif fr.render_job is not None:
                fut = self._renders.pop(fr.seq, None)
                if fut is not None:  # None: dropped for the backlog
                    self._to_publish.put_nowait((fr, fut))

    async def _publish_rendered(self) -> None:
        """Send rendered frames in capture order as their renders finish."""
        while True:
            fr, fut = await self._to_publish.get()
            try:
                image = await fut
            except (ValueError, RuntimeError, TypeError) as err:  # a renderer fault loses one frame
                self.counters.render_errors += 1
                _LOG.warning("render failed", extra={"seq": fr.seq, "error": str(err)})
                continue
            self._write(encode_image(fr.seq, fr.t_capture_s, image))

    # ------------------------------------------------------------------ the loop
    def sim_time_now_s(self) -> float:
        """Wall-clock time since start, s (what simulated time is chasing)."""
        return asyncio.get_running_loop().time() - self._t0

    def tick(self) -> None:
        """Advance the world to the clock in physics steps, sending telemetry after each step."""
        dt = self.cfg.sim.physics_dt_s
        target = self.sim_time_now_s()
        n = 0
        while self.world.t_s + dt <= target + 1e-9:
            self.world.advance(dt)
            for instance in self.instances:
                instance.send(instance.link.poll())
            self._submit_renders()
            self._publish(self.world.delivered_frames(render=False))
            n += 1
        self.counters.ticks += 1
        if n > 1:
            self.counters.late_steps += n - 1

    async def run(self, stop: asyncio.Event) -> None:
        """Run until ``stop`` is set."""
        if not self._started:
            await self.start()
        dt = self.cfg.sim.physics_dt_s
        loop = asyncio.get_running_loop()
        while not stop.is_set():
            self.tick()
            wait_s = max(0.0, self._t0 + self.world.t_s + dt - loop.time())
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), timeout=wait_s)
