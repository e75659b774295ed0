"""Real-time driver: the same world and MAVLink link as the lockstep API, paced by the wall clock.

UDP MAVLink 2 like PX4 SITL's onboard link: bound to ``mavlink_bind_host:mavlink_bind_port`` (PX4:
14580), sending to ``mavlink_remote_host:mavlink_remote_port`` (the companion, PX4: 14540) until a
datagram arrives; from then on it replies to the address it last heard from. Camera outputs go to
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
from companion.io.frame_wire import encode_image, encode_pose
from sitl_sim.boat import DeckMotionLike
from sitl_sim.camera import SimFrame
from sitl_sim.mavlink_link import Px4MavlinkLink
from sitl_sim.world import SitlWorld

__all__ = ["RealtimeCounters", "RealtimeSitl"]

_LOG = logging.getLogger(__name__)
_FRAME_BUFFER_LIMIT_BYTES = 16 * 1024 * 1024
_MAX_RENDERS_IN_FLIGHT = 4


@dataclass(slots=True)
class RealtimeCounters:
    ticks: int = 0
    late_steps: int = 0
    tx_datagrams: int = 0
    frames_sent: int = 0
    frames_dropped_slow_client: int = 0
    frames_dropped_render_backlog: int = 0
    render_errors: int = 0


class _MavlinkProtocol(asyncio.DatagramProtocol):
    def __init__(self, owner: RealtimeSitl) -> None:
        self._owner = owner

    def datagram_received(self, data: bytes, addr: tuple[str | object, int]) -> None:
        self._owner.on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:  # ICMP port unreachable while nobody listens
        _LOG.debug("udp error", extra={"error": str(exc)})


class RealtimeSitl:
    """The SITL in wall-clock time. ``await start()``, then ``await run(stop_event)``; or ``async with``."""

    def __init__(
        self, cfg: Config, *, deck: DeckMotionLike | None = None, camera_mode: str | None = None
    ) -> None:
        self.cfg = cfg
        self.world = SitlWorld(cfg, deck=deck, camera_mode=camera_mode)
        self.link = Px4MavlinkLink(self.world)
        self.counters = RealtimeCounters()
        c = cfg.sim
        self.remote: tuple[str, int] = (c.mavlink_remote_host, c.mavlink_remote_port)
        self._transport: asyncio.DatagramTransport | None = None
        self._server: asyncio.Server | None = None
        self._clients: list[asyncio.StreamWriter] = []
        self._client_tasks: set[asyncio.Task[None]] = set()
        self._t0: float = 0.0
        self.mavlink_address: tuple[str, int] = (c.mavlink_bind_host, c.mavlink_bind_port)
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
        """Bind the UDP endpoint and the frame server (port 0 = any free port; see the addresses)."""
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _MavlinkProtocol(self), local_addr=self.mavlink_address
        )
        self._transport = transport
        sock = transport.get_extra_info("sockname")
        self.mavlink_address = (str(sock[0]), int(sock[1]))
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
        if self._transport is not None:
            self._transport.close()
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
    def on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        """A datagram from a peer: remember where to reply, decode, answer."""
        self.remote = addr
        self._send(self.link.receive(data))

    def _send(self, packets: list[bytes]) -> None:
        if self._transport is None or self._transport.is_closing():
            return
        for pkt in packets:
            self._transport.sendto(pkt, self.remote)
            self.counters.tx_datagrams += 1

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
            self._send(self.link.poll())
            self._submit_renders()
            self._publish(self.world.delivered_frames(render=False))
            n += 1
        self.counters.ticks += 1
        if n > 1:
            self.counters.late_steps += n - 1

    async def run(self, stop: asyncio.Event) -> None:
        """Run until ``stop`` is set."""
        if self._transport is None:
            await self.start()
        dt = self.cfg.sim.physics_dt_s
        loop = asyncio.get_running_loop()
        while not stop.is_set():
            self.tick()
            wait_s = max(0.0, self._t0 + self.world.t_s + dt - loop.time())
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), timeout=wait_s)
