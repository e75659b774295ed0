"""Frame-wire faults end to end over loopback TCP: a frame server, a relay between it and the
companion's socket source that corrupts, stalls and cuts the stream one message at a time, and one
test per fault. Times are wall-clock (real sockets), each test about a second."""

from __future__ import annotations

import asyncio
import logging
import struct
import zlib
from collections.abc import Callable

import numpy as np
import pytest

from companion.io.camera import (
    CameraError,
    CameraImage,
    CameraSettings,
    SocketCameraSource,
    make_camera_source,
    reopening,
)
from companion.io.frame_wire import HEADER_BYTES, MAGIC, VERSION, encode_image

_HEAD = struct.Struct("<4sBBBBIdIIII")
_LEN_OFFSET = 28  # payload_len in the header


class FrameServer:
    """Serves ``make(seq)`` (one encoded message) every ``period_s`` to each client."""

    def __init__(self, make: Callable[[int], bytes], period_s: float) -> None:
        self._make = make
        self._period_s = period_s
        self._server: asyncio.Server | None = None
        self.port = 0

    async def _serve(self, _r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        seq = 0
        try:
            while True:
                w.write(self._make(seq))
                await w.drain()
                seq += 1
                await asyncio.sleep(self._period_s)
        except (ConnectionError, OSError):
            pass
        finally:
            w.close()

    async def __aenter__(self) -> FrameServer:
        self._server = await asyncio.start_server(self._serve, "127.0.0.1", 0)
        self.port = self._server.sockets[0].getsockname()[1]
        return self

    async def __aexit__(self, *_exc: object) -> None:
        if self._server is not None:
            self._server.close()


def corrupt_header(message: bytes) -> bytes:
    """``message`` with a bit flipped in its header's sequence number (the checksum catches it)."""
    bad = bytearray(message)
    bad[9] ^= 0x10
    return bytes(bad)


def oversized_header(message: bytes, payload_len: int = 201_000_000) -> bytes:
    """A well-formed header (valid checksum) announcing ``payload_len`` bytes, with no payload."""
    fields = list(_HEAD.unpack_from(message))
    fields[0], fields[1], fields[9] = MAGIC, VERSION, payload_len
    head = _HEAD.pack(*fields)
    return head + struct.pack("<I", zlib.crc32(head))


class FrameRelay:
    """Forwards the server's messages to one client; a fault armed with :meth:`corrupt`,
    :meth:`replace`, :meth:`stall` or :meth:`cut` applies to the next message. ``faulted_at`` is the
    loop time the fault was applied."""

    def __init__(self, upstream_port: int) -> None:
        self._upstream_port = upstream_port
        self._server: asyncio.Server | None = None
        self._fault: tuple[str, object] | None = None
        self._tasks: set[asyncio.Task[None]] = set()
        self.port = 0
        self.faulted_at: float | None = None
        self.connections = 0

    def replace(self, make_bad: Callable[[bytes], bytes]) -> None:
        """Send ``make_bad(next message)`` instead of the next message."""
        self._fault = ("replace", make_bad)

    def stall(self, seconds: float) -> None:
        """Send half of the next message, wait ``seconds``, then the rest."""
        self._fault = ("stall", seconds)

    def cut(self) -> None:
        """Send half of the next message, then close the client's connection."""
        self._fault = ("cut", None)

    async def _client(self, _r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        self.connections += 1
        up_r, up_w = await asyncio.open_connection("127.0.0.1", self._upstream_port)
        loop = asyncio.get_running_loop()
        try:
            while True:
                head = await up_r.readexactly(HEADER_BYTES)
                (n,) = struct.unpack_from("<I", head, _LEN_OFFSET)
                message = head + await up_r.readexactly(n)
                fault, self._fault = self._fault, None
                if fault is None:
                    w.write(message)
                elif fault[0] == "replace":
                    self.faulted_at = loop.time()
                    make_bad = fault[1]
                    assert callable(make_bad)
                    w.write(make_bad(message))
                else:
                    self.faulted_at = loop.time()
                    half = len(message) // 2
                    w.write(message[:half])
                    await w.drain()
                    if fault[0] == "cut":
                        return
                    stall_s = fault[1]
                    assert isinstance(stall_s, float)
                    await asyncio.sleep(stall_s)
                    w.write(message[half:])
                await w.drain()
        except (ConnectionError, OSError, asyncio.IncompleteReadError):
            pass
        finally:
            up_w.close()
            w.close()

    async def __aenter__(self) -> FrameRelay:
        def start(r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
            task = asyncio.create_task(self._client(r, w))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

        self._server = await asyncio.start_server(start, "127.0.0.1", 0)
        self.port = self._server.sockets[0].getsockname()[1]
        return self

    async def __aexit__(self, *_exc: object) -> None:
        if self._server is not None:
            self._server.close()
        for task in list(self._tasks):
            task.cancel()


W_PX, H_PX = 64, 48
PERIOD_S = 1.0 / 30.0


def _image(seq: int) -> bytes:
    img = np.full((H_PX, W_PX), seq % 251, dtype=np.uint8)
    return encode_image(seq, 0.01 * seq, img)


def _source(port: int, *, stall_timeout_s: float = 0.5) -> SocketCameraSource:
    settings = CameraSettings(
        clock=lambda: 0.0, width_px=W_PX, height_px=H_PX, stall_timeout_s=stall_timeout_s
    )
    source = make_camera_source(f"tcp:127.0.0.1:{port}", settings)
    assert isinstance(source, SocketCameraSource)
    return source


async def _frames_after_fault(
    relay: FrameRelay, source: SocketCameraSource, arm: Callable[[], None], *, want: int = 3
) -> tuple[float, list[int]]:
    """Arm a fault after a few clean frames; the delay from the fault to the next frame (s) and
    the sequence numbers received after it."""
    loop = asyncio.get_running_loop()
    first_after: float | None = None
    after: list[int] = []
    received = 0
    async with asyncio.timeout(5.0):
        async for msg in source:
            assert isinstance(msg, CameraImage)
            received += 1
            if received == 3:
                arm()
            elif relay.faulted_at is not None and received > 3:
                first_after = first_after or loop.time()
                after.append(msg.seq)
                if len(after) >= want:
                    break
    assert first_after is not None
    assert relay.faulted_at is not None
    return first_after - relay.faulted_at, after


@pytest.mark.parametrize("make_bad", [corrupt_header, oversized_header], ids=["bit-flip", "201-MB-length"])
async def test_after_a_corrupt_header_frames_flow_again_within_1_s(
    make_bad: Callable[[bytes], bytes], caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger="companion.io.camera")
    async with FrameServer(_image, PERIOD_S) as server, FrameRelay(server.port) as relay:
        source = _source(relay.port)
        delay_s, after = await _frames_after_fault(relay, source, lambda: relay.replace(make_bad))
    assert delay_s < 1.0, f"frames again {delay_s:.3f} s after the corrupt header (target < 1 s)"
    assert source.decoder.bad_headers >= 1
    assert any("resynchronised" in r.getMessage() and "bad_header" in str(r.__dict__) for r in caplog.records)
    assert after == sorted(after)


async def test_a_message_stalled_mid_way_is_dropped_and_the_stream_resynchronises() -> None:
    async with FrameServer(_image, PERIOD_S) as server, FrameRelay(server.port) as relay:
        source = _source(relay.port, stall_timeout_s=0.2)
        delay_s, after = await _frames_after_fault(relay, source, lambda: relay.stall(0.6))
    assert source.decoder.stalls == 1
    assert 0.2 <= delay_s < 1.5, f"frames again {delay_s:.3f} s after a 0.6 s stall"
    assert len(after) >= 3


async def test_a_cut_connection_is_reopened_and_frames_flow_again() -> None:
    stops: list[CameraError] = []
    async with FrameServer(_image, PERIOD_S) as server, FrameRelay(server.port) as relay:
        source = _source(relay.port)
        loop = asyncio.get_running_loop()
        received = 0
        resumed_s: float | None = None
        async with asyncio.timeout(5.0):
            async for msg in reopening(source, retry_s=0.1, on_stop=stops.append):
                assert isinstance(msg, CameraImage)
                received += 1
                if received == 3:
                    relay.cut()
                elif stops and relay.faulted_at is not None:
                    resumed_s = loop.time() - relay.faulted_at
                    break
    assert len(stops) == 1
    assert "closed" in str(stops[0])
    assert relay.connections == 2
    assert resumed_s is not None
    assert resumed_s < 1.0, f"frames again {resumed_s:.3f} s after the cut"
