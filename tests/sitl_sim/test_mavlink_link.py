"""The autopilot's MAVLink side, byte for byte without sockets: PX4 answers, and bad input never crashes."""

from __future__ import annotations

import math
import struct
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as m

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.io.mavlink import signing_timestamp
from sitl_sim.autopilot import Px4Mode
from sitl_sim.lockstep import LockstepSim


def make_sim(**sim: object) -> LockstepSim:
    data = config_to_mapping(Config())
    data["sim"].update({"wind_mean_m_s": 0.0, "camera_mode": "off", "scenario": "calm", **sim})
    return LockstepSim(config_from_mapping(data))


class Peer:
    """A minimal companion: encodes with its own pymavlink instance, decodes the replies."""

    def __init__(self) -> None:
        self.enc = m.MAVLink(None, srcSystem=1, srcComponent=191)
        self.dec = m.MAVLink(None, srcSystem=255, srcComponent=0)

    def pack(self, msg: m.MAVLink_message) -> bytes:
        data = bytes(msg.pack(self.enc))
        self.enc.seq = (self.enc.seq + 1) % 256
        return data

    def decode(self, packets: list[bytes]) -> list[m.MAVLink_message]:
        out: list[m.MAVLink_message] = []
        for p in packets:
            out.extend(self.dec.parse_buffer(p) or [])
        return out

    def command(self, sim: LockstepSim, cmd: int, *params: float, target: int = 1) -> list[m.MAVLink_message]:
        p = list(params) + [0.0] * (7 - len(params))
        msg = self.enc.command_long_encode(target, 1, cmd, 0, *p)
        return self.decode(sim.mavlink_exchange(self.pack(msg)))


def acks(msgs: list[m.MAVLink_message]) -> list[tuple[int, int]]:
    return [(x.command, x.result) for x in msgs if x.get_type() == "COMMAND_ACK"]


def velocity_setpoint(peer: Peer, vn: float, frame: int = m.MAV_FRAME_LOCAL_NED, target: int = 1) -> bytes:
    msg = peer.enc.set_position_target_local_ned_encode(
        0, target, 1, frame, 1479, 0, 0, 0, vn, 0.0, 0.0, 0, 0, 0, 0, 0.0
    )
    return peer.pack(msg)


def test_every_command_long_gets_an_ack_px4_style() -> None:
    sim, peer = make_sim(), Peer()
    assert acks(peer.command(sim, m.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)) == [(400, m.MAV_RESULT_ACCEPTED)]
    # OFFBOARD before any set point: refused
    res = acks(peer.command(sim, m.MAV_CMD_DO_SET_MODE, 1.0, 6.0, 0.0))
    assert res == [(176, m.MAV_RESULT_TEMPORARILY_REJECTED)]
    sim.mavlink_exchange(velocity_setpoint(peer, 0.0))
    res = acks(peer.command(sim, m.MAV_CMD_DO_SET_MODE, 1.0, 6.0, 0.0))
    assert res == [(176, m.MAV_RESULT_ACCEPTED)]
    assert sim.mode == Px4Mode.OFFBOARD
    assert acks(peer.command(sim, 31337)) == [(31337, m.MAV_RESULT_UNSUPPORTED)]
    out = peer.command(sim, m.MAV_CMD_REQUEST_MESSAGE, float(m.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    assert acks(out) == [(512, m.MAV_RESULT_ACCEPTED)]
    version = [x for x in out if x.get_type() == "AUTOPILOT_VERSION"]
    assert len(version) == 1
    assert version[0].flight_sw_version >> 24 == 1
    assert version[0].capabilities & m.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert acks(peer.command(sim, m.MAV_CMD_NAV_LAND)) == [(21, m.MAV_RESULT_ACCEPTED)]


def test_heartbeat_carries_px4_custom_mode_and_armed_flag() -> None:
    sim, peer = make_sim(), Peer()
    peer.command(sim, m.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    peer.command(sim, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 3.0)
    sim.step(1.0)
    hb = [x for x in peer.decode(sim.link.poll()) if x.get_type() == "HEARTBEAT"]
    sim.step(1.0)
    hb += [x for x in peer.decode(sim.link.poll()) if x.get_type() == "HEARTBEAT"]
    assert hb
    assert hb[-1].autopilot == m.MAV_AUTOPILOT_PX4
    assert hb[-1].base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb[-1].base_mode & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert (hb[-1].custom_mode >> 16) & 0xFF == 4
    assert hb[-1].custom_mode >> 24 in (
        2,
        3,
    )


def test_body_ned_velocity_is_rotated_by_yaw_only() -> None:
    sim, peer = make_sim(start_alt_m=10.0), Peer()
    sim.world.drone.yaw_rad = math.pi / 2  # facing east
    sim.mavlink_exchange(velocity_setpoint(peer, 2.0, frame=m.MAV_FRAME_BODY_NED))
    peer.command(sim, m.MAV_CMD_DO_SET_MODE, 1.0, 6.0, 0.0)
    for _ in range(60):
        sim.mavlink_exchange(velocity_setpoint(peer, 2.0, frame=m.MAV_FRAME_BODY_NED))
        sim.step(0.05)
    v = sim.uav_state().vel_ned_m_s
    assert abs(v[0]) < 0.2, v
    assert abs(v[1] - 2.0) < 0.2, v


def test_set_message_interval_changes_the_rate_and_timesync_is_answered() -> None:
    sim, peer = make_sim(), Peer()
    res = acks(peer.command(sim, m.MAV_CMD_SET_MESSAGE_INTERVAL, float(m.MAVLINK_MSG_ID_ATTITUDE), 50_000.0))
    assert res == [(511, m.MAV_RESULT_ACCEPTED)]
    res = acks(peer.command(sim, m.MAV_CMD_SET_MESSAGE_INTERVAL, float(m.MAVLINK_MSG_ID_ODOMETRY), -1.0))
    assert res == [(511, m.MAV_RESULT_ACCEPTED)]
    counts: dict[str, int] = {}
    for _ in range(200):  # 2 s
        sim.step(0.01)
        for x in peer.decode(sim.link.poll()):
            counts[x.get_type()] = counts.get(x.get_type(), 0) + 1
    assert counts["ATTITUDE"] in (39, 40, 41)  # 20 Hz
    assert counts["LOCAL_POSITION_NED"] in (59, 60, 61)  # 30 Hz default
    assert "ODOMETRY" not in counts  # disabled
    assert counts["EXTENDED_SYS_STATE"] in (10, 11)
    assert counts["DISTANCE_SENSOR"] in (20, 21)
    ts = peer.decode(sim.mavlink_exchange(peer.pack(peer.enc.timesync_encode(0, 123456789))))
    sync = [x for x in ts if x.get_type() == "TIMESYNC"]
    assert len(sync) == 1
    assert sync[0].ts1 == 123456789
    assert sync[0].tc1 == int(sim.t_s * 1e9)


def test_nan_params_wrong_target_and_bad_setpoints_are_refused_and_counted() -> None:
    sim, peer = make_sim(), Peer()
    assert acks(peer.command(sim, m.MAV_CMD_COMPONENT_ARM_DISARM, math.nan)) == [(400, m.MAV_RESULT_DENIED)]
    assert acks(peer.command(sim, m.MAV_CMD_DO_SET_MODE, 1.0, math.nan)) == [(176, m.MAV_RESULT_DENIED)]
    assert acks(peer.command(sim, m.MAV_CMD_SET_MESSAGE_INTERVAL, 30.0, math.inf)) == [
        (511, m.MAV_RESULT_DENIED)
    ]
    assert not sim.armed
    assert peer.command(sim, m.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=42) == []  # not for us: silent
    assert not sim.armed
    nan_sp = peer.enc.set_position_target_local_ned_encode(
        0, 1, 1, m.MAV_FRAME_LOCAL_NED, 1479, 0, 0, 0, math.nan, 0, 0, 0, 0, 0, 0, 0
    )
    sim.mavlink_exchange(peer.pack(nan_sp))
    sim.mavlink_exchange(velocity_setpoint(peer, 1.0, frame=m.MAV_FRAME_GLOBAL))
    c = sim.link.counters
    assert c.rx_nan_commands == 3
    assert c.rx_wrong_target == 1
    assert c.rx_rejected_setpoints == 2
    assert c.rx_setpoints == 0
    assert not sim.world.autopilot.setpoint_fresh(sim.t_s)


def test_truncated_and_corrupted_packets_are_counted_and_the_link_recovers() -> None:
    sim, peer = make_sim(), Peer()
    good = peer.pack(
        peer.enc.command_long_encode(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    )
    sim.mavlink_exchange(good[: len(good) // 2])  # truncated
    corrupt = bytearray(peer.pack(peer.enc.heartbeat_encode(18, 8, 0, 0, 4)))
    corrupt[-1] ^= 0xFF  # bad CRC
    sim.mavlink_exchange(bytes(corrupt))
    sim.mavlink_exchange(b"\xfd\xff\x00garbage" * 5)
    res = acks(peer.decode(sim.mavlink_exchange(good)))
    assert (400, m.MAV_RESULT_ACCEPTED) in res
    assert sim.armed
    assert sim.link.counters.rx_bad_packets >= 2


@settings(max_examples=150, deadline=None)
@given(data=st.binary(max_size=400))
def test_arbitrary_bytes_never_crash_the_link(data: bytes) -> None:
    sim = make_sim()
    sim.mavlink_exchange(data)
    sim.step(0.02)
    assert sim.link.poll() is not None


def test_parameters_are_listed_read_by_name_and_read_only() -> None:
    sim, peer = make_sim(com_of_loss_t_s=0.8), Peer()
    listed = peer.decode(sim.mavlink_exchange(peer.pack(peer.enc.param_request_list_encode(1, 1))))
    values = {x.param_id: x for x in listed if x.get_type() == "PARAM_VALUE"}
    assert len(values) == listed[0].param_count
    assert values["COM_OF_LOSS_T"].param_value == pytest.approx(0.8)
    assert values["MPC_TILTMAX_AIR"].param_value == pytest.approx(45.0, abs=0.1)  # PX4's unit: degrees
    one = peer.decode(
        sim.mavlink_exchange(peer.pack(peer.enc.param_request_read_encode(1, 1, b"MPC_LAND_SPEED", -1)))
    )
    assert [(x.param_id, round(x.param_value, 3)) for x in one] == [("MPC_LAND_SPEED", 0.7)]
    refused = peer.decode(
        sim.mavlink_exchange(
            peer.pack(peer.enc.param_set_encode(1, 1, b"COM_OF_LOSS_T", math.nan, m.MAV_PARAM_TYPE_REAL32))
        )
    )
    assert [round(x.param_value, 3) for x in refused] == [0.8]
    assert sim.link.counters.rx_param_sets_refused == 1


def _one(msgs: list[m.MAVLink_message], kind: str) -> m.MAVLink_message:
    """The first ``kind`` (the reply; streamed telemetry due at the same time follows it)."""
    found = [x for x in msgs if x.get_type() == kind]
    assert found, f"no {kind} in {[x.get_type() for x in msgs]}"
    return found[0]


def test_param_set_changes_echoes_and_keeps_the_value_and_takeoff_uses_mis_takeoff_alt() -> None:
    sim, peer = make_sim(), Peer()

    def param_set(name: bytes, value: float, ptype: int) -> m.MAVLink_message:
        msg = peer.enc.param_set_encode(1, 1, name, value, ptype)
        return _one(peer.decode(sim.mavlink_exchange(peer.pack(msg))), "PARAM_VALUE")

    echo = param_set(b"MIS_TAKEOFF_ALT", 7.5, m.MAV_PARAM_TYPE_REAL32)
    assert (echo.param_id, echo.param_value) == ("MIS_TAKEOFF_ALT", 7.5)
    read = peer.enc.param_request_read_encode(1, 1, b"MIS_TAKEOFF_ALT", -1)
    assert _one(peer.decode(sim.mavlink_exchange(peer.pack(read))), "PARAM_VALUE").param_value == 7.5
    as_float = struct.unpack("<f", struct.pack("<i", 2))[0]  # integers travel byte-wise
    echo = param_set(b"COM_OBL_RC_ACT", as_float, m.MAV_PARAM_TYPE_INT32)
    assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 2
    peer.command(sim, m.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    nan = math.nan
    assert acks(peer.command(sim, m.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, nan, nan, nan, nan)) == [(22, 0)]
    sim.run_for(12.0)
    assert -sim.world.drone.d_m == pytest.approx(7.5, abs=0.4)


def test_position_gps_and_home_come_from_the_configured_home() -> None:
    sim = make_sim(start_alt_m=4.0, home_lat_deg=-33.5, home_lon_deg=151.25, home_alt_amsl_m=12.0)
    peer = Peer()
    out = peer.command(sim, m.MAV_CMD_GET_HOME_POSITION)
    assert acks(out) == [(m.MAV_CMD_GET_HOME_POSITION, m.MAV_RESULT_ACCEPTED)]
    home = _one(out, "HOME_POSITION")
    assert (home.latitude, home.longitude, home.altitude) == (-335_000_000, 1_512_500_000, 12_000)
    for msg_id, kind in ((33, "GLOBAL_POSITION_INT"), (24, "GPS_RAW_INT"), (242, "HOME_POSITION")):
        _one(peer.command(sim, m.MAV_CMD_REQUEST_MESSAGE, float(msg_id)), kind)
    pos = _one(peer.command(sim, m.MAV_CMD_REQUEST_MESSAGE, 33.0), "GLOBAL_POSITION_INT")
    d = sim.world.drone
    assert pos.lat * 1e-7 == pytest.approx(-33.5 + math.degrees(d.n_m / 6_371_000.0), abs=1e-7)
    assert pos.relative_alt == pytest.approx(4000, abs=100)
    assert pos.alt == pytest.approx(16_000, abs=100)
    gps = _one(peer.command(sim, m.MAV_CMD_REQUEST_MESSAGE, 24.0), "GPS_RAW_INT")
    assert gps.fix_type == m.GPS_FIX_TYPE_3D_FIX


def test_mission_download_is_empty_and_an_empty_upload_or_clear_is_accepted() -> None:
    sim, peer = make_sim(), Peer()

    def exchange(msg: m.MAVLink_message) -> list[m.MAVLink_message]:
        return peer.decode(sim.mavlink_exchange(peer.pack(msg)))

    for mission_type in (m.MAV_MISSION_TYPE_MISSION, m.MAV_MISSION_TYPE_FENCE, m.MAV_MISSION_TYPE_RALLY):
        count = _one(exchange(peer.enc.mission_request_list_encode(1, 1, mission_type)), "MISSION_COUNT")
        assert (count.count, count.mission_type, count.target_system) == (0, mission_type, 1)
    assert _one(exchange(peer.enc.mission_clear_all_encode(1, 1)), "MISSION_ACK").type == 0
    assert _one(exchange(peer.enc.mission_count_encode(1, 1, 0)), "MISSION_ACK").type == 0
    refused = _one(exchange(peer.enc.mission_count_encode(1, 1, 3)), "MISSION_ACK")
    assert refused.type == m.MAV_MISSION_UNSUPPORTED


def test_return_to_launch_flies_home_at_rtl_altitude_and_lands() -> None:
    sim, peer = make_sim(start_alt_m=4.0, com_disarm_land_s=2.0), Peer()
    sim.world.drone.n_m, sim.world.drone.e_m = 25.0, -10.0  # 27 m from home, hovering at 4 m
    assert acks(peer.command(sim, m.MAV_CMD_NAV_RETURN_TO_LAUNCH)) == [(20, m.MAV_RESULT_ACCEPTED)]
    assert sim.mode == Px4Mode.RTL
    peak_m = 0.0
    for _ in range(120):
        sim.run_for(0.5)
        peak_m = max(peak_m, -sim.world.drone.d_m)
        if not sim.armed:
            break
    d = sim.world.drone
    assert peak_m >= 9.5, f"returned at {peak_m:.1f} m, RTL altitude 10 m"
    assert math.hypot(d.n_m, d.e_m) < 1.5
    assert not sim.armed  # landed and auto-disarmed
    main, sub = 4, 5
    assert acks(peer.command(sim, m.MAV_CMD_DO_SET_MODE, 1.0, main, sub)) == [(176, m.MAV_RESULT_DENIED)]


def test_position_setpoint_in_local_ned_is_flown_to() -> None:
    sim, peer = make_sim(start_alt_m=5.0), Peer()
    target = (3.0, -2.0, -6.0)

    def pos_sp() -> bytes:  # type_mask 3576: position only
        return peer.pack(
            peer.enc.set_position_target_local_ned_encode(
                0, 1, 1, m.MAV_FRAME_LOCAL_NED, 3576, *target, 0, 0, 0, 0, 0, 0, 0.0, 0.0
            )
        )

    sim.mavlink_exchange(pos_sp())
    assert acks(peer.command(sim, m.MAV_CMD_DO_SET_MODE, 1.0, 6.0, 0.0)) == [(176, m.MAV_RESULT_ACCEPTED)]
    for _ in range(200):
        sim.mavlink_exchange(pos_sp())
        sim.step(0.05)
    p = sim.uav_state().pos_ned_m
    assert math.dist(p, target) < 0.1, f"at {p}, asked for {target}"


_ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=32)


@settings(max_examples=60, deadline=None)
@given(
    command=st.sampled_from([400, 176, 22, 21, 511, 512, 510, 520, 0, 65535]),
    params=st.lists(_ANY_FLOAT, min_size=7, max_size=7),
    sp=st.lists(_ANY_FLOAT, min_size=11, max_size=11),
    mask=st.integers(0, 0xFFFF),
    frame=st.integers(0, 25),
)
def test_well_formed_messages_with_any_values_are_acked_and_keep_the_state_finite(
    command: int, params: list[float], sp: list[float], mask: int, frame: int
) -> None:
    sim, peer = make_sim(start_alt_m=10.0), Peer()
    out = peer.command(sim, command, *params)
    assert [a[0] for a in acks(out)] == [command]  # exactly one ACK, whatever the values
    msg = peer.enc.set_position_target_local_ned_encode(0, 1, 1, frame, mask, *sp)
    sim.mavlink_exchange(peer.pack(msg))
    peer.command(sim, m.MAV_CMD_DO_SET_MODE, 1.0, 6.0, 0.0)
    for _ in range(10):
        sim.mavlink_exchange(peer.pack(msg))
        sim.step(0.05)
    s = sim.uav_state()  # UavState refuses non-finite values: constructing it is the check
    assert math.hypot(*s.vel_ned_m_s[:2]) <= sim.cfg.sim.mpc_xy_vel_max_m_s + 0.5


def test_with_a_signing_key_only_correctly_signed_packets_are_obeyed() -> None:
    key = bytes(range(32))
    sim = make_sim(mavlink_signing_key_hex=key.hex())

    def signer(secret: bytes, timestamp: int) -> Peer:
        peer = Peer()
        for mav in (peer.enc, peer.dec):
            mav.signing.secret_key = secret
            mav.signing.link_id = 0
            mav.signing.timestamp = timestamp
        peer.enc.signing.sign_outgoing = True
        return peer

    assert peer_acks(Peer(), sim) == []  # unsigned
    assert peer_acks(signer(bytes(32), 1), sim) == []  # wrong key
    assert sim.link.counters.rx_bad_signature == 2
    assert not sim.armed
    good = signer(key, signing_timestamp(time.time()))  # a new stream must be within a minute of now
    assert peer_acks(good, sim) == [(400, m.MAV_RESULT_ACCEPTED)]  # the reply verifies with the key
    assert sim.armed
    assert good.dec.signing.goodsig_count >= 1


def peer_acks(peer: Peer, sim: LockstepSim) -> list[tuple[int, int]]:
    return acks(peer.command(sim, m.MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
