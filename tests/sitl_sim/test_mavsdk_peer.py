"""MAVSDK (an independent MAVLink implementation) flies the real-time SITL over UDP on loopback."""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
from collections.abc import AsyncIterator

import pytest

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from sitl_sim.autopilot import Px4Mode
from sitl_sim.realtime import RealtimeSitl

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _config(remote_port: int) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(
        {
            "mavlink_bind_port": 0,
            "mavlink_remote_port": remote_port,
            "camera_mode": "off",
            "wind_mean_m_s": 0.0,
            "scenario": "calm",
        }
    )
    return config_from_mapping(data)


@contextlib.asynccontextmanager
async def _running_sitl(cfg: Config) -> AsyncIterator[RealtimeSitl]:
    stop = asyncio.Event()
    async with RealtimeSitl(cfg) as sitl:
        task = asyncio.create_task(sitl.run(stop))
        try:
            yield sitl
        finally:
            stop.set()
            await task


async def _wait_for(predicate_coro, timeout_s: float, what: str):  # type: ignore[no-untyped-def]
    deadline = asyncio.get_running_loop().time() + timeout_s
    while True:
        value = await predicate_coro()
        if value:
            return value
        if asyncio.get_running_loop().time() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(0.1)


@pytest.mark.timeout(90)
async def test_mavsdk_arms_flies_offboard_and_sees_the_failsafe() -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.info import InfoAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw
    from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

    port = _free_udp_port()
    cfg = _config(port)
    async with _running_sitl(cfg) as sitl:
        mav = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        plugins: list = []  # type: ignore[type-arg]  # destroyed before the Mavsdk instance they live in
        try:
            await mav.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await mav.first_autopilot(timeout_s=15.0)
            assert system is not None, "MAVSDK did not discover the SITL autopilot within 15 s"
            info = InfoAsync(system)
            telemetry = TelemetryAsync(system)
            action = ActionAsync(system)
            offboard = OffboardAsync(system)
            plugins.extend([info, telemetry, action, offboard])

            async def version():  # type: ignore[no-untyped-def]
                with contextlib.suppress(Exception):
                    return await info.get_version()
                return None

            v = await _wait_for(version, 10.0, "AUTOPILOT_VERSION")
            assert (v.flight_sw_major, v.flight_sw_minor) == (1, 15)

            await action.arm()
            assert sitl.world.autopilot.armed
            await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -1.5, 0.0))
            await asyncio.sleep(0.3)  # let the 20 Hz stream start before asking for OFFBOARD
            await offboard.start()
            assert sitl.world.autopilot.mode == Px4Mode.OFFBOARD

            async def climbed():  # type: ignore[no-untyped-def]
                pv = await telemetry.position_velocity_ned()
                return pv.position.down_m < -2.0

            await _wait_for(climbed, 10.0, "the drone to climb above 2 m")
            await offboard.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, 0.0))

            async def moving_north():  # type: ignore[no-untyped-def]
                pv = await telemetry.position_velocity_ned()
                return pv.velocity.north_m_s > 0.8 and pv.position.north_m > 0.5

            await _wait_for(moving_north, 10.0, "north velocity > 0.8 m/s in LOCAL_POSITION_NED")

            # stop streaming: the plugin's 20 Hz sender dies with it
            t_stop = sitl.world.t_s
            offboard.destroy()

            async def failsafe():  # type: ignore[no-untyped-def]
                return sitl.world.autopilot.failsafe

            await _wait_for(failsafe, 5.0, "the offboard-loss failsafe")
            texts, _ = sitl.world.autopilot.statustexts_after(0)
            fs = [t for t in texts if t.text.startswith("Failsafe")]
            assert fs, "no STATUSTEXT announced the failsafe"
            delay_s = fs[0].t_s - t_stop
            assert 0.9 <= delay_s <= 1.5, (
                f"failsafe {delay_s:.2f} s after the last set point, COM_OF_LOSS_T 1.0 s"
            )

            async def hold_mode():  # type: ignore[no-untyped-def]
                return (await telemetry.flight_mode()) == FlightMode.HOLD

            await _wait_for(hold_mode, 5.0, "MAVSDK to report HOLD")
        finally:
            for plugin in plugins:
                plugin.destroy()
            plugins.clear()
            mav.destroy()


@pytest.mark.slow
@pytest.mark.timeout(90)
async def test_mavsdk_on_the_ground_station_link_reads_position_and_home_and_sets_params() -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    port = _free_udp_port()
    data = config_to_mapping(_config(9))  # the onboard link announces to the discard port
    data["sim"].update({"mavlink_gcs_bind_port": 0, "mavlink_gcs_remote_port": port, "start_alt_m": 3.0})
    cfg = config_from_mapping(data)
    async with _running_sitl(cfg) as sitl:
        mav = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        plugins: list = []  # type: ignore[type-arg]
        try:
            await mav.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await mav.first_autopilot(timeout_s=15.0)
            assert system is not None, "MAVSDK did not discover the SITL on its ground-station link"
            telemetry, param, action = TelemetryAsync(system), ParamAsync(system), ActionAsync(system)
            plugins.extend([telemetry, param, action])

            async def position():  # type: ignore[no-untyped-def]
                pos = await telemetry.position()
                return pos if math.isfinite(pos.latitude_deg) and pos.latitude_deg != 0.0 else None

            pos = await _wait_for(position, 10.0, "telemetry.position")
            c = cfg.sim
            assert pos.latitude_deg == pytest.approx(c.home_lat_deg, abs=1e-4)
            assert pos.longitude_deg == pytest.approx(c.home_lon_deg, abs=1e-4)
            assert pos.relative_altitude_m == pytest.approx(3.0, abs=0.5)

            async def home():  # type: ignore[no-untyped-def]
                h = await telemetry.home()
                return h if math.isfinite(h.latitude_deg) and h.latitude_deg != 0.0 else None

            h = await _wait_for(home, 10.0, "telemetry.home")
            assert (h.latitude_deg, h.longitude_deg) == pytest.approx(
                (c.home_lat_deg, c.home_lon_deg), abs=1e-6
            )
            assert h.absolute_altitude_m == pytest.approx(c.home_alt_amsl_m, abs=0.01)

            await param.set_param_float("MPC_XY_VEL_MAX", 8.5)
            assert await param.get_param_float("MPC_XY_VEL_MAX") == pytest.approx(8.5)
            await action.set_takeoff_altitude(6.5)
            assert await action.get_takeoff_altitude() == pytest.approx(6.5)
            assert sitl.params["MIS_TAKEOFF_ALT"] == pytest.approx(6.5)
            assert sitl.onboard.peer is None  # nobody on the onboard link: the GCS link stands alone
        finally:
            for plugin in plugins:
                plugin.destroy()
            plugins.clear()
            mav.destroy()
