"""Loopback UDP fault tools for link tests: a relay that drops, delays, duplicates and injects
datagrams in either direction, and a stray sender. Seeded randomness only.

Also a command line for measurements against running processes::

    python tests/sitl_sim/udp_faults.py stray --rate 200 --seconds 60 127.0.0.1:14540 127.0.0.1:14580
    python tests/sitl_sim/udp_faults.py listen --port 14550 --seconds 60   # a ground station stand-in
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import random
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as m

__all__ = ["Faults", "StraySender", "UdpFaultRelay", "hostile_packets"]


@dataclass(kw_only=True)
class Faults:
    """What happens to each datagram in one direction: dropped, delayed, sent twice."""

    drop_prob: float = 0.0
    delay_s: float = 0.0
    duplicate_prob: float = 0.0


@dataclass(kw_only=True)
class _Side:
    faults: Faults = field(default_factory=Faults)
    recorded: list[bytes] = field(default_factory=list)
    passed: int = 0
    dropped: int = 0
    duplicated: int = 0


class _Endpoint(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Any) -> None:
        self._on_datagram = on_datagram
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self._on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        """Nobody listening yet: the datagram is lost, as on a real network."""


class UdpFaultRelay:
    """``A <-> relay <-> B``. A talks to :attr:`a_address` (the relay answers A's last address);
    the relay talks to B at ``b_address`` from its own port. ``to_a`` / ``to_b`` carry each
    direction's :class:`Faults` and record every datagram that passed, for replays."""

    def __init__(self, b_address: tuple[str, int], *, seed: int = 0) -> None:
        self.b_address = b_address
        self.to_a = _Side()
        self.to_b = _Side()
        self._rng = random.Random(seed)
        self._a: _Endpoint | None = None
        self._b: _Endpoint | None = None
        self._a_peer: tuple[str, int] | None = None
        self.a_address: tuple[str, int] = ("127.0.0.1", 0)
        self._timers: set[asyncio.TimerHandle] = set()

    async def start(self) -> tuple[str, int]:
        loop = asyncio.get_running_loop()
        _, self._a = await loop.create_datagram_endpoint(
            lambda: _Endpoint(self._from_a), local_addr=("127.0.0.1", 0)
        )
        _, self._b = await loop.create_datagram_endpoint(
            lambda: _Endpoint(self._from_b), remote_addr=self.b_address
        )
        assert self._a.transport is not None
        host, port = self._a.transport.get_extra_info("sockname")[:2]
        self.a_address = (str(host), int(port))
        return self.a_address

    def close(self) -> None:
        for timer in self._timers:
            timer.cancel()
        for ep in (self._a, self._b):
            if ep is not None and ep.transport is not None:
                ep.transport.close()

    def _from_a(self, data: bytes, addr: tuple[str, int]) -> None:
        self._a_peer = addr
        self._relay(self.to_b, data)

    def _from_b(self, data: bytes, _addr: tuple[str, int]) -> None:
        self._relay(self.to_a, data)

    def _relay(self, side: _Side, data: bytes) -> None:
        f = side.faults
        if f.drop_prob and self._rng.random() < f.drop_prob:
            side.dropped += 1
            return
        side.recorded.append(data)
        copies = 2 if f.duplicate_prob and self._rng.random() < f.duplicate_prob else 1
        side.duplicated += copies - 1
        for _ in range(copies):
            if f.delay_s > 0.0:
                timer = asyncio.get_running_loop().call_later(f.delay_s, self._emit, side, data)
                self._timers.add(timer)
            else:
                self._emit(side, data)

    def _emit(self, side: _Side, data: bytes) -> None:
        side.passed += 1
        self.inject(side, data)

    def inject(self, side: _Side, data: bytes) -> None:
        """Send ``data`` on-path: from the relay's own socket, as if it came from the real peer."""
        if side is self.to_b:
            if self._b is not None and self._b.transport is not None:
                self._b.transport.sendto(data)
        elif self._a is not None and self._a.transport is not None and self._a_peer is not None:
            self._a.transport.sendto(data, self._a_peer)


class StraySender:
    """Sends ``packets`` round-robin to each target at ``rate_hz`` from its own port; counts replies."""

    def __init__(
        self, targets: Sequence[tuple[str, int]], packets: Sequence[bytes], *, rate_hz: float
    ) -> None:
        self.targets = list(targets)
        self.packets = list(packets)
        self.rate_hz = rate_hz
        self.sent = 0
        self.replies = 0
        self._ep: _Endpoint | None = None
        self._task: asyncio.Task[None] | None = None

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        _, self._ep = await loop.create_datagram_endpoint(
            lambda: _Endpoint(self._on_reply), local_addr=("127.0.0.1", 0)
        )
        self._task = asyncio.create_task(self._run(), name="stray-sender")

    def _on_reply(self, _data: bytes, _addr: tuple[str, int]) -> None:
        self.replies += 1

    async def _run(self) -> None:
        period_s = 1.0 / self.rate_hz
        next_s = time.monotonic()
        k = 0
        while True:
            if self._ep is None or self._ep.transport is None:
                return
            for target in self.targets:
                self._ep.transport.sendto(self.packets[k % len(self.packets)], target)
                self.sent += 1
            k += 1
            next_s += period_s
            await asyncio.sleep(max(0.0, next_s - time.monotonic()))

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._ep is not None and self._ep.transport is not None:
            self._ep.transport.close()


def hostile_packets(*, seed: int = 0) -> list[bytes]:
    """Valid MAVLink 2 packets an attacker would send, with the right ids, plus garbage: the
    autopilot's HEARTBEAT in AUTO.LOITER, a 3 m/s climb set point, DO_SET_MODE LAND, a forced
    disarm, a MAVLink 1 HEARTBEAT and random bytes."""
    ap = m.MAVLink(None, srcSystem=1, srcComponent=1)
    comp = m.MAVLink(None, srcSystem=1, srcComponent=191)
    msgs = [
        (ap, ap.heartbeat_encode(2, 12, 1, (4 << 16) | (3 << 24), 4), False),
        (
            comp,
            comp.set_position_target_local_ned_encode(0, 1, 1, 1, 1479, 0, 0, 0, 0, 0, -3.0, 0, 0, 0, 0, 0),
            False,
        ),
        (comp, comp.command_long_encode(1, 1, 176, 0, 1, 4, 6, 0, 0, 0, 0), False),
        (comp, comp.command_long_encode(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0), False),
        (ap, ap.heartbeat_encode(2, 12, 1, (4 << 16) | (3 << 24), 4), True),
    ]
    out = [bytes(msg.pack(mav, force_mavlink1=v1)) for mav, msg, v1 in msgs]
    rng = random.Random(seed)
    out.append(bytes(rng.randrange(256) for _ in range(40)))
    return out


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


async def _stray_main(args: argparse.Namespace) -> None:
    stray = StraySender([_address(t) for t in args.targets], hostile_packets(), rate_hz=args.rate)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    await stray.start()
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(stop.wait(), timeout=args.seconds)
    await stray.stop()
    sys.stdout.write(
        f"stray: sent {stray.sent} datagrams to {len(stray.targets)} targets, {stray.replies} replies\n"
    )


class _Listener(asyncio.DatagramProtocol):
    """Counts what a ground station would get; answers with a 1 Hz HEARTBEAT like QGroundControl."""

    def __init__(self) -> None:
        self.parser = m.MAVLink(None)
        self.counts: dict[str, int] = {}
        self.texts: list[str] = []
        self.first_s: dict[str, float] = {}
        self.last_s: dict[str, float] = {}
        self.sender: tuple[str, int] | None = None
        self.others = 0  # datagrams from other senders (other SITLs announcing to the same port)

    def datagram_received(self, data: bytes, addr: Any) -> None:
        sender = (str(addr[0]), int(addr[1]))
        if self.sender is None:
            self.sender = sender  # like a ground station: the first vehicle it hears
        if sender != self.sender:
            self.others += 1
            return
        now = time.monotonic()
        for msg in self.parser.parse_buffer(data) or []:
            kind = msg.get_type()
            self.counts[kind] = self.counts.get(kind, 0) + 1
            self.first_s.setdefault(kind, now)
            self.last_s[kind] = now
            if kind == "STATUSTEXT":
                self.texts.append(
                    f"{msg.get_srcSystem()}/{msg.get_srcComponent()} [{msg.severity}] {msg.text}"
                )


async def _listen_main(args: argparse.Namespace) -> None:
    listener = _Listener()
    loop = asyncio.get_running_loop()
    transport, _ = await loop.create_datagram_endpoint(lambda: listener, local_addr=("127.0.0.1", args.port))
    gcs = m.MAVLink(None, srcSystem=255, srcComponent=190)
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    deadline = loop.time() + args.seconds
    while not stop.is_set() and loop.time() < deadline:
        if listener.sender is not None:
            hb = gcs.heartbeat_encode(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE)
            transport.sendto(bytes(hb.pack(gcs)), listener.sender)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), timeout=1.0)
    transport.close()
    out = sys.stdout
    for kind in sorted(listener.counts):
        span_s = listener.last_s[kind] - listener.first_s[kind]
        rate = (listener.counts[kind] - 1) / span_s if span_s > 0 else 0.0
        out.write(f"{kind:24s} {listener.counts[kind]:7d}  {rate:7.1f} Hz over {span_s:6.1f} s\n")
    for text in listener.texts:
        out.write(f"STATUSTEXT {text}\n")
    out.write(f"from {listener.sender}; {listener.others} datagrams from other senders ignored\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    sub = p.add_subparsers(required=True)
    s = sub.add_parser("stray", help="send hostile datagrams to HOST:PORT targets at a rate")
    s.add_argument("targets", nargs="+")
    s.add_argument("--rate", type=float, default=200.0, help="datagrams per second per target")
    s.add_argument("--seconds", type=float, default=10.0)
    s.set_defaults(func=_stray_main)
    g = sub.add_parser("listen", help="count the messages a ground station on PORT receives")
    g.add_argument("--port", type=int, default=14550)
    g.add_argument("--seconds", type=float, default=60.0)
    g.set_defaults(func=_listen_main)
    args = p.parse_args()
    asyncio.run(args.func(args))


if __name__ == "__main__":
    main()
