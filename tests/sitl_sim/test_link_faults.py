"""The companion's link and the real-time SITL over loopback UDP under attack and faults: a stray
sender at 200 datagrams/s, packets injected on-path (unsigned, replayed, foreign), and a relay that
drops, delays and duplicates. Nothing injected is acted on; the real peers keep their link."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import os
from collections.abc import AsyncIterator
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as m

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.config.sections.link import LinkConfig
from companion.core.records import VelocitySetpoint
from companion.io.clock import WallClock
from companion.io.mavlink_link import MavlinkLink
from companion.io.transports import UdpTransport, UdpUrl
from sitl_sim.autopilot import Px4Mode
from sitl_sim.realtime import RealtimeSitl

pytestmark = pytest.mark.timeout(60)


def _sitl_config(remote_port: int, key_hex: str) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(
        {
            "camera_mode": "off",
            "mavlink_bind_port": 0,
            "mavlink_remote_port": remote_port,
            "mavlink_gcs_enabled": False,
            "mavlink_signing_key_hex": key_hex,
            "rate_heartbeat_hz": 5.0,
            "start_alt_m": 3.0,
            "wind_mean_m_s": 0.0,
        }
    )
    return config_from_mapping(data)


@dataclass
class Flight:
    link: MavlinkLink
    sitl: RealtimeSitl
    companion_address: tuple[str, int]
    relay: Any = None


async def _stream(link: MavlinkLink) -> None:
    """Hold set points at 20 Hz, as the companion's streamer does."""
    while True:
        link.send_velocity_setpoint(VelocitySetpoint.hold_at(0.0))
        await asyncio.sleep(0.05)


@contextlib.asynccontextmanager
async def _flight(
    udp_faults: ModuleType, *, key_hex: str = "", relay_faults: Any = None
) -> AsyncIterator[Flight]:
    """The SITL hovering at 3 m and the companion's link in OFFBOARD, streaming hold set points;
    with ``relay_faults`` the two talk through a fault relay (SITL on its A side)."""
    cfg = dataclasses.replace(
        LinkConfig(),
        url="udpin:127.0.0.1:0",
        signing_key_hex=key_hex,
        heartbeat_rate_hz=5.0,
        command_timeout_s=0.3,
    )
    transport = UdpTransport(UdpUrl(listen=True, host="127.0.0.1", port=0))
    link = MavlinkLink(cfg, transport, WallClock())
    await link.start()
    address = transport.local_address
    relay = None
    if relay_faults is not None:
        relay = udp_faults.UdpFaultRelay(address, seed=3)
        relay.to_a.faults, relay.to_b.faults = relay_faults
        address = await relay.start()
    sitl = RealtimeSitl(_sitl_config(address[1], key_hex))
    stop = asyncio.Event()
    await sitl.start()
    tasks = [
        asyncio.create_task(sitl.run(stop)),
        asyncio.create_task(link.run_heartbeat()),
        asyncio.create_task(_stream(link)),
    ]
    try:
        await link.wait_heartbeat(5.0)
        await asyncio.sleep(0.3)  # set points flowing before OFFBOARD, as PX4 requires
        await link.set_offboard()
        yield Flight(link=link, sitl=sitl, companion_address=transport.local_address, relay=relay)
    finally:
        stop.set()
        for task in tasks[1:]:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        link.close()
        if relay is not None:
            relay.close()
        await sitl.close()


async def test_a_stray_at_200_per_s_diverts_no_setpoint_and_no_telemetry(udp_faults: ModuleType) -> None:
    async with _flight(udp_faults) as f:
        sitl, link = f.sitl, f.link
        alt0_m = -sitl.world.drone.d_m
        stray = udp_faults.StraySender(
            [f.companion_address, sitl.onboard.address], udp_faults.hostile_packets(), rate_hz=200.0
        )
        sent_before = link.stats.setpoints_tx
        rx_before = sitl.onboard.link.counters.rx_setpoints
        await stray.start()
        await asyncio.sleep(2.0)
        await stray.stop()
        await asyncio.sleep(0.1)
        sent = link.stats.setpoints_tx - sent_before
        received = sitl.onboard.link.counters.rx_setpoints - rx_before
        assert stray.sent >= 600, f"the stray sent only {stray.sent} datagrams in 2 s"
        assert stray.replies == 0, f"{stray.replies} datagrams went to the stray"
        assert received >= sent - 2, f"SITL got {received} of {sent} set points"
        assert link.transport.stats.strays >= 300
        assert sitl.onboard.transport.stats.strays >= 300
        assert sitl.world.autopilot.mode == Px4Mode.OFFBOARD
        assert sitl.world.autopilot.armed
        assert abs(-sitl.world.drone.d_m - alt0_m) < 0.5, "the stray's climb set point was flown"
        hb = link.telemetry.heartbeat
        assert hb is not None
        assert hb.offboard


def _recorded(frames: list[bytes], kind: str) -> list[bytes]:
    parser = m.MAVLink(None)
    out = []
    for frame in frames:
        msgs = parser.parse_buffer(frame) or []
        if any(x.get_type() == kind for x in msgs):
            out.append(frame)
    return out


async def test_signed_link_rejects_unsigned_replayed_and_foreign_packets_injected_on_path(
    udp_faults: ModuleType,
) -> None:
    key_hex = os.urandom(32).hex()
    async with _flight(
        udp_faults, key_hex=key_hex, relay_faults=(udp_faults.Faults(), udp_faults.Faults())
    ) as f:
        sitl, link, relay = f.sitl, f.link, f.relay
        hold_heartbeat = _recorded(relay.to_b.recorded, "HEARTBEAT")[0]  # the SITL's, before OFFBOARD
        old_setpoint = _recorded(relay.to_a.recorded, "SET_POSITION_TARGET_LOCAL_NED")[0]
        hostile = udp_faults.hostile_packets()
        wrong = m.MAVLink(None, srcSystem=77, srcComponent=1)
        wrong.signing.secret_key = bytes(32)
        wrong.signing.sign_outgoing = True
        wrong.signing.timestamp = 10**12
        forged_disarm = bytes(wrong.command_long_encode(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0).pack(wrong))
        sitl_bad0 = sitl.onboard.link.counters.rx_bad_signature
        link_bad0 = link.stats.bad_signature
        for frame in (
            hostile[2],
            hostile[3],
            old_setpoint,
            forged_disarm,
        ):  # to the SITL, from its peer's address
            relay.inject(relay.to_a, frame)
        for frame in (hostile[0], hold_heartbeat):  # to the companion
            relay.inject(relay.to_b, frame)
        await asyncio.sleep(0.5)
        assert sitl.onboard.link.counters.rx_bad_signature - sitl_bad0 == 4
        assert link.stats.bad_signature - link_bad0 == 2
        assert sitl.world.autopilot.mode == Px4Mode.OFFBOARD
        assert sitl.world.autopilot.armed
        hb = link.telemetry.heartbeat
        assert hb is not None
        assert hb.offboard, "a replayed HOLD heartbeat was taken for the autopilot's"
        assert link.report()["replayed"] >= 1


async def test_a_lossy_delaying_duplicating_path_still_carries_a_signed_link(udp_faults: ModuleType) -> None:
    faults = udp_faults.Faults(drop_prob=0.1, delay_s=0.03, duplicate_prob=0.2)
    key_hex = os.urandom(32).hex()
    async with _flight(udp_faults, key_hex=key_hex, relay_faults=(faults, faults)) as f:
        sitl, link, relay = f.sitl, f.link, f.relay
        sent0, rx0 = link.stats.setpoints_tx, sitl.onboard.link.counters.rx_setpoints
        await asyncio.sleep(1.5)
        sent = link.stats.setpoints_tx - sent0
        received = sitl.onboard.link.counters.rx_setpoints - rx0
        assert relay.to_b.dropped > 0
        assert relay.to_b.duplicated > 0
        assert 0.75 * sent <= received <= sent, (
            f"SITL used {received} of {sent} set points"
        )  # duplicates refused
        assert link.report()["replayed"] > 0  # the duplicated signed frames
        assert sitl.world.autopilot.mode == Px4Mode.OFFBOARD
        assert not sitl.world.autopilot.failsafe
