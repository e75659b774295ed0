"""Byte transports under the MAVLink link: UDP (listen or send-first) and serial, all on asyncio.

Nothing here blocks the event loop: UDP uses asyncio's datagram endpoints, serial a non-blocking
file descriptor configured raw with ``termios`` and watched with ``loop.add_reader``; writes that
would block are queued (bounded) and flushed from ``loop.add_writer``.

URLs (``[link] url``):

- ``udpin:HOST:PORT``  — bind HOST:PORT and wait to be spoken to (PX4 SITL's offboard link sends
  to 14540, as MAVSDK's ``udp://:14540`` listens);
- ``udpout:HOST:PORT`` — send to HOST:PORT from an ephemeral port (a MAVLink router's UDP server);
- ``serial:DEVICE:BAUD`` — e.g. ``serial:/dev/ttyACM0:921600`` (the Pixhawk's USB or TELEM port).

Peer locking: a UDP endpoint talks to one peer and never follows other senders. ``udpout`` is
locked to its remote from the start (a connected socket; the OS drops other senders); ``udpin``
is locked to a configured peer address, or else to the sender of the datagram during whose
delivery the MAVLink layer calls :meth:`UdpTransport.lock_peer` (the first HEARTBEAT from the
expected system and component). Until then nothing is sent, or, with ``default_remote``, sent
there (the SITL, as PX4, announces itself to 14540). Datagrams from anyone else once locked are
counted in ``stats.strays`` and dropped unread.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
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
    "parse_udp_address",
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


def parse_udp_address(text: str) -> tuple[str, int]:
    """A numeric ``HOST:PORT`` (IPv4 or IPv6 in brackets); raises :class:`LinkUrlError`."""
    host, sep, port_text = text.rpartition(":")
    host = host.removeprefix("[").removesuffix("]")
    try:
        port = int(port_text)
        ipaddress.ip_address(host)
    except ValueError as err:
        raise LinkUrlError(f"udp peer {text!r} is not a numeric HOST:PORT") from err
    if not sep or not 1 <= port < 65536:
        raise LinkUrlError(f"udp peer {text!r}: port outside [1, 65535]")
    return host, port


@dataclass(kw_only=True)
class TransportStats:
    """Counters of one transport (owned by it, read by the link's report)."""

    bytes_rx: int = 0
    bytes_tx: int = 0
    chunks_rx: int = 0
    dropped_tx: int = 0  # writes dropped: no peer yet, queue full, or OS error
    errors: int = 0
    strays: int = 0  # datagrams from other senders than the locked peer (dropped unread)


class Transport(Protocol):
    """A bidirectional byte transport. ``packetised`` is True when each handler call is one datagram."""

    stats: TransportStats

    @property
    def packetised(self) -> bool: ...

    @property
    def peer_locked(self) -> bool:
        """True once the transport talks to one peer only (always for serial and udpout)."""
        ...

    def lock_peer(self) -> None:
        """Lock to the sender of the bytes being delivered (called from inside ``on_bytes``)."""
        ...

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
    """MAVLink over UDP, locked to one peer (see the module docstring)."""

    packetised = True

    def __init__(
        self,
        url: UdpUrl,
        *,
        peer: tuple[str, int] | None = None,
        default_remote: tuple[str, int] | None = None,
    ) -> None:
        self._url = url
        self._transport: asyncio.DatagramTransport | None = None
        self._peer: tuple[str, int] | None = peer if url.listen else (url.host, url.port)
        self._locked = self._peer is not None
        self._default_remote = default_remote
        self._sender: tuple[str, int] | None = None
        self._on_bytes: BytesHandler | None = None
        self.stats = TransportStats()

    @property
    def local_address(self) -> tuple[str, int]:
        """The bound (host, port); useful when port 0 was asked for."""
        if self._transport is None:
            raise TransportError("udp transport is not open")
        host, port = self._transport.get_extra_info("sockname")[:2]
        return str(host), int(port)

    @property
    def peer(self) -> tuple[str, int] | None:
        """The locked peer's (host, port), or None before the lock."""
        return self._peer if self._locked else None

    @property
    def peer_locked(self) -> bool:
        return self._locked

    def lock_peer(self) -> None:
        if self._locked or self._sender is None:
            return
        self._peer = self._sender
        self._locked = True
        _log.info("udp peer locked", extra={"peer": f"{self._peer[0]}:{self._peer[1]}"})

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
        port = addr[1]
        sender = (str(addr[0]), port if isinstance(port, int) else -1)
        if self._locked and self._url.listen and sender != self._peer:
            self.stats.strays += 1
            return
        self.stats.bytes_rx += len(data)
        self.stats.chunks_rx += 1
        if self._on_bytes is not None:
            self._sender = sender
            try:
                self._on_bytes(data)
            finally:
                self._sender = None

    def send(self, data: bytes) -> None:
        target = self._peer if self._locked else self._default_remote
        if self._transport is None or self._transport.is_closing() or target is None:
            self.stats.dropped_tx += 1
            return
        if self._url.listen:
            self._transport.sendto(data, target)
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
    peer_locked = True  # point to point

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

    def lock_peer(self) -> None:
        """A serial line has one peer already."""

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


def make_transport(url: str, *, udp_peer: str = "") -> UdpTransport | SerialTransport:
    """The transport for a ``[link] url`` (not yet opened); ``udp_peer`` (numeric ``HOST:PORT``)
    locks a ``udpin`` endpoint to that sender from the start."""
    parsed = parse_link_url(url)
    if isinstance(parsed, UdpUrl):
        return UdpTransport(parsed, peer=parse_udp_address(udp_peer) if udp_peer else None)
    return SerialTransport(parsed)
