"""Byte transports under the MAVLink link: UDP (listen or send-first) and serial, all on asyncio.

Nothing here blocks the event loop: UDP uses asyncio's datagram endpoints, serial a non-blocking
file descriptor configured raw with ``termios`` and watched with ``loop.add_reader``; writes that
would block are queued (bounded) and flushed from ``loop.add_writer``.

URLs (``[link] url``):

- ``udpin:HOST:PORT``  — bind HOST:PORT and answer whoever sent the last datagram (PX4 SITL's
  offboard link sends to 14540, as MAVSDK's ``udp://:14540`` listens);
- ``udpout:HOST:PORT`` — send to HOST:PORT from an ephemeral port (a MAVLink router's UDP server);
- ``serial:DEVICE:BAUD`` — e.g. ``serial:/dev/ttyACM0:921600`` (the Pixhawk's USB or TELEM port).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import termios
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from companion.io.errors import LinkUrlError, TransportError

__all__ = [
    "SerialTransport",
    "SerialUrl",
    "Transport",
    "TransportStats",
    "UdpTransport",
    "UdpUrl",
    "make_transport",
    "parse_link_url",
]

_log = logging.getLogger(__name__)

BytesHandler = Callable[[bytes], None]
MAX_WRITE_QUEUE_BYTES = 64 * 1024
_READ_CHUNK_BYTES = 4096


@dataclass(frozen=True, kw_only=True)
class UdpUrl:
    """``listen`` True for udpin (bind host:port), False for udpout (send to host:port)."""

    listen: bool
    host: str
    port: int


@dataclass(frozen=True, kw_only=True)
class SerialUrl:
    device: str
    baud: int


def parse_link_url(url: str) -> UdpUrl | SerialUrl:
    """Parse a ``[link] url``; raises :class:`LinkUrlError` naming the URL and what is wrong."""
    scheme, sep, rest = url.partition(":")
    if not sep:
        raise LinkUrlError(f"link url {url!r} has no scheme; expected udpin:, udpout: or serial:")
    host, sep, tail = rest.rpartition(":")
    if not sep or not host:
        raise LinkUrlError(f"link url {url!r} needs HOST:PORT or DEVICE:BAUD after {scheme}:")
    try:
        number = int(tail)
    except ValueError as err:
        raise LinkUrlError(f"link url {url!r}: {tail!r} is not an integer port/baud") from err
    if scheme in ("udpin", "udpout"):
        lowest = 0 if scheme == "udpin" else 1  # udpin:HOST:0 binds any free port (tests)
        if not lowest <= number < 65536:
            raise LinkUrlError(f"link url {url!r}: port {number} outside [{lowest}, 65535]")
        return UdpUrl(listen=scheme == "udpin", host=host, port=number)
    if scheme == "serial":
        if not hasattr(termios, f"B{number}"):
            raise LinkUrlError(f"link url {url!r}: baud {number} is not a rate termios supports")
        return SerialUrl(device=host, baud=number)
    raise LinkUrlError(f"link url {url!r}: unknown scheme {scheme!r}; expected udpin, udpout or serial")


@dataclass(kw_only=True)
class TransportStats:
    """Counters of one transport (owned by it, read by the link's report)."""

    bytes_rx: int = 0
    bytes_tx: int = 0
    chunks_rx: int = 0
    dropped_tx: int = 0  # writes dropped: no peer yet, queue full, or OS error
    errors: int = 0


class Transport(Protocol):
    """A bidirectional byte transport. ``packetised`` is True when each handler call is one datagram."""

    stats: TransportStats

    @property
    def packetised(self) -> bool: ...

    async def open(self, on_bytes: BytesHandler) -> None:
        """Start delivering received bytes to ``on_bytes`` (called in the event loop)."""
        ...

    def send(self, data: bytes) -> None:
        """Queue ``data`` for sending; never blocks, never raises for a transient OS error."""
        ...

    def close(self) -> None: ...


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self._owner = owner

    def datagram_received(self, data: bytes, addr: tuple[str | object, ...]) -> None:
        self._owner._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable and the like: the peer is not there (yet); count and go on
        self._owner.stats.errors += 1
        _log.debug("udp error", extra={"error": str(exc)})


class UdpTransport:
    """MAVLink over UDP. In listen mode the peer is the source of the latest datagram."""

    packetised = True

    def __init__(self, url: UdpUrl) -> None:
        self._url = url
        self._transport: asyncio.DatagramTransport | None = None
        self._peer: tuple[str | object, ...] | None = None if url.listen else (url.host, url.port)
        self._on_bytes: BytesHandler | None = None
        self.stats = TransportStats()

    @property
    def local_address(self) -> tuple[str, int]:
        """The bound (host, port); useful when port 0 was asked for."""
        if self._transport is None:
            raise TransportError("udp transport is not open")
        host, port = self._transport.get_extra_info("sockname")[:2]
        return str(host), int(port)

    async def open(self, on_bytes: BytesHandler) -> None:
        self._on_bytes = on_bytes
        loop = asyncio.get_running_loop()
        try:
            if self._url.listen:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self), local_addr=(self._url.host, self._url.port)
                )
            else:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self), remote_addr=(self._url.host, self._url.port)
                )
        except OSError as err:
            kind = "bind" if self._url.listen else "connect to"
            raise TransportError(f"cannot {kind} udp {self._url.host}:{self._url.port}: {err}") from err
        self._transport = transport

    def _on_datagram(self, data: bytes, addr: tuple[str | object, ...]) -> None:
        if self._url.listen:
            self._peer = addr
        self.stats.bytes_rx += len(data)
        self.stats.chunks_rx += 1
        if self._on_bytes is not None:
            self._on_bytes(data)

    def send(self, data: bytes) -> None:
        if self._transport is None or self._transport.is_closing() or self._peer is None:
            self.stats.dropped_tx += 1
            return
        if self._url.listen:
            self._transport.sendto(data, self._peer)
        else:
            self._transport.sendto(data)
        self.stats.bytes_tx += len(data)

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None


class SerialTransport:
    """MAVLink over a serial device: raw 8N1, no flow control, non-blocking fd on the event loop."""

    packetised = False

    def __init__(self, url: SerialUrl) -> None:
        self._url = url
        self._fd: int | None = None
        self._on_bytes: BytesHandler | None = None
        self._queue = bytearray()
        self._writer_armed = False
        self.stats = TransportStats()

    async def open(self, on_bytes: BytesHandler) -> None:
        self._on_bytes = on_bytes
        try:
            fd = os.open(self._url.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as err:
            raise TransportError(f"cannot open serial device {self._url.device!r}: {err}") from err
        try:
            _configure_raw(fd, self._url.baud)
        except (termios.error, OSError) as err:
            os.close(fd)
            raise TransportError(
                f"cannot configure {self._url.device!r} at {self._url.baud} baud: {err}"
            ) from err
        self._fd = fd
        asyncio.get_running_loop().add_reader(fd, self._on_readable)

    def _on_readable(self) -> None:
        if self._fd is None:
            return
        try:
            data = os.read(self._fd, _READ_CHUNK_BYTES)
        except BlockingIOError:
            return
        except OSError as err:
            self.stats.errors += 1
            _log.error("serial read failed; closing", extra={"device": self._url.device, "error": str(err)})
            self.close()
            return
        if not data:  # the device went away (USB unplugged, pty closed)
            _log.error("serial device closed", extra={"device": self._url.device})
            self.close()
            return
        self.stats.bytes_rx += len(data)
        self.stats.chunks_rx += 1
        if self._on_bytes is not None:
            self._on_bytes(data)

    def send(self, data: bytes) -> None:
        if self._fd is None:
            self.stats.dropped_tx += 1
            return
        if len(self._queue) + len(data) > MAX_WRITE_QUEUE_BYTES:
            self.stats.dropped_tx += 1  # the line is slower than we talk: drop rather than lag
            return
        self._queue.extend(data)
        self._flush()

    def _flush(self) -> None:
        if self._fd is None:
            return
        try:
            written = os.write(self._fd, self._queue)
        except BlockingIOError:
            written = 0
        except OSError as err:
            self.stats.errors += 1
            self.stats.dropped_tx += 1
            _log.warning("serial write failed", extra={"device": self._url.device, "error": str(err)})
            self._queue.clear()
            written = 0
        self.stats.bytes_tx += written
        del self._queue[:written]
        loop = asyncio.get_running_loop()
        if self._queue and not self._writer_armed:
            loop.add_writer(self._fd, self._flush)
            self._writer_armed = True
        elif not self._queue and self._writer_armed:
            loop.remove_writer(self._fd)
            self._writer_armed = False

    def close(self) -> None:
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        with contextlib.suppress(RuntimeError):  # no running loop any more at interpreter exit
            loop = asyncio.get_running_loop()
            loop.remove_reader(fd)
            if self._writer_armed:
                loop.remove_writer(fd)
        self._writer_armed = False
        os.close(fd)


def _configure_raw(fd: int, baud: int) -> None:
    """cfmakeraw-equivalent 8N1 with receiver on, modem lines ignored, at ``baud``."""
    speed = getattr(termios, f"B{baud}")
    attrs = termios.tcgetattr(fd)
    iflag, oflag, cflag, lflag = attrs[0], attrs[1], attrs[2], attrs[3]
    iflag &= ~(
        termios.IGNBRK
        | termios.BRKINT
        | termios.PARMRK
        | termios.ISTRIP
        | termios.INLCR
        | termios.IGNCR
        | termios.ICRNL
        | termios.IXON
        | termios.IXOFF
        | termios.IXANY
    )
    oflag &= ~termios.OPOST
    lflag &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
    cflag &= ~(termios.CSIZE | termios.PARENB | termios.CSTOPB | termios.CRTSCTS)
    cflag |= termios.CS8 | termios.CREAD | termios.CLOCAL
    attrs[0], attrs[1], attrs[2], attrs[3] = iflag, oflag, cflag, lflag
    attrs[4], attrs[5] = speed, speed
    cc = attrs[6]
    cc[termios.VMIN] = 0
    cc[termios.VTIME] = 0
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


def make_transport(url: str) -> UdpTransport | SerialTransport:
    """The transport for a ``[link] url`` (not yet opened)."""
    parsed = parse_link_url(url)
    if isinstance(parsed, UdpUrl):
        return UdpTransport(parsed)
    return SerialTransport(parsed)
