"""The real-time SITL's MAVLink instances over loopback UDP: each locks to its peer, strays and foreign
systems are not obeyed, and a message for the companion is forwarded from the ground station's link."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as m

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from sitl_sim.realtime import RealtimeSitl


def _config(**sim: object) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(
        {
            "camera_mode": "off",
            "mavlink_bind_port": 0,
            "mavlink_remote_port": 9,  # discard: the peers below speak first
            "mavlink_gcs_bind_port": 0,
            "mavlink_gcs_remote_port": 9,
            "wind_mean_m_s": 0.0,
            **sim,
        }
    )
    return config_from_mapping(data)


class Peer(asyncio.DatagramProtocol):
    """A raw MAVLink peer on its own UDP port."""

    def __init__(self, sysid: int, compid: int) -> None:
        self.mav = m.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser = m.MAVLink(None)
        self.received: list[Any] = []
        self.datagrams = 0
        self.arrivals = asyncio.Event()
        self.transport: asyncio.DatagramTransport | None = None
        self.addr: tuple[str, int] = ("127.0.0.1", 0)

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.datagrams += 1
        self.received.extend(self.parser.parse_buffer(data) or [])
        self.arrivals.set()

    def send(self, *msgs: Any) -> None:
        data = b""
        for msg in msgs:
            data += bytes(msg.pack(self.mav))
            self.mav.seq = (self.mav.seq + 1) % 256
        assert self.transport is not None
        self.transport.sendto(data, self.addr)

    def heartbeat(self) -> Any:
        return self.mav.heartbeat_encode(m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, 4)

    def of_type(self, kind: str) -> list[Any]:
        return [x for x in self.received if x.get_type() == kind]


async def _peer(sysid: int, compid: int, addr: tuple[str, int]) -> Peer:
    peer = Peer(sysid, compid)
    peer.addr = addr
    await asyncio.get_running_loop().create_datagram_endpoint(lambda: peer, local_addr=("127.0.0.1", 0))
    return peer


async def _until(peer: Peer, predicate: Any, timeout_s: float = 3.0) -> None:
    """Wait until ``predicate()``, checking after each datagram ``peer`` receives (telemetry: 100 Hz)."""
    async with asyncio.timeout(timeout_s):
        while not predicate():
            peer.arrivals.clear()
            await peer.arrivals.wait()


@pytest.fixture
async def sitl() -> AsyncIterator[RealtimeSitl]:
    sim = RealtimeSitl(_config())
    stop = asyncio.Event()
    await sim.start()
    task = asyncio.create_task(sim.run(stop))
    yield sim
    stop.set()
    await task
    await sim.close()


@pytest.mark.timeout(30)
async def test_the_onboard_link_locks_to_the_first_heartbeat_and_ignores_a_stray(sitl: RealtimeSitl) -> None:
    companion = await _peer(1, 191, sitl.onboard.address)
    stray = await _peer(1, 191, sitl.onboard.address)  # same ids, another port
    stray.send(stray.mav.command_long_encode(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    await asyncio.sleep(0.1)
    assert not sitl.world.autopilot.armed  # no HEARTBEAT yet: nothing is obeyed
    companion.send(companion.heartbeat())
    await _until(companion, lambda: companion.of_type("ATTITUDE"))
    stray.send(stray.heartbeat(), stray.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    await _until(companion, lambda: sitl.onboard.transport.stats.strays >= 1)
    await asyncio.sleep(0.1)
    assert not sitl.world.autopilot.armed
    assert stray.datagrams == 0  # never answered
    foreign = m.MAVLink(None, srcSystem=77, srcComponent=1)  # a foreign system on the locked address
    companion.mav = foreign
    companion.send(foreign.command_long_encode(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    await _until(companion, lambda: sitl.onboard.link.counters.rx_foreign_source >= 1)
    assert not sitl.world.autopilot.armed
    assert not companion.of_type("COMMAND_ACK")


@pytest.mark.timeout(30)
async def test_a_ground_station_command_for_the_companion_is_forwarded_and_both_get_telemetry(
    sitl: RealtimeSitl,
) -> None:
    assert sitl.gcs is not None
    companion = await _peer(1, 191, sitl.onboard.address)
    gcs = await _peer(255, 190, sitl.gcs.address)
    companion.send(companion.heartbeat())
    gcs.send(gcs.heartbeat())
    await _until(companion, lambda: companion.of_type("ATTITUDE") and gcs.of_type("ATTITUDE"))
    gcs.send(gcs.mav.command_long_encode(1, 191, 31010, 0, 1, 0, 0, 0, 0, 0, 0))
    await _until(companion, lambda: companion.of_type("COMMAND_LONG"))
    (cmd,) = companion.of_type("COMMAND_LONG")
    assert (cmd.get_srcSystem(), cmd.command, cmd.target_component) == (255, 31010, 191)
    companion.send(companion.mav.statustext_encode(m.MAV_SEVERITY_INFO, b"waiting for engage"))
    await _until(gcs, lambda: gcs.of_type("STATUSTEXT"))
    assert any(t.text == "waiting for engage" for t in gcs.of_type("STATUSTEXT"))
    assert not gcs.of_type("COMMAND_LONG")  # not echoed back to its sender
