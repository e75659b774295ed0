"""Bad bytes never crash the link: Hypothesis feeds random and mutated packets to its receive path."""

from __future__ import annotations

import asyncio
import dataclasses
import os
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from companion.config.sections.link import LinkConfig
from companion.core.clock import SimClock
from companion.core.records import VelocitySetpoint
from companion.io.mavlink_link import MavlinkLink
from companion.io.transports import SerialTransport, SerialUrl, TransportStats


class MemoryTransport:
    """In-memory transport: ``inject`` plays the autopilot, ``sent`` collects what the link wrote."""

    def __init__(self, *, packetised: bool) -> None:
        self._packetised = packetised
        self.stats = TransportStats()
        self.sent: list[bytes] = []
        self._handler: Any = None

    @property
    def packetised(self) -> bool:
        return self._packetised

    peer_locked = True  # one peer, like a serial line

    def lock_peer(self) -> None:
        """Already locked."""

    async def open(self, on_bytes: Any) -> None:
        self._handler = on_bytes

    def send(self, data: bytes) -> None:
        self.sent.append(data)

    def close(self) -> None:
        self._handler = None

    def inject(self, data: bytes) -> None:
        self._handler(data)


def _autopilot_packets() -> list[bytes]:
    out: list[bytes] = []

    class Sink:
        def write(self, data: bytes) -> None:
            out.append(bytes(data))

    mav = mavlink2.MAVLink(Sink(), srcSystem=1, srcComponent=1)
    mav.send(mav.heartbeat_encode(2, 12, 129, 6 << 16, 4))
    mav.send(mav.attitude_encode(1000, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0))
    mav.send(mav.local_position_ned_encode(1000, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0))
    mav.send(mav.extended_sys_state_encode(0, 2))
    mav.send(mav.statustext_encode(4, b"\xff\xfe not utf-8"))
    mav.send(mav.command_ack_encode(400, 0, 0, 0, 191, 1))
    mav.send(mav.battery_status_encode(0, 0, 0, 0, [65535] * 10, -1, -1, -1, 50))
    mav.send(mav.distance_sensor_encode(1000, 10, 4000, 300, 0, 0, 25, 0))
    return out


PACKETS = _autopilot_packets()


def _make_link(packetised: bool) -> tuple[MavlinkLink, MemoryTransport]:
    transport = MemoryTransport(packetised=packetised)
    link = MavlinkLink(LinkConfig(), transport, SimClock())
    asyncio.run(link.start())
    return link, transport


@st.composite
def mutated_packet(draw: st.DrawFn) -> bytes:
    data = bytearray(draw(st.sampled_from(PACKETS)))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(data) - 1))
        data[i] = draw(st.integers(0, 255))
    if draw(st.booleans()):
        data = data[: draw(st.integers(0, len(data)))]
    return bytes(data)


chunks = st.lists(st.one_of(st.binary(max_size=300), mutated_packet(), st.sampled_from(PACKETS)), max_size=12)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(chunks=chunks, packetised=st.booleans())
def test_any_bytes_never_raise_and_valid_packets_after_garbage_decode(
    chunks: list[bytes], packetised: bool
) -> None:
    link, transport = _make_link(packetised)
    for chunk in chunks:
        transport.inject(chunk)  # must not raise
    # a stream parser cannot tell a stray start marker from a real one until the claimed frame
    # (at most 280 bytes) has arrived; a datagram ends its garbage with itself
    repeats = 1 if packetised else 1 + 280 // len(PACKETS[0])
    for _ in range(repeats):
        transport.inject(PACKETS[0])
    assert link.telemetry.heartbeat is not None
    for state in link.telemetry.samples():
        assert all(abs(v) < 1e30 for v in (*state.pos_ned_m, state.roll_rad))


def test_a_datagram_with_any_one_byte_corrupted_is_never_decoded() -> None:
    link, transport = _make_link(True)
    good = PACKETS[1]  # ATTITUDE
    for i in range(len(good)):
        bad = bytearray(good)
        bad[i] ^= 0x5A
        transport.inject(bytes(bad))
    assert link.telemetry.attitude is None
    assert link.stats.malformed >= len(good)
    transport.inject(good)
    assert link.telemetry.attitude is not None


def test_a_stray_start_marker_on_a_serial_stream_costs_one_byte_not_the_packets_behind_it() -> None:
    link, transport = _make_link(False)
    transport.inject(b"\xfd\x20" + PACKETS[0] * 20)
    assert link.stats.by_type["HEARTBEAT"] == 20


def test_serial_transport_over_a_pty_carries_both_directions() -> None:
    master, slave = os.openpty()
    os.set_blocking(master, False)

    async def run() -> bytes:
        transport = SerialTransport(SerialUrl(device=os.ttyname(slave), baud=921600))
        cfg = dataclasses.replace(LinkConfig(), url=f"serial:{os.ttyname(slave)}:921600")
        link = MavlinkLink(cfg, transport, SimClock())
        await link.start()
        blob = b"".join(PACKETS)
        for k in range(0, len(blob), 7):  # arrives in arbitrary pieces on a serial line
            os.write(master, blob[k : k + 7])
        hb = await link.wait_heartbeat(2.0)
        assert hb.armed
        link.send_velocity_setpoint(VelocitySetpoint.hold_at(0.0))
        got = b""
        async with asyncio.timeout(2.0):
            while len(got) < 20:
                await asyncio.sleep(0.01)
                try:
                    got += os.read(master, 4096)
                except BlockingIOError:
                    continue
        link.close()
        return got

    try:
        got = asyncio.run(run())
    finally:
        os.close(master)
        os.close(slave)
    parser = mavlink2.MAVLink(None)
    msgs = parser.parse_buffer(got) or []
    assert [m.get_type() for m in msgs] == ["SET_POSITION_TARGET_LOCAL_NED"]
