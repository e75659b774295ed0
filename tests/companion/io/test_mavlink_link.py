"""The MAVLink link against a small fake PX4 over loopback UDP (real sockets, pymavlink bytes)."""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from companion.config.sections.link import LinkConfig
from companion.core.records import PadPoseInCamera, VelocitySetpoint
from companion.io.clock import WallClock
from companion.io.errors import CommandRejectedError, CommandTimeoutError, LinkUrlError, SigningKeyError
from companion.io.mavlink_link import (
    MAV_CMD_ENGAGE,
    STATUSTEXT_CHUNK_BYTES,
    STATUSTEXT_MAX_CHUNKS,
    TYPE_MASK_VELOCITY_YAW_RATE,
    LandingTarget,
    MavlinkLink,
    landing_target_from_pad_pose,
    parse_signing_key,
    statustext_chunks,
)
from companion.io.telemetry import IncomingCommand, LandedState, Px4MainMode
from companion.io.transports import SerialUrl, UdpTransport, UdpUrl, make_transport, parse_link_url

KEY_HEX = "42" * 32


def _signing_now() -> int:
    return int((time.time() - 1420070400) * 1e5)  # MAVLink signing time: 10 us since 2015


class _Sink:
    def __init__(self) -> None:
        self.target: Any = None

    def write(self, data: bytes) -> None:
        if self.target is not None:
            self.target.sendto(data)


class FakeAutopilot(asyncio.DatagramProtocol):
    """A PX4 stand-in: answers COMMAND_LONG per ``ack_plan``, records what the companion sends."""

    def __init__(self, *, sysid: int = 1, compid: int = 1, signing_key: bytes | None = None) -> None:
        self.sink = _Sink()
        self.mav = mavlink2.MAVLink(self.sink, srcSystem=sysid, srcComponent=compid)
        self.parser = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if signing_key is not None:
            for m in (self.mav, self.parser):
                m.signing.secret_key = signing_key
                m.signing.sign_outgoing = True
                m.signing.timestamp = _signing_now()
        self.received: list[Any] = []
        self.commands: list[Any] = []
        # per command id: list of actions for successive COMMAND_LONGs: "drop", or a MAV_RESULT,
        # or ("progress", result) meaning IN_PROGRESS first, then result
        self.ack_plan: dict[int, list[Any]] = {}
        self.transport: asyncio.DatagramTransport | None = None
        self.changed = asyncio.Event()  # set on every datagram either side receives

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]
        self.sink.target = transport

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.changed.set()
        for msg in self.parser.parse_buffer(data) or []:
            self.received.append(msg)
            if msg.get_type() == "COMMAND_LONG":
                self.commands.append(msg)
                self._answer(msg)

    def _answer(self, cmd: Any) -> None:
        plan = self.ack_plan.get(cmd.command, [mavlink2.MAV_RESULT_ACCEPTED])
        action = plan.pop(0) if len(plan) > 1 else plan[0]
        if action == "drop":
            return
        if isinstance(action, tuple):
            self.mav.send(
                self.mav.command_ack_encode(cmd.command, mavlink2.MAV_RESULT_IN_PROGRESS, 50, 0, 0, 0)
            )
            action = action[1]
        self.mav.send(self.mav.command_ack_encode(cmd.command, action, 100, 0, 0, 0))

    def of_type(self, kind: str) -> list[Any]:
        return [m for m in self.received if m.get_type() == kind]

    def send_heartbeat(self, *, armed: bool = False, main_mode: int = Px4MainMode.POSCTL) -> None:
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
        )
        self.mav.send(
            self.mav.heartbeat_encode(
                mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base, main_mode << 16, 4
            )
        )


async def _settle(fake: FakeAutopilot, predicate: Any, timeout_s: float = 2.0) -> None:
    """Wait until ``predicate()`` holds after loopback deliveries, failing after timeout_s."""
    async with asyncio.timeout(timeout_s):
        while not predicate():
            fake.changed.clear()
            await fake.changed.wait()


@pytest.fixture
async def pair() -> Any:
    """A started link on udpin:127.0.0.1:<free> and a fake autopilot that has said hello (``hello``)."""
    links: list[MavlinkLink] = []
    fakes: list[FakeAutopilot] = []

    async def make(*, hello: bool = True, **cfg_kw: Any) -> tuple[MavlinkLink, FakeAutopilot]:
        fake_key = cfg_kw.pop("fake_key", None)
        cfg = dataclasses.replace(
            LinkConfig(), url="udpin:127.0.0.1:0", command_timeout_s=0.1, command_retries=2, **cfg_kw
        )
        transport = UdpTransport(UdpUrl(listen=True, host="127.0.0.1", port=0))
        link = MavlinkLink(cfg, transport, WallClock())
        await link.start()
        fake = FakeAutopilot(signing_key=fake_key)
        link.add_listener(lambda record: fake.changed.set())
        loop = asyncio.get_running_loop()
        await loop.create_datagram_endpoint(lambda: fake, remote_addr=transport.local_address)
        links.append(link)
        fakes.append(fake)
        if hello:  # the autopilot's HEARTBEAT locks the udpin link to its address
            fake.send_heartbeat()
            await link.wait_heartbeat(2.0)
        return link, fake

    yield make
    for link in links:
        link.close()
    for fake in fakes:
        if fake.transport is not None:
            fake.transport.close()


async def test_heartbeat_is_mavlink2_onboard_controller_component_191(pair: Any) -> None:
    link, fake = await pair()
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    task = asyncio.create_task(link.run_heartbeat())
    await _settle(fake, lambda: len(fake.of_type("HEARTBEAT")) >= 1)
    task.cancel()
    hb = fake.of_type("HEARTBEAT")[0]
    assert hb.type == mavlink2.MAV_TYPE_ONBOARD_CONTROLLER
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 191)
    assert hb.get_msgbuf()[0] == mavlink2.PROTOCOL_MARKER_V2


async def test_arm_waits_for_accepted_ack(pair: Any) -> None:
    link, fake = await pair()
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    ack = await link.arm()
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    (cmd,) = fake.commands
    assert (cmd.command, cmd.param1, cmd.target_system, cmd.target_component) == (400, 1.0, 1, 1)


async def test_lost_commands_are_resent_with_increasing_confirmation(pair: Any) -> None:
    link, fake = await pair()
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    fake.ack_plan[400] = ["drop", "drop", mavlink2.MAV_RESULT_ACCEPTED]
    await link.arm()
    assert [c.confirmation for c in fake.commands] == [0, 1, 2]


async def test_no_ack_at_all_times_out_after_the_retries(pair: Any) -> None:
    link, fake = await pair()
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    fake.ack_plan[400] = ["drop"]
    with pytest.raises(CommandTimeoutError, match="no COMMAND_ACK after 3 attempts") as info:
        await link.arm()
    assert info.value.command == 400
    assert len(fake.commands) == 3


async def test_denied_command_raises_with_the_result(pair: Any) -> None:
    link, fake = await pair()
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    fake.ack_plan[176] = [mavlink2.MAV_RESULT_DENIED]
    with pytest.raises(CommandRejectedError, match="DENIED") as info:
        await link.set_offboard()
    assert info.value.result == mavlink2.MAV_RESULT_DENIED
    assert len(fake.commands) == 1  # a rejection is final: no resend


async def test_in_progress_keeps_waiting_without_resending(pair: Any) -> None:
    link, fake = await pair()
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    fake.ack_plan[22] = [("progress", mavlink2.MAV_RESULT_ACCEPTED)]
    ack = await link.takeoff()
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert len(fake.commands) == 1


async def test_offboard_is_do_set_mode_custom_main_mode_6(pair: Any) -> None:
    link, fake = await pair()
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    await link.set_offboard()
    await link.hold()
    off, hold = fake.commands
    assert (off.command, off.param1, off.param2) == (176, 1.0, 6.0)
    assert (hold.command, hold.param1, hold.param2, hold.param3) == (176, 1.0, 4.0, 3.0)


async def test_setpoint_packet_is_velocity_and_yaw_rate_in_local_ned(pair: Any) -> None:
    link, fake = await pair()
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    link.send_velocity_setpoint(VelocitySetpoint(t_s=0.0, vel_ned_m_s=(1.0, -2.0, 0.5), yaw_rate_rad_s=0.1))
    await _settle(fake, lambda: fake.of_type("SET_POSITION_TARGET_LOCAL_NED"))
    (sp,) = fake.of_type("SET_POSITION_TARGET_LOCAL_NED")
    assert sp.coordinate_frame == mavlink2.MAV_FRAME_LOCAL_NED
    assert sp.type_mask == TYPE_MASK_VELOCITY_YAW_RATE == 1479
    assert (sp.vx, sp.vy, sp.vz) == pytest.approx((1.0, -2.0, 0.5))
    assert sp.yaw_rate == pytest.approx(0.1)


async def test_heartbeat_decodes_px4_mode_and_armed(pair: Any) -> None:
    link, fake = await pair(hello=False)
    fake.send_heartbeat(armed=True, main_mode=Px4MainMode.OFFBOARD)
    hb = await link.wait_heartbeat(2.0)
    assert hb.armed
    assert hb.offboard
    assert hb.px4_main_mode == 6
    assert link.heartbeat_age_s() < 1.0


async def test_telemetry_fills_the_uav_state_buffer(pair: Any) -> None:
    link, fake = await pair()
    for k in range(5):
        t_ms = 1000 + 10 * k
        fake.mav.send(fake.mav.local_position_ned_encode(t_ms, 1.0, 2.0, -3.0, 0.5, 0.0, 0.0))
        fake.mav.send(fake.mav.attitude_encode(t_ms + 5, 0.1, -0.05, 1.2, 0.0, 0.0, 0.3))
    fake.mav.send(fake.mav.extended_sys_state_encode(0, mavlink2.MAV_LANDED_STATE_IN_AIR))
    fake.mav.send(fake.mav.sys_status_encode(0, 0, 0, 0, 15800, 1200, 76, 0, 0, 0, 0, 0, 0))
    await _settle(fake, lambda: len(link.telemetry.samples()) == 5 and link.telemetry.battery is not None)
    samples = link.telemetry.samples()
    last = samples[-1]
    # the position was extrapolated 5 ms along vn = 0.5 m/s to the attitude's time
    assert last.pos_ned_m == pytest.approx((1.0 + 0.5 * 0.005, 2.0, -3.0))
    assert (last.roll_rad, last.pitch_rad, last.yaw_rad) == pytest.approx((0.1, -0.05, 1.2))
    assert last.yaw_rate_rad_s == pytest.approx(0.3)
    # boot time mapped into the companion clock: 10 ms apart in boot time, 10 ms apart here
    assert samples[1].t_s - samples[0].t_s == pytest.approx(0.010, abs=1e-6)
    now = WallClock().now_s()
    assert 0.0 <= now - link.telemetry.boot_to_local_s(1.045) < 1.0
    assert link.telemetry.landed_state is LandedState.IN_AIR
    battery = link.telemetry.battery
    assert battery is not None
    assert battery.remaining_frac == pytest.approx(0.76)
    assert battery.voltage_v == pytest.approx(15.8)


async def test_messages_from_other_systems_or_components_are_ignored_and_counted(pair: Any) -> None:
    link, fake = await pair()
    for sysid, compid in ((2, 1), (1, 100), (255, 190)):
        stranger = mavlink2.MAVLink(fake.sink, srcSystem=sysid, srcComponent=compid)
        stranger.send(stranger.heartbeat_encode(2, 12, 0, 0, 4))
    fake.mav.send(fake.mav.statustext_encode(6, b"ready"))
    await _settle(fake, lambda: link.telemetry.status_texts)
    hb = link.telemetry.heartbeat
    assert hb is not None
    assert hb.mav_type == mavlink2.MAV_TYPE_QUADROTOR  # still the autopilot's, not a stranger's
    assert link.stats.foreign_total == 3
    assert link.stats.foreign[(1, 100)] == 1


async def test_garbage_datagram_is_counted_and_the_next_packet_still_decodes(pair: Any) -> None:
    link, fake = await pair(hello=False)
    assert fake.transport is not None
    fake.transport.sendto(b"\xfd\xff" + bytes(range(40)))  # a v2 start claiming 255 bytes, then junk
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    assert link.stats.malformed >= 1


async def test_signed_link_accepts_signed_and_rejects_unsigned_and_wrong_key(pair: Any) -> None:
    link, fake = await pair(hello=False, signing_key_hex=KEY_HEX, fake_key=bytes.fromhex(KEY_HEX))
    other = mavlink2.MAVLink(fake.sink, srcSystem=1, srcComponent=1)  # unsigned
    other.send(other.heartbeat_encode(2, 12, 0, 0, 4))
    wrong = mavlink2.MAVLink(fake.sink, srcSystem=1, srcComponent=1)
    wrong.signing.secret_key = bytes(32)
    wrong.signing.sign_outgoing = True
    wrong.signing.timestamp = _signing_now() + 10**6
    wrong.send(wrong.heartbeat_encode(2, 12, 0, 0, 4))
    await asyncio.sleep(0.05)
    assert link.telemetry.heartbeat is None
    assert link.stats.bad_signature == 2
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    await link.arm()  # the fake verifies our signature: a bad one would never be answered
    assert fake.commands[0].get_signed()


async def test_odometry_body_velocity_is_rotated_into_ned(pair: Any) -> None:
    link, fake = await pair()
    yaw = math.pi / 2
    q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    nan9 = [math.nan] * 21
    fake.mav.send(
        fake.mav.odometry_encode(
            2_000_000,
            mavlink2.MAV_FRAME_LOCAL_NED,
            mavlink2.MAV_FRAME_BODY_FRD,
            1.0,
            2.0,
            -5.0,
            q,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.2,
            nan9,
            nan9,
            0,
            0,
            100,
        )
    )
    await _settle(fake, lambda: link.telemetry.latest_state() is not None)
    state = link.telemetry.latest_state()
    assert state is not None
    assert state.yaw_rad == pytest.approx(yaw)
    assert state.vel_ned_m_s == pytest.approx((0.0, 1.0, 0.0), abs=1e-9)  # forward = east at yaw 90 deg


async def test_nan_attitude_is_rejected_not_stored(pair: Any) -> None:
    link, fake = await pair()
    fake.mav.send(fake.mav.local_position_ned_encode(100, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0))
    fake.mav.send(fake.mav.attitude_encode(105, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0))
    fake.mav.send(fake.mav.attitude_encode(110, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    await _settle(fake, lambda: link.telemetry.latest_state() is not None)
    assert link.stats.rejected_values == 1
    assert len(link.telemetry.samples()) == 1


def test_link_urls_parse_and_bad_ones_name_the_problem() -> None:
    assert parse_link_url("udpin:0.0.0.0:14540") == UdpUrl(listen=True, host="0.0.0.0", port=14540)
    assert parse_link_url("udpout:10.0.0.2:14550") == UdpUrl(listen=False, host="10.0.0.2", port=14550)
    assert parse_link_url("serial:/dev/ttyACM0:921600") == SerialUrl(device="/dev/ttyACM0", baud=921600)
    for bad, why in (
        ("tcp:1.2.3.4:5", "unknown scheme"),
        ("udpin:1.2.3.4", "HOST:PORT"),
        ("udpout:1.2.3.4:0", "outside"),
        ("serial:/dev/ttyS0:12345", "baud 12345"),
        ("udpin:host:port", "'port' is not an integer"),
    ):
        with pytest.raises(LinkUrlError, match=why):
            parse_link_url(bad)


def test_signing_key_must_be_32_bytes_of_hex() -> None:
    assert parse_signing_key("") is None
    assert parse_signing_key(KEY_HEX) == bytes.fromhex(KEY_HEX)
    with pytest.raises(SigningKeyError, match="32 bytes"):
        parse_signing_key("abcd")
    with pytest.raises(SigningKeyError, match="not hex"):
        parse_signing_key("zz" * 32)


# -- the ground station's side: STATUSTEXT, NAMED_VALUE_FLOAT, LANDING_TARGET, commands to us ------


def _reassemble(packets: list[Any]) -> str:
    return b"".join(bytes(p.text, "utf-8") if isinstance(p.text, str) else p.text for p in packets).decode()


def test_statustext_chunks_follow_the_mavlink2_rules() -> None:
    assert statustext_chunks("landing") == [b"landing"]
    assert statustext_chunks("x" * 50) == [b"x" * 50]  # fits one field: id 0, no NUL needed
    three = statustext_chunks("y" * 120)
    assert [len(c) for c in three] == [50, 50, 20]
    exact = statustext_chunks("z" * 100)
    assert [len(c) for c in exact] == [50, 50, 0]  # the empty chunk carries the terminating NUL
    assert statustext_chunks("a\x00b") == [b"ab"]


def test_statustext_chunks_never_split_a_character_and_cut_overlong_text() -> None:
    text = "é" * 60  # 120 bytes of two-byte characters
    chunks = statustext_chunks(text)
    assert all(len(c) <= STATUSTEXT_CHUNK_BYTES for c in chunks)
    assert [c.decode("utf-8") for c in chunks]  # every chunk decodes on its own
    assert b"".join(chunks).decode() == text
    long = statustext_chunks("w" * 1000)
    assert len(long) == STATUSTEXT_MAX_CHUNKS
    assert long[-1].endswith(b"...")
    assert len(long[-1]) < STATUSTEXT_CHUNK_BYTES


async def test_long_statustext_goes_out_in_chunks_with_one_id(pair: Any) -> None:
    link, fake = await pair()
    text = "abort: deck confidence 0.41 below 0.60 for 3.0 s while over the pad at 1.1 m"
    assert link.send_statustext(mavlink2.MAV_SEVERITY_WARNING, text) == 2
    assert link.send_statustext(mavlink2.MAV_SEVERITY_INFO, "waiting for engage") == 1
    await _settle(fake, lambda: len(fake.of_type("STATUSTEXT")) == 3)
    first, second, short = fake.of_type("STATUSTEXT")
    assert first.id == second.id != 0
    assert (first.chunk_seq, second.chunk_seq) == (0, 1)
    assert first.severity == mavlink2.MAV_SEVERITY_WARNING
    assert _reassemble([first, second]) == text
    assert (short.id, short.text, short.severity) == (0, "waiting for engage", mavlink2.MAV_SEVERITY_INFO)
    with pytest.raises(ValueError, match="severity 8"):
        link.send_statustext(8, "no such severity")


async def test_named_value_float_is_sent_and_nan_is_not(pair: Any) -> None:
    link, fake = await pair()
    assert link.send_named_value_float("deck_tilt", 0.125)
    assert not link.send_named_value_float("confidence", math.nan)
    assert link.stats.not_sent == 1
    await _settle(fake, lambda: fake.of_type("NAMED_VALUE_FLOAT"))
    (nv,) = fake.of_type("NAMED_VALUE_FLOAT")
    assert (nv.name, nv.value) == ("deck_tilt", pytest.approx(0.125))
    with pytest.raises(ValueError, match=r"1\.\.10 ASCII"):
        link.send_named_value_float("predicted_tilt", 1.0)


def test_landing_target_from_a_pad_pose_has_the_image_angles() -> None:
    pose = PadPoseInCamera(
        t_s=3.0, t_cam_pad_m=(0.5, -0.25, 2.0), rvec_cam_pad=(0.0, 0.0, 0.0), n_tags=2, reproj_err_px=0.3
    )
    target = landing_target_from_pad_pose(pose, pos_ned_m=(4.0, 5.0, -0.2), pad_size_m=0.6)
    assert target.angle_x_rad == pytest.approx(math.atan2(0.5, 2.0))
    assert target.angle_y_rad == pytest.approx(math.atan2(-0.25, 2.0))
    assert target.distance_m == pytest.approx(math.sqrt(0.25 + 0.0625 + 4.0))
    assert target.size_x_rad == pytest.approx(2.0 * math.atan(0.3 / target.distance_m))
    behind = dataclasses.replace(pose, t_cam_pad_m=(0.0, 0.0, -1.0))
    with pytest.raises(ValueError, match="not in front"):
        landing_target_from_pad_pose(behind)


async def test_landing_target_is_local_ned_position_valid_in_autopilot_boot_time(pair: Any) -> None:
    link, fake = await pair()
    fake.mav.send(fake.mav.attitude_encode(250_000, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # boot time 250 s
    await _settle(fake, lambda: link.telemetry.clock_offset.offset_s is not None)
    t_capture_s = WallClock().now_s() - 0.040
    target = LandingTarget(
        t_s=t_capture_s, angle_x_rad=0.1, angle_y_rad=-0.2, distance_m=3.0, pos_ned_m=(1.0, 2.0, -0.3)
    )
    assert link.send_landing_target(target)
    assert not link.send_landing_target(dataclasses.replace(target, distance_m=math.inf))
    await _settle(fake, lambda: fake.of_type("LANDING_TARGET"))
    (lt,) = fake.of_type("LANDING_TARGET")
    assert lt.frame == mavlink2.MAV_FRAME_LOCAL_NED
    assert lt.position_valid == 1
    assert lt.type == mavlink2.LANDING_TARGET_TYPE_VISION_FIDUCIAL
    assert (lt.x, lt.y, lt.z) == pytest.approx((1.0, 2.0, -0.3))
    assert (lt.angle_x, lt.angle_y, lt.distance) == pytest.approx((0.1, -0.2, 3.0))
    # 40 ms before "now", in the autopilot's boot time (within the loopback latency)
    assert 249.9 < lt.time_usec * 1e-6 < 250.0


def _gcs(fake: FakeAutopilot) -> Any:
    return mavlink2.MAVLink(fake.sink, srcSystem=255, srcComponent=190)


async def test_a_ground_station_command_to_us_is_streamed_and_acked_to_its_sender(pair: Any) -> None:
    link, fake = await pair()
    gcs = _gcs(fake)
    with link.commands() as stream:
        gcs.send(gcs.command_long_encode(1, 191, MAV_CMD_ENGAGE, 0, 1.0, 0, 0, 0, 0, 0, 0))
        async with asyncio.timeout(2.0):
            cmd = await anext(stream)
        assert (cmd.src_system, cmd.src_component, cmd.command) == (255, 190, MAV_CMD_ENGAGE)
        assert MAV_CMD_ENGAGE == mavlink2.MAV_CMD_USER_1
        assert cmd.params[0] == 1.0
        link.answer_command(cmd, mavlink2.MAV_RESULT_ACCEPTED)
        await _settle(fake, lambda: fake.of_type("COMMAND_ACK"))
    (ack,) = fake.of_type("COMMAND_ACK")
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (31010, 0, 255, 190)
    assert link.stats.commands_rx == 1


async def test_commands_without_a_consumer_are_unsupported_and_others_are_not_ours(pair: Any) -> None:
    link, fake = await pair()
    gcs = _gcs(fake)
    gcs.send(gcs.command_long_encode(1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0))  # for the autopilot
    gcs.send(gcs.command_long_encode(0, 0, 400, 0, 1.0, 0, 0, 0, 0, 0, 0))  # broadcast
    gcs.send(gcs.command_long_encode(1, 191, MAV_CMD_ENGAGE, 0, 1.0, 0, 0, 0, 0, 0, 0))
    await _settle(fake, lambda: fake.of_type("COMMAND_ACK"))
    (ack,) = fake.of_type("COMMAND_ACK")
    assert (ack.command, ack.result) == (MAV_CMD_ENGAGE, mavlink2.MAV_RESULT_UNSUPPORTED)
    assert link.stats.commands_not_for_us == 2
    with pytest.raises(ValueError, match="not a MAV_RESULT"):
        link.answer_command(
            IncomingCommand(
                t_s=0.0, src_system=255, src_component=190, command=1, params=(0.0,) * 7, confirmation=0
            ),
            99,
        )


async def test_an_unsigned_command_on_a_signed_link_is_not_streamed(pair: Any) -> None:
    link, fake = await pair(signing_key_hex=KEY_HEX, fake_key=bytes.fromhex(KEY_HEX))
    with link.commands() as stream:
        gcs = _gcs(fake)  # unsigned
        gcs.send(gcs.command_long_encode(1, 191, MAV_CMD_ENGAGE, 0, 1.0, 0, 0, 0, 0, 0, 0))
        signed = mavlink2.MAVLink(fake.sink, srcSystem=255, srcComponent=190)
        signed.signing.secret_key = bytes.fromhex(KEY_HEX)
        signed.signing.sign_outgoing = True
        signed.signing.timestamp = _signing_now()
        signed.send(signed.command_long_encode(1, 191, MAV_CMD_ENGAGE, 0, 0.0, 0, 0, 0, 0, 0, 0))
        async with asyncio.timeout(2.0):
            cmd = await anext(stream)
    assert cmd.params[0] == 0.0  # the signed one, not the unsigned one sent before it
    assert link.stats.bad_signature == 1


# -- peer locking -------------------------------------------------------------------------------


async def _stray(link: MavlinkLink) -> FakeAutopilot:
    """Another sender on its own port, speaking as the autopilot (sysid 1, compid 1)."""
    stray = FakeAutopilot()
    transport = link.transport
    assert isinstance(transport, UdpTransport)
    address = transport.local_address
    await asyncio.get_running_loop().create_datagram_endpoint(lambda: stray, remote_addr=address)
    return stray


async def test_udpin_link_locks_to_the_autopilot_and_never_follows_a_stray(pair: Any) -> None:
    link, fake = await pair()
    stray = await _stray(link)
    stray.send_heartbeat(main_mode=Px4MainMode.AUTO)  # "AUTO" would end a mission
    stray.mav.send(stray.mav.statustext_encode(2, b"spoofed"))
    for k in range(5):
        link.send_velocity_setpoint(VelocitySetpoint(t_s=0.0, vel_ned_m_s=(k, 0.0, 0.0), yaw_rate_rad_s=0.0))
    await _settle(fake, lambda: len(fake.of_type("SET_POSITION_TARGET_LOCAL_NED")) == 5)
    await _settle(fake, lambda: link.report()["strays"] >= 2)
    assert stray.received == []  # not one setpoint diverted
    hb = link.telemetry.heartbeat
    assert hb is not None
    assert hb.px4_main_mode == Px4MainMode.POSCTL
    assert not link.telemetry.status_texts
    if stray.transport is not None:
        stray.transport.close()


async def test_before_the_lock_only_the_expected_heartbeat_counts(pair: Any) -> None:
    link, fake = await pair(hello=False)
    stray = await _stray(link)
    other = mavlink2.MAVLink(stray.sink, srcSystem=2, srcComponent=1)  # not our autopilot's ids
    other.send(other.heartbeat_encode(2, 12, 0, 0, 4))
    other.send(other.statustext_encode(2, b"hello"))
    await asyncio.sleep(0.2)  # loopback delivery; nothing the link does is visible to wait on
    assert link.stats.before_lock == 2
    assert link.telemetry.heartbeat is None
    fake.send_heartbeat()
    await link.wait_heartbeat(2.0)
    link.send_heartbeat()
    await _settle(fake, lambda: fake.of_type("HEARTBEAT"))
    assert stray.received == []
    if stray.transport is not None:
        stray.transport.close()


async def test_a_configured_udp_peer_is_the_only_sender_heard() -> None:
    fake = FakeAutopilot()
    loop = asyncio.get_running_loop()
    await loop.create_datagram_endpoint(lambda: fake, local_addr=("127.0.0.1", 0))
    assert fake.transport is not None
    fake_port = fake.transport.get_extra_info("sockname")[1]
    transport = make_transport("udpin:127.0.0.1:0", udp_peer=f"127.0.0.1:{fake_port}")
    link = MavlinkLink(LinkConfig(), transport, WallClock())
    await link.start()
    stray = await _stray(link)
    stray.send_heartbeat()  # the right ids from the wrong address
    link.send_heartbeat()  # goes to the configured peer before it has spoken
    await _settle(fake, lambda: fake.of_type("HEARTBEAT"))
    assert link.telemetry.heartbeat is None
    assert link.report()["strays"] >= 1
    with pytest.raises(LinkUrlError, match="numeric HOST:PORT"):
        make_transport("udpin:127.0.0.1:0", udp_peer="localhost:14580")
    link.close()
    for t in (fake.transport, stray.transport):
        if t is not None:
            t.close()
