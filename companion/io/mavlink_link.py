"""The companion's MAVLink 2 link to the autopilot (PX4 conventions), on asyncio.

Encoding, decoding and signing are the shared :mod:`companion.io.mavlink` (the SITL uses the
same); this module is the companion's role on top of it. The link

- sends our HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER, component 191) at ``[link] heartbeat_rate_hz``,
  timed by the injected clock (:meth:`MavlinkLink.run_heartbeat`);
- speaks the command protocol: COMMAND_LONG, wait for COMMAND_ACK (``command_timeout_s``), resend
  with an incremented ``confirmation`` up to ``command_retries`` times, keep waiting after
  MAV_RESULT_IN_PROGRESS (``command_in_progress_timeout_s``); one command in flight at a time;
- decodes HEARTBEAT, ATTITUDE, LOCAL_POSITION_NED, ODOMETRY, EXTENDED_SYS_STATE, SYS_STATUS,
  BATTERY_STATUS, DISTANCE_SENSOR, STATUSTEXT, GIMBAL_DEVICE_ATTITUDE_STATUS and COMMAND_ACK into
  the typed records of :mod:`companion.io.telemetry` and feeds the
  :class:`~companion.io.telemetry.TelemetryBuffer`;
- ignores (and counts) packets from any system/component but the autopilot's (a gimbal's attitude
  also from another component of the autopilot's system: a MAVLink gimbal device), malformed bytes,
  bad signatures and non-finite values; nothing a peer sends can raise out of the receive path;
- on UDP, acts on nothing before the autopilot's HEARTBEAT (``target_system``/``target_component``)
  has locked the transport to its sender; other senders are then dropped unread
  (:mod:`companion.io.transports`);
- signs outgoing packets (MAVLink 2 signing) with the key from ``signing_key_hex`` or
  ``signing_key_file`` (PX4's SD-card layout; the last timestamp is written back on close), and
  then rejects unsigned, badly signed and replayed input (unsigned only with ``accept_unsigned``);
- talks to the ground station through the autopilot: STATUSTEXT (chunked past 50 bytes),
  NAMED_VALUE_FLOAT and LANDING_TARGET out; COMMAND_LONG addressed to our system and component in
  (:meth:`MavlinkLink.commands`, answered with :meth:`MavlinkLink.answer_command`). The engage
  command is ``MAV_CMD_USER_1`` (31010, :data:`MAV_CMD_ENGAGE`): param1 1 engages, 0 releases.

Command timeouts run on the event loop's monotonic clock (``asyncio.timeout``); the heartbeat
rate and every age the mission reads use the injected clock.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from companion.config.sections.link import LinkConfig
from companion.core.clock import Clock
from companion.core.frames import Vec3, rotation_ned_from_body
from companion.core.records import PadPoseInCamera, VelocitySetpoint
from companion.io.errors import (
    CommandRejectedError,
    CommandTimeoutError,
    LinkClosedError,
    LinkError,
    SigningKeyError,
)
from companion.io.mavlink import (
    ARM_FORCE_MAGIC,
    MAV_CMD_ENGAGE,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    TYPE_MASK_VELOCITY_YAW_RATE,
    MavlinkCodec,
    load_signing_key,
    parse_signing_key,
    write_key_file,
)
from companion.io.mavlink.signing import SigningKey
from companion.io.telemetry import (
    Attitude,
    BatteryState,
    CommandAck,
    DistanceReading,
    ExtendedSysState,
    GimbalAttitude,
    Heartbeat,
    IncomingCommand,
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
    "MAV_CMD_ENGAGE",
    "STATUSTEXT_CHUNK_BYTES",
    "STATUSTEXT_MAX_CHUNKS",
    "TYPE_MASK_VELOCITY_YAW_RATE",
    "LandingTarget",
    "LinkStats",
    "MavlinkCodec",
    "MavlinkLink",
    "decode_message",
    "landing_target_from_pad_pose",
    "link_config_problems",
    "parse_signing_key",
    "statustext_chunks",
]

_log = logging.getLogger(__name__)

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_NAV_TAKEOFF = 22
_UINT16_MAX = 65535
STATUSTEXT_CHUNK_BYTES = 50  # STATUSTEXT.text is char[50]
STATUSTEXT_MAX_CHUNKS = 8  # longer texts are cut (with "...") rather than flooding the link
NAMED_VALUE_NAME_BYTES = 10  # NAMED_VALUE_FLOAT.name is char[10]
COMMAND_QUEUE_SIZE = 32  # incoming commands a slow consumer may fall behind by


class _DecodeRejectedError(ValueError):
    """A well-formed packet whose values we refuse (non-finite, out of range)."""


def statustext_chunks(text: str) -> list[bytes]:
    """The STATUSTEXT ``text`` fields that carry ``text`` (UTF-8), each at most 50 bytes.

    MAVLink 2 rules: a text that fits one field goes out alone with ``id`` 0; a longer one in
    chunks sharing one non-zero ``id``, ``chunk_seq`` 0, 1, ..., and the receiver takes a NUL (a
    field shorter than 50 bytes) as the last chunk, so a text filling its last chunk exactly gets
    one more, empty, chunk. Chunks are cut at character boundaries. NUL characters are dropped
    (they would end the text early); a text needing more than :data:`STATUSTEXT_MAX_CHUNKS`
    chunks is cut and ends in ``...``.
    """
    data = text.replace("\x00", "").encode("utf-8", errors="replace")
    chunks: list[bytes] = []
    start = 0
    while start < len(data):
        end = min(start + STATUSTEXT_CHUNK_BYTES, len(data))
        while end < len(data) and end > start + 1 and (data[end] & 0xC0) == 0x80:
            end -= 1  # never split a UTF-8 sequence
        chunks.append(data[start:end])
        start = end
    if len(chunks) <= 1:
        return chunks or [b""]
    if len(chunks[-1]) == STATUSTEXT_CHUNK_BYTES:
        chunks.append(b"")
    if len(chunks) > STATUSTEXT_MAX_CHUNKS:
        chunks = chunks[:STATUSTEXT_MAX_CHUNKS]
        last = chunks[-1][: STATUSTEXT_CHUNK_BYTES - 4].decode("utf-8", errors="ignore")  # no cut character
        chunks[-1] = last.encode("utf-8") + b"..."
    return chunks


@dataclass(frozen=True, kw_only=True, slots=True)
class LandingTarget:
    """One LANDING_TARGET for PX4's precision landing, from a pad detection.

    ``t_s`` is the frame's capture time (companion clock). ``angle_x_rad``/``angle_y_rad`` are the
    pad's offset from the image centre along the camera's x (right) and y (down) axes,
    ``distance_m`` camera to pad, ``size_x_rad``/``size_y_rad`` its angular size (0 unknown).
    ``pos_ned_m`` is the pad in the autopilot's MAV_FRAME_LOCAL_NED (None: position_valid 0);
    ``q_ned_pad_wxyz`` its orientation (None: the zero quaternion MAVLink reads as unknown).
    """

    t_s: float
    angle_x_rad: float
    angle_y_rad: float
    distance_m: float
    size_x_rad: float = 0.0
    size_y_rad: float = 0.0
    pos_ned_m: Vec3 | None = None
    q_ned_pad_wxyz: tuple[float, float, float, float] | None = None
    target_num: int = 0

    def values(self) -> tuple[float, ...]:
        """Every float field, for the finiteness check before sending."""
        pos = self.pos_ned_m or (0.0, 0.0, 0.0)
        q = self.q_ned_pad_wxyz or (0.0, 0.0, 0.0, 0.0)
        angles = (self.angle_x_rad, self.angle_y_rad, self.size_x_rad, self.size_y_rad)
        return (self.t_s, self.distance_m, *angles, *pos, *q)


def landing_target_from_pad_pose(
    pose: PadPoseInCamera,
    *,
    pos_ned_m: Vec3 | None = None,
    pad_size_m: float = 0.0,
    q_ned_pad_wxyz: tuple[float, float, float, float] | None = None,
) -> LandingTarget:
    """The LANDING_TARGET of a pad pose in the camera frame (OpenCV axes: x right, y down, z out).

    angle_x = atan2(t_x, t_z), angle_y = atan2(t_y, t_z), distance = |t|, angular size
    2 atan(pad_size_m / (2 distance)). ``pos_ned_m`` (the fused pad position in local NED) makes
    the target position-valid, which is what PX4's landing-target estimator uses. Raises
    ValueError for a pose not in front of the camera (t_z <= 0).
    """
    tx, ty, tz = pose.t_cam_pad_m
    if not tz > 0.0:
        raise ValueError(f"pad at t_z={tz!r} m is not in front of the camera")
    distance_m = math.sqrt(tx * tx + ty * ty + tz * tz)
    size_rad = 2.0 * math.atan(pad_size_m / (2.0 * distance_m)) if pad_size_m > 0.0 else 0.0
    return LandingTarget(
        t_s=pose.t_s,
        angle_x_rad=math.atan2(tx, tz),
        angle_y_rad=math.atan2(ty, tz),
        distance_m=distance_m,
        size_x_rad=size_rad,
        size_y_rad=size_rad,
        pos_ned_m=pos_ned_m,
        q_ned_pad_wxyz=q_ned_pad_wxyz,
    )


class CommandStream:
    """The COMMAND_LONGs addressed to the companion, as an async iterator (``async for cmd in ...``).

    Registered when :meth:`MavlinkLink.commands` returns it, so nothing received after that call is
    missed; ``close()`` (or leaving ``with``) unregisters it. A consumer that falls
    :data:`COMMAND_QUEUE_SIZE` commands behind has the newest answered TEMPORARILY_REJECTED.
    """

    def __init__(self, registry: list[CommandStream]) -> None:
        self._registry = registry
        self._queue: asyncio.Queue[IncomingCommand] = asyncio.Queue(maxsize=COMMAND_QUEUE_SIZE)
        registry.append(self)

    def offer(self, cmd: IncomingCommand) -> bool:
        """Queue ``cmd``; False when the queue is full."""
        try:
            self._queue.put_nowait(cmd)
        except asyncio.QueueFull:
            return False
        return True

    def close(self) -> None:
        if self in self._registry:
            self._registry.remove(self)

    def __aiter__(self) -> CommandStream:
        return self

    async def __anext__(self) -> IncomingCommand:
        return await self._queue.get()

    def __enter__(self) -> CommandStream:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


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
    before_lock: int = 0  # messages seen before the autopilot's HEARTBEAT locked a UDP peer
    statustexts_tx: int = 0
    named_values_tx: int = 0
    landing_targets_tx: int = 0
    not_sent: int = 0  # outgoing ground-station values refused (non-finite, bad name)
    commands_rx: int = 0
    commands_not_for_us: int = 0
    commands_unanswered: int = 0  # answered UNSUPPORTED (no consumer) or TEMPORARILY_REJECTED (full)
    acks_tx: int = 0
    foreign: Counter[tuple[int, int]] = field(default_factory=Counter)
    by_type: Counter[str] = field(default_factory=Counter)

    @property
    def foreign_total(self) -> int:
        return sum(self.foreign.values())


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


def _decode_gimbal_device_attitude_status(msg: Any, t_s: float) -> GimbalAttitude:
    _finite(*msg.q)
    roll, pitch, yaw = _euler_from_quaternion(msg.q)
    flags = int(msg.flags)
    earth = bool(flags & mavlink2.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME) or (
        not flags & mavlink2.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
        and bool(flags & mavlink2.GIMBAL_DEVICE_FLAGS_YAW_LOCK)
    )
    return GimbalAttitude(
        t_s=t_s,
        t_boot_s=msg.time_boot_ms * 1e-3,
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        yaw_in_earth_frame=earth,
        failure_flags=int(msg.failure_flags),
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
    "GIMBAL_DEVICE_ATTITUDE_STATUS": _decode_gimbal_device_attitude_status,
    "SYS_STATUS": _decode_sys_status,
    "BATTERY_STATUS": _decode_battery_status,
    "DISTANCE_SENSOR": _decode_distance_sensor,
    "STATUSTEXT": _decode_statustext,
    "COMMAND_ACK": _decode_command_ack,
}


def link_config_problems(cfg: LinkConfig) -> list[str]:
    """What ``zerotilt run`` would refuse in ``[link]``, one line per problem naming the key: the
    URL, the UDP peer, the signing key (hex or file). Opens nothing but the key file."""
    from companion.io.transports import make_transport

    problems: list[str] = []
    try:
        make_transport(cfg.url, udp_peer=cfg.udp_peer)
    except LinkError as err:
        problems.append(f"link.url / link.udp_peer: {err}")
    try:
        load_signing_key(key_hex=cfg.signing_key_hex, key_file=cfg.signing_key_file)
    except SigningKeyError as err:
        problems.append(f"link.signing_key_hex / link.signing_key_file: {err}")
    return problems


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
            signing_key=load_signing_key(key_hex=cfg.signing_key_hex, key_file=cfg.signing_key_file),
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
        self._command_streams: list[CommandStream] = []
        self._statustext_id = 0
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
        """Close the transport; with a signing key file, store the next signing timestamp in it
        (PX4 does the same), so a restart with a clock behind never reuses a timestamp."""
        self._open = False
        self._transport.close()
        signing = self._codec.signing
        if signing is not None and self._cfg.signing_key_file:
            try:
                write_key_file(
                    self._cfg.signing_key_file, SigningKey(secret=signing.secret, timestamp=signing.timestamp)
                )
            except SigningKeyError as err:
                _log.warning("signing timestamp not stored", extra={"error": str(err)})

    @property
    def transport(self) -> Transport:
        return self._transport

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
        if not self._transport.peer_locked:
            if not any(self._from_autopilot(m) and m.get_type() == "HEARTBEAT" for m in messages):
                self.stats.before_lock += len(messages)  # not our autopilot (yet): look, do not act
                return
            self._transport.lock_peer()
        for msg in messages:
            self._on_message(msg, t_s)

    def _from_autopilot(self, msg: Any) -> bool:
        cfg = self._cfg
        if msg.get_srcSystem() != cfg.target_system:
            return False
        return bool(
            cfg.target_component == 0
            or msg.get_srcComponent() == cfg.target_component
            or msg.get_type() == "GIMBAL_DEVICE_ATTITUDE_STATUS"  # a gimbal device of the vehicle
        )

    def _on_message(self, msg: Any, t_s: float) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.get_type() == "COMMAND_LONG":
            self._on_command(msg, src, t_s)  # from the ground station too (forwarded by the autopilot)
            return
        if not self._from_autopilot(msg):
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

    def _on_command(self, msg: Any, src: tuple[int, int], t_s: float) -> None:
        if (msg.target_system, msg.target_component) != (self._cfg.system_id, self._cfg.component_id):
            self.stats.commands_not_for_us += 1  # broadcasts and the autopilot's own are not ours to ack
            return
        self.stats.commands_rx += 1
        try:
            params = tuple(float(getattr(msg, f"param{i}")) for i in range(1, 8))
            cmd = IncomingCommand(
                t_s=t_s,
                src_system=src[0],
                src_component=src[1],
                command=int(msg.command),
                params=(params[0], params[1], params[2], params[3], params[4], params[5], params[6]),
                confirmation=int(msg.confirmation),
            )
        except (AttributeError, TypeError, ValueError) as err:
            self.stats.rejected_values += 1
            _log.debug("COMMAND_LONG rejected", extra={"error": str(err)})
            return
        delivered = [stream.offer(cmd) for stream in tuple(self._command_streams)]
        if not delivered:
            self.stats.commands_unanswered += 1
            self.answer_command(cmd, mavlink2.MAV_RESULT_UNSUPPORTED)
        elif not any(delivered):
            self.stats.commands_unanswered += 1
            self.answer_command(cmd, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED)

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

    # -- to the ground station ----------------------------------------------------------------
    def send_statustext(self, severity: int, text: str) -> int:
        """STATUSTEXT ``text`` at MAV_SEVERITY ``severity`` (0 EMERGENCY .. 7 DEBUG); the number of
        packets sent (several for a text over 50 bytes, see :func:`statustext_chunks`).

        Raises ValueError for a severity outside 0..7. No rate limit here: the caller decides how
        often (PX4 forwards every STATUSTEXT to the ground station).
        """
        self._require_open()
        if not 0 <= severity <= mavlink2.MAV_SEVERITY_DEBUG:
            raise ValueError(f"STATUSTEXT severity {severity!r} outside 0..7 (MAV_SEVERITY)")
        chunks = statustext_chunks(text)
        text_id = 0
        if len(chunks) > 1:
            self._statustext_id = self._statustext_id % _UINT16_MAX + 1  # 1..65535, 0 means unchunked
            text_id = self._statustext_id
        for seq, chunk in enumerate(chunks):
            self._codec.send(self._codec.mav.statustext_encode(severity, chunk, text_id, seq))
        self.stats.statustexts_tx += 1
        return len(chunks)

    def send_named_value_float(self, name: str, value: float) -> bool:
        """NAMED_VALUE_FLOAT ``name`` (ASCII, at most 10 characters) = ``value``, stamped with the
        link's time since start. False (counted in ``not_sent``) for a non-finite value.

        Raises ValueError for a name that is empty, not ASCII or longer than 10 characters.
        """
        self._require_open()
        if not (0 < len(name) <= NAMED_VALUE_NAME_BYTES and name.isascii()):
            raise ValueError(f"NAMED_VALUE_FLOAT name {name!r} must be 1..10 ASCII characters")
        if not math.isfinite(value):
            self.stats.not_sent += 1
            return False
        self._codec.send(
            self._codec.mav.named_value_float_encode(self._time_boot_ms(), name.encode("ascii"), float(value))
        )
        self.stats.named_values_tx += 1
        return True

    def send_landing_target(self, target: LandingTarget) -> bool:
        """LANDING_TARGET (type VISION_FIDUCIAL; frame MAV_FRAME_LOCAL_NED, position_valid when
        ``target.pos_ned_m`` is set). ``time_usec`` is the capture time in the autopilot's boot
        time (the telemetry's clock-offset estimate; the companion clock before the first
        estimate). False (counted in ``not_sent``) for a non-finite field.
        """
        self._require_open()
        if not all(math.isfinite(v) for v in target.values()):
            self.stats.not_sent += 1
            return False
        t_boot_s = self.telemetry.local_to_boot_s(target.t_s)
        t_usec = max(0, round((target.t_s if t_boot_s is None else t_boot_s) * 1e6))
        pos = target.pos_ned_m or (0.0, 0.0, 0.0)
        q = target.q_ned_pad_wxyz or (0.0, 0.0, 0.0, 0.0)
        self._codec.send(
            self._codec.mav.landing_target_encode(
                t_usec,
                target.target_num,
                mavlink2.MAV_FRAME_LOCAL_NED,
                target.angle_x_rad,
                target.angle_y_rad,
                target.distance_m,
                target.size_x_rad,
                target.size_y_rad,
                pos[0],
                pos[1],
                pos[2],
                list(q),
                mavlink2.LANDING_TARGET_TYPE_VISION_FIDUCIAL,
                1 if target.pos_ned_m is not None else 0,
            )
        )
        self.stats.landing_targets_tx += 1
        return True

    def commands(self) -> CommandStream:
        """The stream of COMMAND_LONGs addressed to us (``target_system``/``target_component`` equal
        to our ``system_id``/``component_id``), from any sender the link accepts. Each must be
        answered with :meth:`answer_command`. While no stream is open the link answers them
        MAV_RESULT_UNSUPPORTED itself, as MAVLink's command protocol asks of a component.
        """
        return CommandStream(self._command_streams)

    def answer_command(
        self, cmd: IncomingCommand, result: int, *, progress: int = 0, result_param2: int = 0
    ) -> None:
        """COMMAND_ACK for ``cmd`` to its sender. ``result`` is a MAV_RESULT; ``progress`` (0..100)
        matters with MAV_RESULT_IN_PROGRESS. Raises ValueError for an unknown result."""
        self._require_open()
        if result not in mavlink2.enums["MAV_RESULT"] or result == mavlink2.MAV_RESULT_ENUM_END:
            raise ValueError(f"COMMAND_ACK result {result!r} is not a MAV_RESULT")
        self._codec.send(
            self._codec.mav.command_ack_encode(
                cmd.command,
                result,
                min(max(progress, 0), 255),
                result_param2,
                cmd.src_system,
                cmd.src_component,
            )
        )
        self.stats.acks_tx += 1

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
            "replayed": self._codec.counters.replayed,
            "strays": self._transport.stats.strays,
            "before_lock": s.before_lock,
            "unsigned_rejected": self._codec.counters.unsigned,
            "mavlink1_dropped": self._codec.counters.mavlink1,
            "unexpected_acks": s.unexpected_acks,
            "setpoints_tx": s.setpoints_tx,
            "heartbeats_tx": s.heartbeats_tx,
            "statustexts_tx": s.statustexts_tx,
            "named_values_tx": s.named_values_tx,
            "landing_targets_tx": s.landing_targets_tx,
            "not_sent": s.not_sent,
            "commands_rx": s.commands_rx,
            "acks_tx": s.acks_tx,
        }
