"""The companion app against the real-time SITL in one event loop, over real loopback MAVLink.

Each test flies until the mission is tracking the pad in OFFBOARD, then makes something go wrong
on the SITL's side (or in the controller) and checks what the companion does about it.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
from collections.abc import AsyncIterator, Callable
from typing import Any

import pytest

from companion.app import AppReport, CompanionApp
from companion.config.model import Config
from companion.core.mission.records import MissionState
from companion.launch.simulate import SimOptions, sim_configs
from sitl_sim.autopilot import Px4Mode
from sitl_sim.realtime import RealtimeSitl

S = MissionState


@dataclasses.dataclass
class Flight:
    app: CompanionApp
    sitl: RealtimeSitl
    stop: asyncio.Event
    task: asyncio.Task[AppReport]
    sitl_stop: asyncio.Event
    sitl_task: asyncio.Task[None]

    async def until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        async with asyncio.timeout(timeout_s):
            while not predicate():
                if self.task.done():
                    raise AssertionError(f"app ended before {what}: {self.task.result()}")
                await asyncio.sleep(0.05)

    def state(self) -> MissionState:
        return self.app.state.mission.state

    def reasons(self) -> list[str]:
        return [t["reason"] for t in self.app.report().transitions]


def _offboard(f: Flight) -> bool:
    hb = f.app.link.telemetry.heartbeat
    return f.sitl.world.mode is Px4Mode.OFFBOARD and hb is not None and hb.offboard


async def _start(cfg: Config) -> Flight:
    sitl = RealtimeSitl(cfg)
    await sitl.start()
    sitl_stop = asyncio.Event()
    sitl_task = asyncio.create_task(sitl.run(sitl_stop))
    app = CompanionApp(cfg)
    stop = asyncio.Event()
    task = asyncio.create_task(app.run(stop))
    return Flight(app=app, sitl=sitl, stop=stop, task=task, sitl_stop=sitl_stop, sitl_task=sitl_task)


async def _finish(f: Flight) -> AppReport:
    f.stop.set()
    async with asyncio.timeout(10.0):
        report = await f.task
    f.sitl_stop.set()
    await f.sitl_task
    await f.sitl.close()
    return report


@pytest.fixture
async def flight() -> AsyncIterator[Flight]:
    base = Config()
    cfg, _ = sim_configs(base, SimOptions(scenario="calm", wind_m_s=1.0, seed=3, camera="pose"))
    f = await _start(dataclasses.replace(cfg, logs=dataclasses.replace(cfg.logs, enabled=False)))
    await f.until(lambda: f.state() in (S.ALIGN, S.GATHER) and _offboard(f), 20.0, "tracking in OFFBOARD")
    yield f
    await _finish(f)


@pytest.mark.slow
async def test_stop_request_asks_the_autopilot_to_hold_before_the_stream_ends(flight: Flight) -> None:
    flight.stop.set()
    async with asyncio.timeout(10.0):
        report = await flight.task
    assert flight.sitl.world.mode is Px4Mode.HOLD
    assert report.error is None
    assert not flight.app.streamer.active


@pytest.mark.slow
async def test_link_loss_stops_commanding_and_leaves_it_to_the_autopilot(flight: Flight) -> None:
    flight.sitl_stop.set()  # the autopilot goes silent
    await flight.sitl_task
    await flight.sitl.close()
    await flight.until(lambda: flight.state() is S.FAILSAFE, 5.0, "FAILSAFE")
    assert not flight.app.streamer.active
    assert "link lost" in flight.reasons()[-1]
    sent = flight.app.streamer.sent
    await asyncio.sleep(0.3)
    assert flight.app.streamer.sent == sent  # nothing is streamed any more


@pytest.mark.slow
async def test_a_controller_exception_holds_position(flight: Flight) -> None:
    class Exploding:
        """The real controller, except that its step raises (a solver bug, a numerical blow-up)."""

        def __init__(self, inner: Any) -> None:
            self._inner = inner

        def __getattr__(self, name: str) -> Any:
            return getattr(self._inner, name)

        def step(self, *args: Any, **kwargs: Any) -> Any:
            raise RuntimeError("solver exploded")

    setup = flight.app.setup
    flight.app.setup = dataclasses.replace(setup, controller=Exploding(setup.controller))
    await flight.until(lambda: flight.state() is S.HOLD, 5.0, "HOLD")
    assert "MPC failed" in flight.reasons()[-1]
    last = flight.app.streamer.last_sent
    await asyncio.sleep(0.4)  # the failed ticks produce no output: the streamer's stale fallback holds
    last = flight.app.streamer.last_sent
    assert last is not None
    vn, ve, vd = last.vel_ned_m_s
    assert vd == 0.0  # holding: no climb or descent; horizontally only the wind feed-forward
    assert math.hypot(vn, ve) < 1.0, last


@pytest.mark.slow
async def test_low_battery_hands_the_landing_to_the_autopilot(flight: Flight) -> None:
    world = flight.sitl.world
    world.consumed_mah = 0.9 * flight.app.cfg.sim.battery_capacity_mah  # 10 % left
    await flight.until(lambda: flight.state() is S.LAND_NOW, 5.0, "LAND_NOW")
    await flight.until(lambda: world.mode is Px4Mode.LAND, 5.0, "AUTO.LAND")
    assert not flight.app.streamer.active


@pytest.mark.slow
async def test_pad_occluded_while_tracking_goes_back_to_search(flight: Flight) -> None:
    world = flight.sitl.world
    original = world.delivered_frames
    world.delivered_frames = lambda *a, **k: []  # type: ignore[method-assign]  # the camera sees nothing
    try:
        await flight.until(lambda: flight.state() is S.SEARCH, 6.0, "SEARCH")
        assert "pad lost" in flight.reasons()[-1]
        assert flight.app.streamer.active  # still commanding: climbing to find the pad again
    finally:
        world.delivered_frames = original  # type: ignore[method-assign]
    await flight.until(lambda: flight.state() is S.ALIGN, 10.0, "ALIGN again")


def _pilot_config(*, airborne: bool) -> Config:
    """``zerotilt sim``'s loopback config, but with the vehicle defaults: the operator engages."""
    cfg, _ = sim_configs(Config(), SimOptions(scenario="calm", wind_m_s=1.0, seed=3, camera="pose"))
    sim = cfg.sim if airborne else dataclasses.replace(cfg.sim, start_alt_m=0.0)
    return dataclasses.replace(
        cfg,
        sim=sim,
        mission=dataclasses.replace(cfg.mission, auto_engage=False),
        logs=dataclasses.replace(cfg.logs, enabled=False),
    )


@pytest.mark.slow
async def test_with_the_defaults_a_landed_vehicle_gets_no_arm_and_no_setpoint() -> None:
    f = await _start(_pilot_config(airborne=False))
    await f.until(lambda: f.state() is S.STANDBY, 10.0, "STANDBY")
    await asyncio.sleep(3.0)
    report = await _finish(f)
    assert report.mission_state == "standby"
    assert report.setpoints_sent == 0
    assert report.holds_sent == 0
    assert f.app.requests.sent == []
    assert not f.sitl.world.autopilot.armed
    assert report.ground_station["statustexts_sent"] >= 2  # the transition and the engage reminder


@pytest.mark.slow
async def test_the_pilots_offboard_switch_engages_after_hold_setpoints_streamed() -> None:
    f = await _start(_pilot_config(airborne=True))
    try:
        await f.until(lambda: f.state() is S.STANDBY and f.app.streamer.sent > 20, 10.0, "holds streaming")
        assert f.app.requests.sent == []  # the companion asks for nothing itself
        assert f.sitl.world.mode is not Px4Mode.OFFBOARD
        world = f.sitl.world
        result = world.autopilot.set_mode(Px4Mode.OFFBOARD, world.t_s, world.drone)  # the pilot's switch
        assert result.name == "ACCEPTED", result  # PX4 takes OFFBOARD only with setpoints flowing
        await f.until(lambda: f.state() in (S.SEARCH, S.ALIGN), 5.0, "engaged")
        assert any("pilot's switch to OFFBOARD" in r for r in f.reasons())
    finally:
        await _finish(f)


class _GroundStation(asyncio.DatagramProtocol):
    """A raw MAVLink ground station (sysid 255, component 190) on its own UDP port."""

    def __init__(self, addr: tuple[str, int]) -> None:
        from pymavlink.dialects.v20 import common as mavlink2

        self.m = mavlink2
        self.mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser = mavlink2.MAVLink(None)
        self.received: list[Any] = []
        self.addr = addr
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.received.extend(self.parser.parse_buffer(data) or [])

    def send(self, msg: Any) -> None:
        assert self.transport is not None
        self.transport.sendto(bytes(msg.pack(self.mav)), self.addr)

    def of_type(self, kind: str) -> list[Any]:
        return [x for x in self.received if x.get_type() == kind]


@pytest.mark.slow
async def test_the_ground_stations_engage_command_is_acked_and_the_landing_is_told_to_it() -> None:
    cfg = _pilot_config(airborne=True)
    sim = dataclasses.replace(
        cfg.sim, mavlink_gcs_enabled=True, mavlink_gcs_bind_port=0, mavlink_gcs_remote_port=9
    )  # the ground station below speaks first and the SITL locks to it
    f = await _start(dataclasses.replace(cfg, sim=sim))
    try:
        assert f.sitl.gcs is not None
        gcs = _GroundStation(f.sitl.gcs.address)
        await asyncio.get_running_loop().create_datagram_endpoint(lambda: gcs, local_addr=("127.0.0.1", 0))
        m = gcs.m
        gcs.send(gcs.mav.heartbeat_encode(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 4))
        await f.until(lambda: f.state() is S.STANDBY and f.app.streamer.sent > 20, 10.0, "STANDBY")
        gcs.send(gcs.mav.command_long_encode(1, 191, 31010, 0, 1, 0, 0, 0, 0, 0, 0))
        await f.until(lambda: f.state() in (S.SEARCH, S.ALIGN) and _offboard(f), 5.0, "engaged in OFFBOARD")
        await f.until(lambda: bool(gcs.of_type("NAMED_VALUE_FLOAT")), 3.0, "values at the ground station")
        acks = [a for a in gcs.of_type("COMMAND_ACK") if a.command == 31010]
        assert [a.result for a in acks] == [m.MAV_RESULT_ACCEPTED]
        texts = [t.text for t in gcs.of_type("STATUSTEXT")]
        assert any(t.startswith("zerotilt search") for t in texts), texts
        assert any("engaged" in t for t in texts), texts
        names = {v.name for v in gcs.of_type("NAMED_VALUE_FLOAT")}
        assert {"zt_phase", "zt_conf", "zt_tilt"} <= names
        assert f.app.requests.sent[0].value == "offboard"  # asked only after the engage
    finally:
        await _finish(f)


@pytest.mark.slow
async def test_stopping_while_standing_by_leaves_the_pilots_mode_alone() -> None:
    f = await _start(_pilot_config(airborne=True))
    await f.until(lambda: f.state() is S.STANDBY and f.app.streamer.sent > 10, 10.0, "STANDBY holds")
    world = f.sitl.world
    switched = world.autopilot.set_mode(Px4Mode.POSCTL, world.t_s, world.drone)  # the pilot flies
    assert switched.name == "ACCEPTED"
    await f.until(lambda: world.mode is Px4Mode.POSCTL, 3.0, "POSCTL")
    report = await _finish(f)
    assert world.mode is Px4Mode.POSCTL  # no AUTO.LOITER forced on a vehicle the pilot flies
    assert f.app.requests.sent == []
    assert report.mission_state == "standby"
