"""The companion's MAVLink 2 link to the autopilot (PX4 conventions), on asyncio.

pymavlink is used only to encode and decode (a ``pymavlink.dialects.v20.common.MAVLink`` instance
writing into the transport, ``parse_buffer`` on received bytes); no ``mavutil``, no blocking
receive loop. The link

- sends our HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER, component 191) at ``[link] heartbeat_rate_hz``,
  timed by the injected clock (:meth:`MavlinkLink.run_heartbeat`);
- speaks the command protocol: COMMAND_LONG, wait for COMMAND_ACK (``command_timeout_s``), resend
  with an incremented ``confirmation`` up to ``command_retries`` times, keep waiting after
  MAV_RESULT_IN_PROGRESS (``command_in_progress_timeout_s``); one command in flight at a time;
- decodes HEARTBEAT, ATTITUDE, LOCAL_POSITION_NED, ODOMETRY, EXTENDED_SYS_STATE, SYS_STATUS,
  BATTERY_STATUS, DISTANCE_SENSOR, STATUSTEXT and COMMAND_ACK into the typed records of
  :mod:`companion.io.telemetry` and feeds the :class:`~companion.io.telemetry.TelemetryBuffer`;
- ignores (and counts) packets from any system/component but the autopilot's, malformed bytes,
  bad signatures and non-finite values; nothing a peer sends can raise out of the receive path;
- signs outgoing packets (MAVLink 2 signing) when ``signing_key_hex`` is set, and then rejects
  unsigned or badly signed input unless ``accept_unsigned``.

Command timeouts run on the event loop's monotonic clock (``asyncio.timeout``); the heartbeat
rate and every age the mission reads use the injected clock.
"""

from __future__ import annotations

import asyncio
import hashlib
import hmac
import logging
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from struct import error as struct_error
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from companion.config.sections.link import LinkConfig
from companion.core.clock import Clock
from companion.core.frames import rotation_ned_from_body
from companion.core.records import VelocitySetpoint
from companion.io.errors import (
    CommandRejectedError,
    CommandTimeoutError,
    LinkClosedError,
    SigningKeyError,
)
from companion.io.telemetry import (
    Attitude,
    BatteryState,
    CommandAck,
    DistanceReading,
    ExtendedSysState,
    Heartbeat,
    LandedState,
    LocalPosition,
    Odometry,
    Px4AutoSubMode,
    Px4MainMode,
    StatusText,
    TelemetryBuffer,
    TelemetryRecord,
)
from companion.io.transports import Transport

__all__ = [
    "TYPE_MASK_VELOCITY_YAW_RATE",
    "LinkStats",
    "MavlinkCodec",
    "MavlinkLink",
    "decode_message",
    "parse_signing_key",
]

_log = logging.getLogger(__name__)

# SET_POSITION_TARGET_LOCAL_NED type_mask: ignore position (1|2|4), acceleration (64|128|256), yaw (1024)
TYPE_MASK_VELOCITY_YAW_RATE = 1479
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_NAV_TAKEOFF = 22
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
ARM_FORCE_MAGIC = 21196.0  # param2 of ARM_DISARM that overrides PX4's pre-arm/landed checks
_SIGNING_EPOCH_UNIX_S = 1420070400.0  # 2015-01-01T00:00:00Z, the MAVLink signing epoch
_UINT16_MAX = 65535


class _DecodeRejectedError(ValueError):
    """A well-formed packet whose values we refuse (non-finite, out of range)."""


def parse_signing_key(key_hex: str) -> bytes | None:
    """The 32-byte secret from 64 hex digits; None for the empty string (signing off)."""
    if not key_hex:
        return None
    try:
        key = bytes.fromhex(key_hex)
    except ValueError as err:
        raise SigningKeyError(f"signing key is not hex: {len(key_hex)} characters given") from err
    if len(key) != 32:
        raise SigningKeyError(f"signing key must be 32 bytes (64 hex digits), got {len(key)} bytes")
    return key


class _Sink:
    """The file-like object pymavlink's encoder writes packed packets into."""

    def __init__(self, write: Callable[[bytes], None]) -> None:
        self.write = write


@dataclass(kw_only=True)
class LinkStats:
    """Counters of one link. ``foreign`` counts packets per unexpected (system, component)."""

    packets_rx: int = 0
    packets_tx: int = 0
    heartbeats_tx: int = 0
    setpoints_tx: int = 0
    commands_tx: int = 0
    malformed: int = 0
    bad_signature: int = 0
    rejected_values: int = 0
    unexpected_acks: int = 0
    foreign: Counter[tuple[int, int]] = field(default_factory=Counter)
    by_type: Counter[str] = field(default_factory=Counter)

    @property
    def foreign_total(self) -> int:
        return sum(self.foreign.values())


_SIGNING_NEW_STREAM_SLACK = 6_000_000  # 60 s in signing-timestamp units (10 us)


class _MAVLink(mavlink2.MAVLink):  # type: ignore[misc]
    """pymavlink's codec with a signature check that verifies the hash before it touches the
    replay state, so a forged packet cannot advance a stream's timestamp and lock the real
    sender out (the stock check records the timestamp first)."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        key = self.signing.secret_key
        if key is None or len(msgbuf) < 13:
            return False
        digest = hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            return False
        link_id = msgbuf[-13]
        timestamp = int.from_bytes(msgbuf[-12:-6], "little")
        stream = (link_id, srcSystem, srcComponent)
        last = self.signing.stream_timestamps.get(stream)
        if last is not None and timestamp <= last:
            return False  # replayed or reordered
        if last is None and timestamp + _SIGNING_NEW_STREAM_SLACK < self.signing.timestamp:
            return False  # a "new" stream from more than a minute ago
        self.signing.stream_timestamps[stream] = timestamp
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        return True


class MavlinkCodec:
    """MAVLink 2 encode/decode with pymavlink; optional signing. Decoding never raises.

    ``decode(data, end_of_packet=True)`` for a datagram transport drops any incomplete tail, so a
    corrupt datagram cannot swallow the start of the next one.
    """

    def __init__(
        self,
        *,
        system_id: int,
        component_id: int,
        write: Callable[[bytes], None],
        signing_key: bytes | None = None,
        signing_link_id: int = 0,
        accept_unsigned: bool = False,
        unix_time_s: float | None = None,
    ) -> None:
        self._mav = _MAVLink(_Sink(write), srcSystem=system_id, srcComponent=component_id)
        self._mav.robust_parsing = True
        self.malformed = 0
        self.bad_signature = 0
        if signing_key is not None:
            now = time.time() if unix_time_s is None else unix_time_s
            signing = self._mav.signing
            signing.secret_key = signing_key
            signing.link_id = signing_link_id
            signing.sign_outgoing = True
            signing.timestamp = int((now - _SIGNING_EPOCH_UNIX_S) * 1e5)  # 10 us units
            if accept_unsigned:
                signing.allow_unsigned_callback = _accept_any

    @property
    def mav(self) -> Any:
        """The pymavlink encoder (``.<message>_encode(...)`` builds messages)."""
        return self._mav

    def send(self, msg: Any) -> None:
        self._mav.send(msg)

    def decode(self, data: bytes, *, end_of_packet: bool) -> list[Any]:
        """Every complete, valid message in ``data`` (after what earlier calls left buffered).

        A frame that fails its length or CRC check costs one byte, not the frame: parsing resumes
        at the byte after its start marker, so a stray 0xFD cannot swallow the packets behind it.
        With ``end_of_packet`` (one UDP datagram) an incomplete tail is rescanned the same way and
        then dropped.
        """
        out: list[Any] = []
        pending = data
        while True:
            self._parse_into(pending, out)
            pending = b""
            if not (end_of_packet and self._mav.buf_len() > 0):
                return out
            self.malformed += 1  # an unfinished frame at the end of a datagram
            pending = bytes(self._mav.buf[self._mav.buf_index + 1 :])
            self._reset_parser()

    def _parse_into(self, data: bytes, out: list[Any]) -> None:
        chunk = data
        while True:
            try:
                msg = self._mav.parse_char(chunk)
            except (mavlink2.MAVError, IndexError, struct_error, ValueError, AssertionError) as err:
                # robust_parsing turns decode errors into BAD_DATA; this is the belt to those braces
                self.malformed += 1
                _log.debug("mavlink parser error", extra={"error": str(err)})
                self._reset_parser()
                return
            chunk = b""
            if msg is None:
                return
            if msg.get_type() != "BAD_DATA":
                out.append(msg)
                continue
            reason = str(getattr(msg, "reason", ""))
            if "signature" in reason:
                self.bad_signature += 1
                continue
            self.malformed += 1
            if reason != "Bad prefix" and len(msg.data) > 1:
                tail = bytes(self._mav.buf[self._mav.buf_index :])
                self._reset_parser()
                chunk = bytes(msg.data[1:]) + tail

    def _reset_parser(self) -> None:
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
        self._mav.have_prefix_error = False


def _accept_any(_mav: Any, _msg_id: int) -> bool:
    return True


def _finite(*values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise _DecodeRejectedError(f"non-finite value {v!r}")


def _euler_from_quaternion(q: Sequence[float]) -> tuple[float, float, float]:
    """Z-Y-X roll, pitch, yaw (rad) of a unit quaternion (w, x, y, z), normalised first."""
    w, x, y, z = (float(c) for c in q)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(norm) and norm > 1e-9):
        raise _DecodeRejectedError(f"quaternion {list(q)!r} has no direction")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def decode_message(msg: Any, t_s: float) -> TelemetryRecord | None:
    """The typed record of a decoded pymavlink message received at ``t_s`` (companion clock).

    None for message types the companion does not use. Raises ``_DecodeRejectedError`` for a
    packet whose values are not finite or not meaningful (the link counts and drops it).
    """
    decoder = _DECODERS.get(msg.get_type())
    return None if decoder is None else decoder(msg, t_s)


def _decode_heartbeat(msg: Any, t_s: float) -> Heartbeat:
    return Heartbeat(
        t_s=t_s,
        mav_type=int(msg.type),
        autopilot=int(msg.autopilot),
        base_mode=int(msg.base_mode),
        custom_mode=int(msg.custom_mode),
        system_status=int(msg.system_status),
    )


def _decode_attitude(msg: Any, t_s: float) -> Attitude:
    vals = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    _finite(*vals)
    return Attitude(
        t_s=t_s,
        t_boot_s=msg.time_boot_ms * 1e-3,
        roll_rad=vals[0],
        pitch_rad=vals[1],
        yaw_rad=vals[2],
        roll_rate_rad_s=vals[3],
        pitch_rate_rad_s=vals[4],
        yaw_rate_rad_s=vals[5],
    )


def _decode_local_position(msg: Any, t_s: float) -> LocalPosition:
    _finite(msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
    return LocalPosition(
        t_s=t_s,
        t_boot_s=msg.time_boot_ms * 1e-3,
        pos_ned_m=(msg.x, msg.y, msg.z),
        vel_ned_m_s=(msg.vx, msg.vy, msg.vz),
    )


def _decode_extended_sys_state(msg: Any, t_s: float) -> ExtendedSysState:
    try:
        landed = LandedState(int(msg.landed_state))
    except ValueError as err:
        raise _DecodeRejectedError(f"landed_state {msg.landed_state!r}") from err
    return ExtendedSysState(t_s=t_s, landed_state=landed)


def _remaining(percent: int) -> float | None:
    return percent / 100.0 if 0 <= percent <= 100 else None


def _decode_sys_status(msg: Any, t_s: float) -> BatteryState:
    return BatteryState(
        t_s=t_s,
        voltage_v=None if msg.voltage_battery == _UINT16_MAX else msg.voltage_battery * 1e-3,
        current_a=None if msg.current_battery < 0 else msg.current_battery * 1e-2,
        remaining_frac=_remaining(msg.battery_remaining),
    )


def _decode_battery_status(msg: Any, t_s: float) -> BatteryState:
    cells = [v for v in msg.voltages if v != _UINT16_MAX]
    return BatteryState(
        t_s=t_s,
        voltage_v=sum(cells) * 1e-3 if cells else None,
        current_a=None if msg.current_battery < 0 else msg.current_battery * 1e-2,
        remaining_frac=_remaining(msg.battery_remaining),
    )


def _decode_distance_sensor(msg: Any, t_s: float) -> DistanceReading:
    return DistanceReading(
        t_s=t_s,
        t_boot_s=msg.time_boot_ms * 1e-3,
        distance_m=msg.current_distance * 1e-2,
        min_distance_m=msg.min_distance * 1e-2,
        max_distance_m=msg.max_distance * 1e-2,
        orientation=int(msg.orientation),
    )


def _decode_statustext(msg: Any, t_s: float) -> StatusText:
    raw = msg.text
    text = raw.decode("utf-8", errors="replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return StatusText(t_s=t_s, severity=int(msg.severity), text=text.rstrip("\x00"))


def _decode_command_ack(msg: Any, t_s: float) -> CommandAck:
    return CommandAck(t_s=t_s, command=int(msg.command), result=int(msg.result), progress=int(msg.progress))


def _decode_odometry(msg: Any, t_s: float) -> Odometry:
    if msg.frame_id not in (mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_LOCAL_FRD):
        raise _DecodeRejectedError(f"ODOMETRY frame_id {msg.frame_id} is not a local NED frame")
    _finite(msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.yawspeed, *msg.q)
    roll, pitch, yaw = _euler_from_quaternion(msg.q)
    vel = (float(msg.vx), float(msg.vy), float(msg.vz))
    if msg.child_frame_id in (mavlink2.MAV_FRAME_BODY_FRD, mavlink2.MAV_FRAME_BODY_NED):
        r = rotation_ned_from_body(roll, pitch, yaw)
        v = r @ vel
        vel = (float(v[0]), float(v[1]), float(v[2]))
    elif msg.child_frame_id not in (mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_LOCAL_FRD):
        raise _DecodeRejectedError(f"ODOMETRY child_frame_id {msg.child_frame_id} not supported")
    return Odometry(
        t_s=t_s,
        t_boot_s=msg.time_usec * 1e-6,
        pos_ned_m=(float(msg.x), float(msg.y), float(msg.z)),
        vel_ned_m_s=vel,
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        yaw_rate_rad_s=float(msg.yawspeed),
    )


_DECODERS: dict[str, Callable[[Any, float], TelemetryRecord]] = {
    "HEARTBEAT": _decode_heartbeat,
    "ATTITUDE": _decode_attitude,
    "LOCAL_POSITION_NED": _decode_local_position,
    "ODOMETRY": _decode_odometry,
    "EXTENDED_SYS_STATE": _decode_extended_sys_state,
    "SYS_STATUS": _decode_sys_status,
    "BATTERY_STATUS": _decode_battery_status,
    "DISTANCE_SENSOR": _decode_distance_sensor,
    "STATUSTEXT": _decode_statustext,
    "COMMAND_ACK": _decode_command_ack,
}


class MavlinkLink:
    """One MAVLink connection to one autopilot. Create, ``await start()``, run ``run_heartbeat()``
    as a task, ``close()`` at the end. Every method is called from the event loop's thread."""

    def __init__(self, cfg: LinkConfig, transport: Transport, clock: Clock) -> None:
        self._cfg = cfg
        self._transport = transport
        self._clock = clock
        self._t0_s = clock.now_s()
        self._codec = MavlinkCodec(
            system_id=cfg.system_id,
            component_id=cfg.component_id,
            write=self._write,
            signing_key=parse_signing_key(cfg.signing_key_hex),
            signing_link_id=cfg.signing_link_id,
            accept_unsigned=cfg.accept_unsigned,
        )
        self.telemetry = TelemetryBuffer(
            window_s=cfg.telemetry_window_s,
            offset_window_s=cfg.clock_offset_window_s,
            max_extrapolation_s=cfg.max_extrapolation_s,
        )
        self.stats = LinkStats()
        self._listeners: list[Callable[[TelemetryRecord], None]] = []
        self._ack_queues: dict[int, asyncio.Queue[CommandAck]] = {}
        self._command_lock = asyncio.Lock()
        self._heartbeat_seen = asyncio.Event()
        self._open = False

    # -- lifecycle -----------------------------------------------------------------------------
    async def start(self) -> None:
        """Open the transport; received bytes are decoded from now on."""
        await self._transport.open(self._on_bytes)
        self._open = True
        _log.info(
            "mavlink link open",
            extra={"sysid": self._cfg.system_id, "compid": self._cfg.component_id, "url": self._cfg.url},
        )

    def close(self) -> None:
        self._open = False
        self._transport.close()

    def add_listener(self, callback: Callable[[TelemetryRecord], None]) -> None:
        """Call ``callback(record)`` for every decoded record from the autopilot (in the event loop)."""
        self._listeners.append(callback)

    # -- receive -------------------------------------------------------------------------------
    def _on_bytes(self, data: bytes) -> None:
        t_s = self._clock.now_s()
        before_bad = (self._codec.malformed, self._codec.bad_signature)
        messages = self._codec.decode(data, end_of_packet=self._transport.packetised)
        self.stats.malformed += self._codec.malformed - before_bad[0]
        self.stats.bad_signature += self._codec.bad_signature - before_bad[1]
        for msg in messages:
            self._on_message(msg, t_s)

    def _on_message(self, msg: Any, t_s: float) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src[0] != self._cfg.target_system or (
            self._cfg.target_component != 0 and src[1] != self._cfg.target_component
        ):
            self.stats.foreign[src] += 1
            return
        self.stats.packets_rx += 1
        kind = msg.get_type()
        self.stats.by_type[kind] += 1
        try:
            record = decode_message(msg, t_s)
        except (_DecodeRejectedError, AttributeError, TypeError, ValueError) as err:
            self.stats.rejected_values += 1
            _log.debug("mavlink message rejected", extra={"type": kind, "error": str(err)})
            return
        if record is None:
            return
        t_boot_s = getattr(record, "t_boot_s", None)
        if t_boot_s is not None:
            self.telemetry.observe_boot_time(t_boot_s=t_boot_s, t_local_s=t_s)
        if isinstance(record, CommandAck):
            self._on_ack(record)
        else:
            self.telemetry.add(record)
            if isinstance(record, Heartbeat):
                self._heartbeat_seen.set()
            elif isinstance(record, StatusText):
                _log.info("autopilot says", extra={"severity": record.severity, "text": record.text})
        for callback in self._listeners:
            callback(record)

    def _on_ack(self, ack: CommandAck) -> None:
        queue = self._ack_queues.get(ack.command)
        if queue is None:
            self.stats.unexpected_acks += 1
            return
        queue.put_nowait(ack)

    # -- send ----------------------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        self._transport.send(data)
        self.stats.packets_tx += 1

    def _require_open(self) -> None:
        if not self._open:
            raise LinkClosedError("the MAVLink link is not open (call start() first)")

    def _time_boot_ms(self) -> int:
        return int((self._clock.now_s() - self._t0_s) * 1000.0) & 0xFFFFFFFF

    def send_heartbeat(self) -> None:
        self._require_open()
        self._codec.send(
            self._codec.mav.heartbeat_encode(
                mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                mavlink2.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink2.MAV_STATE_ACTIVE,
            )
        )
        self.stats.heartbeats_tx += 1

    async def run_heartbeat(self) -> None:
        """Send HEARTBEAT at ``heartbeat_rate_hz`` until cancelled; deadlines from the clock, so a
        late wake-up does not shift the following beats."""
        period_s = 1.0 / self._cfg.heartbeat_rate_hz
        next_s = self._clock.now_s()
        while True:
            self.send_heartbeat()
            next_s += period_s
            now_s = self._clock.now_s()
            next_s = max(next_s, now_s)  # fell behind by more than a period: resume, do not burst
            await asyncio.sleep(next_s - now_s)

    def send_velocity_setpoint(self, sp: VelocitySetpoint) -> None:
        """SET_POSITION_TARGET_LOCAL_NED, MAV_FRAME_LOCAL_NED, type_mask 1479 (velocity + yaw rate)."""
        self._require_open()
        vn, ve, vd = sp.vel_ned_m_s
        self._codec.send(
            self._codec.mav.set_position_target_local_ned_encode(
                self._time_boot_ms(),
                self._cfg.target_system,
                self._cfg.target_component,
                mavlink2.MAV_FRAME_LOCAL_NED,
                TYPE_MASK_VELOCITY_YAW_RATE,
                0.0,
                0.0,
                0.0,
                vn,
                ve,
                vd,
                0.0,
                0.0,
                0.0,
                0.0,
                sp.yaw_rate_rad_s,
            )
        )
        self.stats.setpoints_tx += 1

    # -- commands ------------------------------------------------------------------------------
    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float | None = None,
        retries: int | None = None,
    ) -> CommandAck:
        """Send COMMAND_LONG ``command`` with up to 7 ``params`` and return its ACCEPTED ack.

        Raises :class:`CommandTimeoutError` when no final ack arrives after ``1 + retries`` sends
        spaced ``timeout_s`` apart, :class:`CommandRejectedError` for any other MAV_RESULT.
        """
        self._require_open()
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        timeout = self._cfg.command_timeout_s if timeout_s is None else timeout_s
        attempts = 1 + (self._cfg.command_retries if retries is None else retries)
        async with self._command_lock:
            queue: asyncio.Queue[CommandAck] = asyncio.Queue()
            self._ack_queues[command] = queue
            try:
                for confirmation in range(attempts):
                    self._codec.send(
                        self._codec.mav.command_long_encode(
                            self._cfg.target_system,
                            self._cfg.target_component,
                            command,
                            confirmation & 0xFF,
                            *p,
                        )
                    )
                    self.stats.commands_tx += 1
                    try:
                        async with asyncio.timeout(timeout):
                            ack = await queue.get()
                    except TimeoutError:
                        _log.warning(
                            "no COMMAND_ACK, resending",
                            extra={"command": command, "attempt": confirmation + 1, "timeout_s": timeout},
                        )
                        continue
                    return await self._final_ack(command, ack, queue)
            finally:
                del self._ack_queues[command]
        raise CommandTimeoutError(
            f"command {command}: no COMMAND_ACK after {attempts} attempts {timeout:g} s apart",
            command=command,
            result=None,
        )

    async def _final_ack(self, command: int, ack: CommandAck, queue: asyncio.Queue[CommandAck]) -> CommandAck:
        while ack.result == mavlink2.MAV_RESULT_IN_PROGRESS:
            try:
                async with asyncio.timeout(self._cfg.command_in_progress_timeout_s):
                    ack = await queue.get()
            except TimeoutError as err:
                raise CommandTimeoutError(
                    f"command {command}: IN_PROGRESS (at {ack.progress} %) but no final ack within "
                    f"{self._cfg.command_in_progress_timeout_s:g} s",
                    command=command,
                    result=ack.result,
                ) from err
        if ack.result != mavlink2.MAV_RESULT_ACCEPTED:
            name = mavlink2.enums["MAV_RESULT"].get(ack.result)
            raise CommandRejectedError(
                f"command {command} rejected: result {ack.result} ({name.name if name else 'unknown'})",
                command=command,
                result=ack.result,
            )
        return ack

    async def arm(self) -> CommandAck:
        return await self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))

    async def disarm(self, *, force: bool = False) -> CommandAck:
        """Disarm; ``force`` overrides PX4's landed check (only for an emergency on the ground)."""
        return await self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, (0.0, ARM_FORCE_MAGIC if force else 0.0))

    async def set_px4_mode(self, main_mode: int, sub_mode: int = 0) -> CommandAck:
        """MAV_CMD_DO_SET_MODE with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and PX4's custom main/sub mode."""
        return await self.command_long(
            MAV_CMD_DO_SET_MODE, (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main_mode), float(sub_mode))
        )

    async def set_offboard(self) -> CommandAck:
        """OFFBOARD (main mode 6). PX4 refuses unless setpoints already stream: start the streamer first."""
        return await self.set_px4_mode(Px4MainMode.OFFBOARD)

    async def hold(self) -> CommandAck:
        """AUTO.LOITER: the autopilot holds position on its own."""
        return await self.set_px4_mode(Px4MainMode.AUTO, Px4AutoSubMode.LOITER)

    async def land(self) -> CommandAck:
        """AUTO.LAND: the autopilot lands where it is."""
        return await self.set_px4_mode(Px4MainMode.AUTO, Px4AutoSubMode.LAND)

    async def takeoff(self, alt_amsl_m: float = math.nan) -> CommandAck:
        """MAV_CMD_NAV_TAKEOFF; NaN altitude lets PX4 use MIS_TAKEOFF_ALT."""
        nan = math.nan
        return await self.command_long(MAV_CMD_NAV_TAKEOFF, (-1.0, 0.0, 0.0, nan, nan, nan, alt_amsl_m))

    async def wait_heartbeat(self, timeout_s: float) -> Heartbeat:
        """The first autopilot HEARTBEAT (returns at once if one was already seen)."""
        try:
            async with asyncio.timeout(timeout_s):
                await self._heartbeat_seen.wait()
        except TimeoutError as err:
            raise CommandTimeoutError(
                f"no HEARTBEAT from system {self._cfg.target_system} within {timeout_s:g} s",
                command=0,
                result=None,
            ) from err
        hb = self.telemetry.heartbeat
        if hb is None:  # set only together with the heartbeat
            raise LinkClosedError("heartbeat event set without a heartbeat")
        return hb

    def heartbeat_age_s(self) -> float:
        return self.telemetry.heartbeat_age_s(self._clock.now_s())

    def report(self) -> dict[str, Any]:
        """Counters for the log and the landing report."""
        s = self.stats
        return {
            "packets_rx": s.packets_rx,
            "packets_tx": s.packets_tx,
            "malformed": s.malformed,
            "bad_signature": s.bad_signature,
            "rejected_values": s.rejected_values,
            "foreign": s.foreign_total,
            "unexpected_acks": s.unexpected_acks,
            "setpoints_tx": s.setpoints_tx,
            "heartbeats_tx": s.heartbeats_tx,
        }
