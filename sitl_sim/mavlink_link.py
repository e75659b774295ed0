"""The autopilot's side of MAVLink 2, PX4-style: decode what the companion sends, answer it, and
produce telemetry at the configured rates. Pure with respect to I/O: bytes in, packets out, time read
from the world. The real-time driver puts these packets on UDP; tests call it directly.

Encoding, decoding and signing are the shared :mod:`companion.io.mavlink` (the companion uses the
same). With a signing key the link signs what it sends and, like PX4, accepts unsigned only
HEARTBEAT, RADIO_STATUS, ADSB_VEHICLE and COLLISION; bad signatures and replays are dropped.

Robustness: malformed or truncated packets, bad CRCs, MAVLink 1 frames, messages for another system
or component, commands with NaN parameters and unsupported set points are counted in
:class:`LinkCounters` and ignored or NACKed; nothing here raises on input.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from companion.io.errors import SigningKeyError
from companion.io.mavlink import PX4_UNSIGNED_ALLOWED, MavlinkCodec, SigningKey, parse_signing_key
from sitl_sim.autopilot import CommandResult, Px4Mode, custom_mode_of, mode_from_custom
from sitl_sim.errors import SitlConfigError
from sitl_sim.world import SitlWorld

__all__ = ["STREAM_MESSAGES", "LinkCounters", "Px4MavlinkLink"]

_MAV = mavlink2
_FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255  # reports 1.15.0 official, as PX4 packs it
_CAPABILITIES = (
    _MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | _MAV.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | _MAV.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | _MAV.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
)
_IGNORE_POS = 0b111
_IGNORE_VEL = 0b111 << 3
_IGNORE_ACC = 0b111 << 6
_IGNORE_YAW = 1 << 10
_IGNORE_YAW_RATE = 1 << 11

# message id -> (name, config attribute of its default rate)
STREAM_MESSAGES: dict[int, tuple[str, str]] = {
    _MAV.MAVLINK_MSG_ID_HEARTBEAT: ("HEARTBEAT", "rate_heartbeat_hz"),
    _MAV.MAVLINK_MSG_ID_ATTITUDE: ("ATTITUDE", "rate_attitude_hz"),
    _MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED: ("LOCAL_POSITION_NED", "rate_local_position_ned_hz"),
    _MAV.MAVLINK_MSG_ID_ODOMETRY: ("ODOMETRY", "rate_odometry_hz"),
    _MAV.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: ("EXTENDED_SYS_STATE", "rate_extended_sys_state_hz"),
    _MAV.MAVLINK_MSG_ID_DISTANCE_SENSOR: ("DISTANCE_SENSOR", "rate_distance_sensor_hz"),
    _MAV.MAVLINK_MSG_ID_SYS_STATUS: ("SYS_STATUS", "rate_sys_status_hz"),
    _MAV.MAVLINK_MSG_ID_BATTERY_STATUS: ("BATTERY_STATUS", "rate_battery_status_hz"),
    _MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: ("GLOBAL_POSITION_INT", "rate_global_position_int_hz"),
    _MAV.MAVLINK_MSG_ID_GPS_RAW_INT: ("GPS_RAW_INT", "rate_gps_raw_int_hz"),
    _MAV.MAVLINK_MSG_ID_HOME_POSITION: ("HOME_POSITION", "rate_home_position_hz"),
    _MAV.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS: (
        "GIMBAL_DEVICE_ATTITUDE_STATUS",
        "rate_gimbal_device_attitude_status_hz",
    ),
}
# a gimbal PX4 drives itself (not a MAVLink component): gimbal_device_id 1; roll and pitch held
# level, the heading following the vehicle's
_GIMBAL_DEVICE_ID = 1
_GIMBAL_FLAGS = (
    _MAV.GIMBAL_DEVICE_FLAGS_ROLL_LOCK
    | _MAV.GIMBAL_DEVICE_FLAGS_PITCH_LOCK
    | _MAV.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
)
_EARTH_RADIUS_M = 6_371_000.0
# commands answered with a message after their ACK: the message id (REQUEST_MESSAGE: its param1)
_REQUESTS = {
    _MAV.MAV_CMD_REQUEST_MESSAGE: -1,
    _MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    _MAV.MAV_CMD_GET_HOME_POSITION: _MAV.MAVLINK_MSG_ID_HOME_POSITION,
}


@dataclass(slots=True)
class LinkCounters:
    """What the link saw; every rejection is counted under one reason."""

    rx_messages: int = 0
    rx_bad_packets: int = 0
    rx_bad_signature: int = 0
    rx_wrong_target: int = 0
    rx_nan_commands: int = 0
    rx_unsupported_commands: int = 0
    rx_setpoints: int = 0
    rx_rejected_setpoints: int = 0
    rx_param_sets_refused: int = 0
    rx_before_lock: int = 0  # messages from an endpoint before its peer's HEARTBEAT
    rx_foreign_source: int = 0  # messages from another system than the locked peer's
    tx_messages: int = 0


class _Sink:
    """File-like byte collector for pymavlink's encoder."""

    def __init__(self) -> None:
        self.packets: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.packets.append(bytes(data))


def _signing_key(key_hex: str) -> SigningKey | None:
    """The configured signing key (``[sim] mavlink_signing_key_hex``), or None; a config error otherwise."""
    try:
        secret = parse_signing_key(key_hex)
    except SigningKeyError as err:
        raise SitlConfigError(f"sim.mavlink_signing_key_hex: {err}") from err
    return None if secret is None else SigningKey(secret=secret)


def _quaternion(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the Z-Y-X rotation Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Px4MavlinkLink:
    """MAVLink 2 endpoint of the simulated autopilot over one :class:`SitlWorld` (one PX4 MAVLink
    instance; the real-time driver runs one per UDP port).

    With ``lock_peer`` the endpoint acts on nothing until a HEARTBEAT (signed, when signing is on)
    names its peer system; from then on only that system's messages are used (others counted in
    ``rx_foreign_source``), as the transport under it hears only that peer's address. Every
    received message not addressed to this autopilot alone is also kept, byte for byte, in
    :attr:`forward` for the driver to pass to the other instances (PX4's MAVLink forwarding).
    """

    def __init__(
        self,
        world: SitlWorld,
        *,
        lock_peer: bool = False,
        signing_link_id: int = 0,
        params: dict[str, float] | None = None,
    ) -> None:
        self.world = world
        self.params: dict[str, float] = {} if params is None else params  # PARAM_SET values, shared
        self.lock_peer = lock_peer
        self.peer_system: int | None = None
        self.forward: list[bytes] = []
        c = world.cfg.sim
        self.system_id = c.system_id
        self.component_id = c.component_id
        self._sink = _Sink()
        self._codec = MavlinkCodec(
            system_id=self.system_id,
            component_id=self.component_id,
            write=self._sink.write,
            signing_key=_signing_key(c.mavlink_signing_key_hex),
            signing_link_id=signing_link_id,
            unsigned_allowed=PX4_UNSIGNED_ALLOWED,
        )
        self._tx = self._codec.mav
        self.counters = LinkCounters()
        self.interval_s: dict[int, float] = {}
        self._next_due_s: dict[int, float] = {}
        gimballed = c.gimbal_mode == "stabilised"
        self._gimbal_rng = np.random.default_rng([c.seed, 0x61B5])  # its own stream: nothing else moves
        for msg_id, (_, attr) in STREAM_MESSAGES.items():
            if msg_id == _MAV.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS and not gimballed:
                continue  # no gimbal: the stream does not exist (and cannot be asked for)
            rate = float(getattr(c, attr))
            self.interval_s[msg_id] = 1.0 / rate if rate > 0.0 else math.inf
            self._next_due_s[msg_id] = world.t_s if rate > 0.0 else math.inf
        self._text_cursor = 0
        self._builders: dict[int, Callable[[], mavlink2.MAVLink_message]] = {
            _MAV.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            _MAV.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            _MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._local_position,
            _MAV.MAVLINK_MSG_ID_ODOMETRY: self._odometry,
            _MAV.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            _MAV.MAVLINK_MSG_ID_DISTANCE_SENSOR: self._distance_sensor,
            _MAV.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            _MAV.MAVLINK_MSG_ID_BATTERY_STATUS: self._battery_status,
            _MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
            _MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position_int,
            _MAV.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw_int,
            _MAV.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
        }
        if gimballed:
            gimbal_id = _MAV.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS
            self._builders[gimbal_id] = self._gimbal_device_attitude_status

    # ------------------------------------------------------------------ output
    def _send(self, msg: mavlink2.MAVLink_message) -> None:
        self._codec.send(msg)
        self.counters.tx_messages += 1

    def _take(self) -> list[bytes]:
        out, self._sink.packets = self._sink.packets, []
        return out

    def poll(self) -> list[bytes]:
        """Telemetry and STATUSTEXTs due at the world's current time (at most one of each stream)."""
        t = self.world.t_s
        for msg_id, due in self._next_due_s.items():
            if due <= t + 1e-9:
                interval = self.interval_s[msg_id]
                self._send(self._builders[msg_id]())
                nxt = due + interval
                self._next_due_s[msg_id] = nxt if nxt > t - interval else t + interval
        texts, self._text_cursor = self.world.autopilot.statustexts_after(self._text_cursor)
        for text in texts:
            self._send(self._tx.statustext_encode(text.severity, text.text.encode()[:50]))
        return self._take()

    # ------------------------------------------------------------------ input
    def receive(self, data: bytes) -> list[bytes]:
        """Decode one datagram (any number of packets, or garbage) and return the immediate replies.

        Each datagram is parsed on its own, as UDP delivers whole datagrams: a truncated packet at its
        end is counted as bad and cannot swallow the next datagram's packets.
        """
        before = (self._codec.malformed, self._codec.bad_signature)
        msgs = self._codec.decode(data, end_of_packet=True)
        self.counters.rx_bad_packets += self._codec.malformed - before[0]
        self.counters.rx_bad_signature += self._codec.bad_signature - before[1]
        if self.lock_peer and self.peer_system is None:
            hello = next((m for m in msgs if m.get_type() == "HEARTBEAT" and self._trusted(m)), None)
            if hello is None:
                self.counters.rx_before_lock += len(msgs)
                return self._take()
            self.peer_system = int(hello.get_srcSystem())
        for msg in msgs:
            if self.peer_system is not None and msg.get_srcSystem() != self.peer_system:
                self.counters.rx_foreign_source += 1
                continue
            if not self._only_for_me(msg):
                self.forward.append(self._codec.forward(msg))
            self._dispatch(msg)
        return self._take()

    def take_forward(self) -> list[bytes]:
        """The received frames for the other instances since the last call."""
        out, self.forward = self.forward, []
        return out

    def _trusted(self, msg: mavlink2.MAVLink_message) -> bool:
        """A message that may name the peer: signed when signing is on (an allowed unsigned
        HEARTBEAT is heard, but it does not get to choose who commands the vehicle)."""
        return self._codec.signing is None or bool(msg.get_signed())

    def _only_for_me(self, msg: mavlink2.MAVLink_message) -> bool:
        target = getattr(msg, "target_system", None)
        comp = getattr(msg, "target_component", None)
        return target == self.system_id and comp == self.component_id

    def _for_me(self, target_system: int, target_component: int) -> bool:
        ok = target_system in (0, self.system_id) and target_component in (0, self.component_id)
        if not ok:
            self.counters.rx_wrong_target += 1
        return ok

    def _dispatch(self, msg: mavlink2.MAVLink_message) -> None:  # noqa: PLR0912  (one branch per message)
        kind = msg.get_type()
        self.counters.rx_messages += 1
        if kind == "COMMAND_LONG":
            if self._for_me(msg.target_system, msg.target_component):
                params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
                self._command(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent())
        elif kind == "COMMAND_INT":
            if self._for_me(msg.target_system, msg.target_component):
                params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
                self._command(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent())
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            if self._for_me(msg.target_system, msg.target_component):
                self._setpoint(msg)
        elif kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            if self._for_me(msg.target_system, msg.target_component):
                self._param_request(kind, msg)
        elif kind in ("MISSION_REQUEST_LIST", "MISSION_COUNT", "MISSION_CLEAR_ALL"):
            if self._for_me(msg.target_system, msg.target_component):
                self._mission(kind, msg)
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:
                now_ns = int(self.world.t_s * 1e9)
                self._send(self._tx.timesync_encode(now_ns, msg.ts1))
        elif kind == "SET_MODE":
            if msg.target_system == self.system_id:
                main, sub = (msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF
                mode = mode_from_custom(main, sub)
                if mode is not None:
                    self.world.autopilot.set_mode(mode, self.world.t_s, self.world.drone)
            else:
                self.counters.rx_wrong_target += 1

    # ------------------------------------------------------------------ missions (none)
    def _mission(self, kind: str, msg: mavlink2.MAVLink_message) -> None:
        """The mission protocol of an autopilot with no mission: every list is empty; an upload
        of nothing or a clear is accepted, any other upload refused."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = int(getattr(msg, "mission_type", 0))
        if kind == "MISSION_REQUEST_LIST":
            self._send(self._tx.mission_count_encode(*src, 0, mission_type))
            return
        ok = kind == "MISSION_CLEAR_ALL" or int(msg.count) == 0
        result = _MAV.MAV_MISSION_ACCEPTED if ok else _MAV.MAV_MISSION_UNSUPPORTED
        self._send(self._tx.mission_ack_encode(*src, result, mission_type))

    # ------------------------------------------------------------------ parameters
    def _param_table(self) -> list[tuple[str, float, int]]:
        """(PX4 name, value in PX4's unit, MAV_PARAM_TYPE) of the parameters the SITL reports, with
        this session's PARAM_SET values. Of those only MIS_TAKEOFF_ALT changes the simulation."""
        c = self.world.cfg.sim
        real, int32 = _MAV.MAV_PARAM_TYPE_REAL32, _MAV.MAV_PARAM_TYPE_INT32
        table = [
            ("COM_OF_LOSS_T", c.com_of_loss_t_s, real),
            ("COM_OBL_RC_ACT", 5.0 if c.com_obl_rc_act == "hold" else 4.0, int32),
            ("COM_DISARM_LAND", c.com_disarm_land_s, real),
            ("MPC_XY_VEL_MAX", c.mpc_xy_vel_max_m_s, real),
            ("MPC_Z_VEL_MAX_UP", c.mpc_z_vel_max_up_m_s, real),
            ("MPC_Z_VEL_MAX_DN", c.mpc_z_vel_max_dn_m_s, real),
            ("MPC_ACC_HOR", c.mpc_acc_hor_m_s2, real),
            ("MPC_ACC_UP_MAX", c.mpc_acc_up_max_m_s2, real),
            ("MPC_ACC_DOWN_MAX", c.mpc_acc_down_max_m_s2, real),
            ("MPC_TILTMAX_AIR", math.degrees(c.mpc_tiltmax_air_rad), real),
            ("MPC_LAND_SPEED", c.mpc_land_speed_m_s, real),
            ("MPC_YAWRAUTO_MAX", math.degrees(c.mpc_yawrauto_max_rad_s), real),
            ("MPC_XY_P", c.mpc_xy_p, real),
            ("MPC_Z_P", c.mpc_z_p, real),
            ("MPC_XY_VEL_P_ACC", c.mpc_xy_vel_p_acc, real),
            ("MPC_XY_VEL_I_ACC", c.mpc_xy_vel_i_acc, real),
            ("MPC_Z_VEL_P_ACC", c.mpc_z_vel_p_acc, real),
            ("MPC_Z_VEL_I_ACC", c.mpc_z_vel_i_acc, real),
            ("MIS_TAKEOFF_ALT", c.mis_takeoff_alt_m, real),
            ("MAV_SYS_ID", float(c.system_id), int32),
        ]
        return [(name, self.params.get(name, value), ptype) for name, value, ptype in table]

    def _send_param(self, index: int, table: list[tuple[str, float, int]]) -> None:
        name, value, ptype = table[index]
        if ptype == _MAV.MAV_PARAM_TYPE_INT32:  # PX4 sends integers byte-wise in the float field
            value = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        self._send(self._tx.param_value_encode(name.encode(), value, ptype, len(table), index))

    def _param_request(self, kind: str, msg: mavlink2.MAVLink_message) -> None:
        table = self._param_table()
        if kind == "PARAM_REQUEST_LIST":
            for i in range(len(table)):
                self._send_param(i, table)
            return
        name = msg.param_id if isinstance(msg.param_id, str) else bytes(msg.param_id).decode(errors="replace")
        name = name.rstrip("\x00")
        index = next((i for i, row in enumerate(table) if row[0] == name), -1)
        if kind == "PARAM_REQUEST_READ" and msg.param_index >= 0:
            index = msg.param_index if msg.param_index < len(table) else -1
        if kind == "PARAM_SET" and index >= 0:
            value = float(msg.param_value)
            if table[index][2] == _MAV.MAV_PARAM_TYPE_INT32:  # sent byte-wise, as PX4 expects
                value = float(struct.unpack("<i", struct.pack("<f", value))[0])
            if math.isfinite(value):
                self.params[name] = value
                table = self._param_table()
            else:
                self.counters.rx_param_sets_refused += 1  # the reply carries the unchanged value
        if index >= 0:
            self._send_param(index, table)

    # ------------------------------------------------------------------ commands
    def _ack(self, command: int, result: CommandResult, src_sys: int, src_comp: int) -> None:
        self._send(self._tx.command_ack_encode(command, int(result), 0, 0, src_sys, src_comp))

    def _command(self, command: int, p: tuple[float, ...], src_sys: int, src_comp: int) -> None:
        result = self._run_command(command, p)
        if result == CommandResult.UNSUPPORTED:
            self.counters.rx_unsupported_commands += 1
        self._ack(command, result, src_sys, src_comp)
        if result == CommandResult.ACCEPTED and command in _REQUESTS:
            msg_id = int(p[0]) if command == _MAV.MAV_CMD_REQUEST_MESSAGE else _REQUESTS[command]
            self._send(self._builders[msg_id]())
        elif result == CommandResult.ACCEPTED and command == _MAV.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = int(p[0])
            interval = self.interval_s[msg_id]
            us = -1 if math.isinf(interval) else round(interval * 1e6)
            self._send(self._tx.message_interval_encode(msg_id, us))

    def _nan(self) -> CommandResult:
        self.counters.rx_nan_commands += 1
        return CommandResult.DENIED

    def _run_command(self, command: int, p: tuple[float, ...]) -> CommandResult:  # noqa: PLR0911, PLR0912
        ap = self.world.autopilot
        t = self.world.t_s
        drone = self.world.drone
        if command == _MAV.MAV_CMD_COMPONENT_ARM_DISARM:
            if not _finite(p[0]):
                return self._nan()
            return ap.arm_disarm(t, p[0], p[1])
        if command == _MAV.MAV_CMD_DO_SET_MODE:
            if not _finite(p[0], p[1], p[2]):
                return self._nan()
            if not int(p[0]) & _MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return CommandResult.DENIED
            mode = mode_from_custom(int(p[1]), int(p[2]))
            if mode is None:
                return CommandResult.DENIED
            return ap.set_mode(mode, t, drone)
        if command == _MAV.MAV_CMD_NAV_TAKEOFF:
            # param7: altitude above the current point (the SITL has no AMSL datum); NaN = MIS_TAKEOFF_ALT
            alt = p[6] if math.isfinite(p[6]) and p[6] > 0.0 else self.params.get("MIS_TAKEOFF_ALT")
            return ap.takeoff(t, drone, alt_m=alt)
        if command == _MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ap.return_to_launch(t, drone)
        if command == _MAV.MAV_CMD_GET_HOME_POSITION:
            return CommandResult.ACCEPTED
        if command == _MAV.MAV_CMD_NAV_LAND:
            return ap.land(t, drone)
        if command in (_MAV.MAV_CMD_REQUEST_MESSAGE, _MAV.MAV_CMD_GET_MESSAGE_INTERVAL):
            if not _finite(p[0]):
                return self._nan()
            msg_id = int(p[0])
            ok = (
                msg_id in self._builders
                if command == _MAV.MAV_CMD_REQUEST_MESSAGE
                else msg_id in self.interval_s
            )
            return CommandResult.ACCEPTED if ok else CommandResult.DENIED
        if command == _MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return CommandResult.ACCEPTED
        if command == _MAV.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not _finite(p[0], p[1]):
                return self._nan()
            msg_id = int(p[0])
            if msg_id not in self.interval_s:
                return CommandResult.DENIED
            self._set_interval(msg_id, p[1])
            return CommandResult.ACCEPTED
        return CommandResult.UNSUPPORTED

    def _set_interval(self, msg_id: int, interval_us: float) -> None:
        if interval_us < 0.0:
            self.interval_s[msg_id] = math.inf
        elif interval_us == 0.0:
            rate = float(getattr(self.world.cfg.sim, STREAM_MESSAGES[msg_id][1]))
            self.interval_s[msg_id] = 1.0 / rate if rate > 0.0 else math.inf
        else:
            self.interval_s[msg_id] = max(interval_us * 1e-6, 0.001)
        self._next_due_s[msg_id] = self.world.t_s + self.interval_s[msg_id]

    # ------------------------------------------------------------------ set points
    def _setpoint(self, msg: mavlink2.MAVLink_message) -> None:
        from sitl_sim.autopilot import OffboardSetpoint

        mask = int(msg.type_mask)
        frame = int(msg.coordinate_frame)
        use_pos = not mask & _IGNORE_POS
        use_vel = not mask & _IGNORE_VEL
        use_yaw = not mask & _IGNORE_YAW
        use_yaw_rate = not mask & _IGNORE_YAW_RATE
        values: list[float] = []
        if use_pos:
            values += [msg.x, msg.y, msg.z]
        if use_vel:
            values += [msg.vx, msg.vy, msg.vz]
        if use_yaw:
            values.append(msg.yaw)
        if use_yaw_rate:
            values.append(msg.yaw_rate)
        body = frame in (_MAV.MAV_FRAME_BODY_NED, _MAV.MAV_FRAME_BODY_OFFSET_NED)
        if (
            frame not in (_MAV.MAV_FRAME_LOCAL_NED, _MAV.MAV_FRAME_BODY_NED, _MAV.MAV_FRAME_BODY_OFFSET_NED)
            or not (use_pos or use_vel)
            or not _finite(*values)
        ):
            self.counters.rx_rejected_setpoints += 1
            return
        d = self.world.drone
        cy, sy = math.cos(d.yaw_rad), math.sin(d.yaw_rad)
        pos = vel = None
        if use_pos:
            if body:  # PX4: relative to the current position, rotated by the heading only
                pos = (d.n_m + cy * msg.x - sy * msg.y, d.e_m + sy * msg.x + cy * msg.y, d.d_m + msg.z)
            else:
                pos = (float(msg.x), float(msg.y), float(msg.z))
        if use_vel:
            if body:
                vel = (cy * msg.vx - sy * msg.vy, sy * msg.vx + cy * msg.vy, float(msg.vz))
            else:
                vel = (float(msg.vx), float(msg.vy), float(msg.vz))
        self.counters.rx_setpoints += 1
        self.world.autopilot.offer_setpoint(
            OffboardSetpoint(
                t_s=self.world.t_s,
                pos_ned_m=pos,
                vel_ned_m_s=vel,
                yaw_rad=float(msg.yaw) if use_yaw else None,
                yaw_rate_rad_s=float(msg.yaw_rate) if use_yaw_rate else None,
            )
        )

    # ------------------------------------------------------------------ message builders
    def _boot_ms(self) -> int:
        return int(self.world.t_s * 1000.0) & 0xFFFFFFFF

    def _heartbeat(self) -> mavlink2.MAVLink_message:
        ap = self.world.autopilot
        base = _MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if ap.armed:
            base |= _MAV.MAV_MODE_FLAG_SAFETY_ARMED
        if ap.mode == Px4Mode.POSCTL:
            base |= _MAV.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | _MAV.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif ap.mode == Px4Mode.OFFBOARD:
            base |= _MAV.MAV_MODE_FLAG_GUIDED_ENABLED | _MAV.MAV_MODE_FLAG_STABILIZE_ENABLED
        else:
            base |= (
                _MAV.MAV_MODE_FLAG_AUTO_ENABLED
                | _MAV.MAV_MODE_FLAG_GUIDED_ENABLED
                | _MAV.MAV_MODE_FLAG_STABILIZE_ENABLED
            )
        if ap.failsafe:
            status = _MAV.MAV_STATE_CRITICAL
        else:
            status = _MAV.MAV_STATE_ACTIVE if ap.armed else _MAV.MAV_STATE_STANDBY
        return self._tx.heartbeat_encode(
            _MAV.MAV_TYPE_QUADROTOR, _MAV.MAV_AUTOPILOT_PX4, base, custom_mode_of(ap.mode), status
        )

    def _attitude(self) -> mavlink2.MAVLink_message:
        d = self.world.drone
        return self._tx.attitude_encode(
            self._boot_ms(),
            d.roll_rad,
            d.pitch_rad,
            d.yaw_rad,
            d.roll_rate_rad_s,
            d.pitch_rate_rad_s,
            d.yaw_rate_rad_s,
        )

    def _gimbal_device_attitude_status(self) -> mavlink2.MAVLink_message:
        """The camera platform's attitude as the gimbal measures it (``sim.gimbal_angle_noise_rad``
        on roll and pitch): roll and pitch to the horizon, heading relative to the vehicle's
        (GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME, so a yaw of 0), delta_yaw the vehicle's heading;
        angular velocities unknown (NaN)."""
        d = self.world.drone
        roll, pitch = self.world.gimbal_tilt_rad() or (d.roll_rad, d.pitch_rad)
        sd = self.world.cfg.sim.gimbal_angle_noise_rad
        n = self._gimbal_rng.standard_normal(2)
        q = _quaternion(roll + sd * float(n[0]), pitch + sd * float(n[1]), 0.0)
        return self._tx.gimbal_device_attitude_status_encode(
            0,
            0,
            self._boot_ms(),
            _GIMBAL_FLAGS,
            q,
            math.nan,
            math.nan,
            math.nan,
            0,
            d.yaw_rad,
            math.nan,
            _GIMBAL_DEVICE_ID,
        )

    def _local_position(self) -> mavlink2.MAVLink_message:
        d = self.world.drone
        return self._tx.local_position_ned_encode(
            self._boot_ms(), d.n_m, d.e_m, d.d_m, d.vn_m_s, d.ve_m_s, d.vd_m_s
        )

    def _odometry(self) -> mavlink2.MAVLink_message:
        d = self.world.drone
        q = _quaternion(d.roll_rad, d.pitch_rad, d.yaw_rad)
        from companion.core.frames import rotation_ned_from_body

        r = rotation_ned_from_body(d.roll_rad, d.pitch_rad, d.yaw_rad)
        v_body = r.T @ (d.vn_m_s, d.ve_m_s, d.vd_m_s)
        nan_cov = [math.nan] + [0.0] * 20
        return self._tx.odometry_encode(
            int(self.world.t_s * 1e6),
            _MAV.MAV_FRAME_LOCAL_NED,
            _MAV.MAV_FRAME_BODY_FRD,
            d.n_m,
            d.e_m,
            d.d_m,
            q,
            float(v_body[0]),
            float(v_body[1]),
            float(v_body[2]),
            d.roll_rate_rad_s,
            d.pitch_rate_rad_s,
            d.yaw_rate_rad_s,
            nan_cov,
            nan_cov,
            0,
            _MAV.MAV_ESTIMATOR_TYPE_NAIVE,
            100,
        )

    def _extended_sys_state(self) -> mavlink2.MAVLink_message:
        return self._tx.extended_sys_state_encode(
            _MAV.MAV_VTOL_STATE_UNDEFINED, int(self.world.autopilot.landed_state)
        )

    def _distance_sensor(self) -> mavlink2.MAVLink_message:
        c = self.world.cfg.sim
        rng_cm = round(self.world.lidar_range_m() * 100.0)
        cov = min(254, int((c.lidar_noise_m * 100.0) ** 2))
        return self._tx.distance_sensor_encode(
            self._boot_ms(),
            5,
            int(c.lidar_max_m * 100.0),
            rng_cm,
            _MAV.MAV_DISTANCE_SENSOR_LASER,
            0,
            _MAV.MAV_SENSOR_ROTATION_PITCH_270,
            cov,
        )

    def _sys_status(self) -> mavlink2.MAVLink_message:
        b = self.world.battery()
        sensors = (
            _MAV.MAV_SYS_STATUS_SENSOR_3D_GYRO
            | _MAV.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | _MAV.MAV_SYS_STATUS_SENSOR_LASER_POSITION
            | _MAV.MAV_SYS_STATUS_SENSOR_BATTERY
        )
        return self._tx.sys_status_encode(
            sensors,
            sensors,
            sensors,
            300,
            int(b.voltage_v * 1000.0),
            int(b.current_a * 100.0),
            round(b.remaining_frac * 100.0),
            0,
            min(self.counters.rx_bad_packets, 65535),
            0,
            0,
            0,
            0,
        )

    def _battery_status(self) -> mavlink2.MAVLink_message:
        c = self.world.cfg.sim
        b = self.world.battery()
        cell_mv = int(b.voltage_v / c.battery_cells * 1000.0)
        cells = [cell_mv] * min(c.battery_cells, 10) + [65535] * (10 - min(c.battery_cells, 10))
        return self._tx.battery_status_encode(
            0,
            _MAV.MAV_BATTERY_FUNCTION_ALL,
            _MAV.MAV_BATTERY_TYPE_LIPO,
            32767,
            cells,
            int(b.current_a * 100.0),
            int(b.consumed_mah),
            -1,
            round(b.remaining_frac * 100.0),
        )

    def _lat_lon_e7(self, n_m: float, e_m: float) -> tuple[int, int]:
        """Latitude and longitude (1e-7 deg) of a local NED point (flat earth around home)."""
        c = self.world.cfg.sim
        lat = c.home_lat_deg + math.degrees(n_m / _EARTH_RADIUS_M)
        lon = c.home_lon_deg + math.degrees(e_m / (_EARTH_RADIUS_M * math.cos(math.radians(c.home_lat_deg))))
        return round(lat * 1e7), round(lon * 1e7)

    def _global_position_int(self) -> mavlink2.MAVLink_message:
        d = self.world.drone
        lat, lon = self._lat_lon_e7(d.n_m, d.e_m)
        alt_mm = round((self.world.cfg.sim.home_alt_amsl_m - d.d_m) * 1000.0)
        hdg = round(math.degrees(d.yaw_rad) % 360.0 * 100.0) % 36000
        return self._tx.global_position_int_encode(
            self._boot_ms(),
            lat,
            lon,
            alt_mm,
            round(-d.d_m * 1000.0),
            round(d.vn_m_s * 100.0),
            round(d.ve_m_s * 100.0),
            round(d.vd_m_s * 100.0),
            hdg,
        )

    def _gps_raw_int(self) -> mavlink2.MAVLink_message:
        d = self.world.drone
        lat, lon = self._lat_lon_e7(d.n_m, d.e_m)
        ground_m_s = math.hypot(d.vn_m_s, d.ve_m_s)
        cog = round(math.degrees(math.atan2(d.ve_m_s, d.vn_m_s)) % 360.0 * 100.0) % 36000
        return self._tx.gps_raw_int_encode(
            int(self.world.t_s * 1e6),
            _MAV.GPS_FIX_TYPE_3D_FIX,
            lat,
            lon,
            round((self.world.cfg.sim.home_alt_amsl_m - d.d_m) * 1000.0),
            80,  # HDOP 0.8
            120,  # VDOP 1.2
            round(ground_m_s * 100.0),
            cog if ground_m_s > 0.1 else 65535,
            14,
        )

    def _home_position(self) -> mavlink2.MAVLink_message:
        lat, lon = self._lat_lon_e7(0.0, 0.0)
        alt_mm = round(self.world.cfg.sim.home_alt_amsl_m * 1000.0)
        return self._tx.home_position_encode(
            lat, lon, alt_mm, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(self.world.t_s * 1e6)
        )

    def _autopilot_version(self) -> mavlink2.MAVLink_message:
        return self._tx.autopilot_version_encode(
            _CAPABILITIES,
            _FLIGHT_SW_VERSION,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0x5A5E_0000_0000_0001 + self.system_id,
        )
