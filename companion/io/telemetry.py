"""Typed telemetry records decoded from the autopilot, and the timestamped telemetry buffer.

Times: ``t_s`` is the companion's monotonic clock (the injected :class:`~companion.core.clock.Clock`);
``t_boot_s`` is the autopilot's boot time (MAVLink ``time_boot_ms`` / ODOMETRY ``time_usec``). The
buffer maps boot time into the companion clock with a minimum-latency offset estimate, so camera
frames stamped in the autopilot's boot-time base (the SITL does that) can be matched with the
drone's state: ``buffer.boot_to_local_s(frame.t_capture_s)``.

The buffer keeps :class:`~companion.core.records.UavState` samples, one per attitude message
(ATTITUDE at 100 Hz on PX4's onboard link, or ODOMETRY), the position taken from the latest
LOCAL_POSITION_NED and moved along its velocity to the attitude's time (at most
``max_extrapolation_s``). Samples are kept in boot time and stamped into the companion clock
with the current offset when read, so the offset estimate settling never distorts the spacing
of the samples. The interpolation at a frame time is the vision stage's pure
``interpolate_uav_state(samples, t_s)``; the buffer hands it :meth:`TelemetryBuffer.samples_around`.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from companion.core.frames import Vec3
from companion.core.records import UavState
from companion.io.mavlink.px4 import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    Px4AutoSubMode,
    Px4MainMode,
)

__all__ = [
    "Attitude",
    "BatteryState",
    "BootClockOffset",
    "CommandAck",
    "DistanceReading",
    "ExtendedSysState",
    "GimbalAttitude",
    "Heartbeat",
    "IncomingCommand",
    "LandedState",
    "LocalPosition",
    "Odometry",
    "Px4AutoSubMode",
    "Px4MainMode",
    "StatusText",
    "TelemetryBuffer",
    "TelemetryRecord",
]

_REBOOT_JUMP_S = 1.0  # boot time running backwards by more than this: the autopilot rebooted


class LandedState(enum.IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True, kw_only=True, slots=True)
class Heartbeat:
    t_s: float
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def px4_main_mode(self) -> int:
        """Bits 16..23 of custom_mode (:class:`Px4MainMode`); 0 without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED."""
        if not self.base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return 0
        return (self.custom_mode >> 16) & 0xFF

    @property
    def px4_sub_mode(self) -> int:
        """Bits 24..31 of custom_mode (:class:`Px4AutoSubMode` when the main mode is AUTO)."""
        if not self.base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return 0
        return (self.custom_mode >> 24) & 0xFF

    @property
    def offboard(self) -> bool:
        return self.px4_main_mode == Px4MainMode.OFFBOARD


@dataclass(frozen=True, kw_only=True, slots=True)
class Attitude:
    t_s: float
    t_boot_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float


@dataclass(frozen=True, kw_only=True, slots=True)
class LocalPosition:
    t_s: float
    t_boot_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3


@dataclass(frozen=True, kw_only=True, slots=True)
class Odometry:
    """ODOMETRY in the local NED frame, velocity already rotated into NED."""

    t_s: float
    t_boot_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    yaw_rate_rad_s: float


@dataclass(frozen=True, kw_only=True, slots=True)
class GimbalAttitude:
    """GIMBAL_DEVICE_ATTITUDE_STATUS: the camera platform's attitude. Roll and pitch are to the
    horizon whatever the flags; ``yaw_rad`` is relative to North with ``yaw_in_earth_frame``, else to
    the vehicle's heading. ``failure_flags``: GIMBAL_DEVICE_ERROR_FLAGS as sent."""

    t_s: float
    t_boot_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    yaw_in_earth_frame: bool
    failure_flags: int


@dataclass(frozen=True, kw_only=True, slots=True)
class ExtendedSysState:
    t_s: float
    landed_state: LandedState


@dataclass(frozen=True, kw_only=True, slots=True)
class BatteryState:
    """From SYS_STATUS or BATTERY_STATUS; None where the autopilot does not know."""

    t_s: float
    voltage_v: float | None
    current_a: float | None
    remaining_frac: float | None


@dataclass(frozen=True, kw_only=True, slots=True)
class DistanceReading:
    t_s: float
    t_boot_s: float
    distance_m: float
    min_distance_m: float
    max_distance_m: float
    orientation: int  # MAV_SENSOR_ORIENTATION; 25 = PITCH_270 (down)


@dataclass(frozen=True, kw_only=True, slots=True)
class StatusText:
    t_s: float
    severity: int
    text: str


@dataclass(frozen=True, kw_only=True, slots=True)
class CommandAck:
    t_s: float
    command: int
    result: int
    progress: int


@dataclass(frozen=True, kw_only=True, slots=True)
class IncomingCommand:
    """A COMMAND_LONG addressed to the companion (our system and component id), received at ``t_s``.

    ``src_system``/``src_component`` name the sender (a ground station is usually 255/190); the
    COMMAND_ACK goes back to them. ``confirmation`` counts the sender's resends (0 first).
    """

    t_s: float
    src_system: int
    src_component: int
    command: int
    params: tuple[float, float, float, float, float, float, float]
    confirmation: int


TelemetryRecord = (
    Heartbeat
    | Attitude
    | LocalPosition
    | Odometry
    | GimbalAttitude
    | ExtendedSysState
    | BatteryState
    | DistanceReading
    | StatusText
    | CommandAck
)


class BootClockOffset:
    """Estimate ``offset_s`` with ``t_local ≈ t_boot + offset_s`` from message arrivals.

    Every arrival gives ``t_local_rx - t_boot_stamp = offset + latency`` with latency >= 0, so the
    minimum over a sliding window (``window_s`` of local time) is the offset plus the smallest
    latency seen — robust to delayed packets, following slow drift. O(1) amortised per sample (a
    monotonic deque). Boot time jumping backwards by more than a second (autopilot reboot) resets it.
    """

    def __init__(self, window_s: float) -> None:
        if not (math.isfinite(window_s) and window_s > 0.0):
            raise ValueError(f"offset window must be > 0 s, got {window_s!r}")
        self._window_s = window_s
        self._mins: deque[tuple[float, float]] = deque()  # (t_local_s, offset_s), offsets increasing
        self._last_boot_s = -math.inf
        self.resets = 0

    def observe(self, *, t_boot_s: float, t_local_s: float) -> None:
        if not (math.isfinite(t_boot_s) and math.isfinite(t_local_s)):
            return
        if t_boot_s < self._last_boot_s - _REBOOT_JUMP_S:
            self._mins.clear()
            self.resets += 1
        self._last_boot_s = t_boot_s
        offset = t_local_s - t_boot_s
        while self._mins and self._mins[-1][1] >= offset:
            self._mins.pop()
        self._mins.append((t_local_s, offset))
        while self._mins[0][0] < t_local_s - self._window_s:
            self._mins.popleft()

    @property
    def offset_s(self) -> float | None:
        """The current estimate, or None before the first timestamped message."""
        return self._mins[0][1] if self._mins else None


class TelemetryBuffer:
    """The latest telemetry of each kind and a time-ordered window of :class:`UavState` samples.

    Fed by the link (``add``) in the event loop; read by the app. Not thread-safe: executor jobs get
    copies (``samples_around`` returns a tuple).
    """

    def __init__(self, *, window_s: float, offset_window_s: float, max_extrapolation_s: float) -> None:
        self._window_s = window_s
        self._max_extrapolation_s = max_extrapolation_s
        self.clock_offset = BootClockOffset(offset_window_s)
        self._samples: deque[UavState] = deque()
        self.heartbeat: Heartbeat | None = None
        self.attitude: Attitude | None = None
        self.position: LocalPosition | None = None
        self.extended_sys_state: ExtendedSysState | None = None
        self.battery: BatteryState | None = None
        self.distance: DistanceReading | None = None
        self.status_texts: deque[StatusText] = deque(maxlen=32)
        self._gimbal: deque[GimbalAttitude] = deque()
        self.out_of_order = 0
        self._last_sample_rx_s = -math.inf

    # -- feeding -------------------------------------------------------------------------------
    def observe_boot_time(self, *, t_boot_s: float, t_local_s: float) -> None:
        """Feed the offset estimate (the link calls this for every message stamped in boot time)."""
        self.clock_offset.observe(t_boot_s=t_boot_s, t_local_s=t_local_s)

    def add(self, record: TelemetryRecord) -> None:
        if isinstance(record, Heartbeat):
            self.heartbeat = record
        elif isinstance(record, Attitude):
            self.attitude = record
            self._sample_from_attitude(record)
        elif isinstance(record, LocalPosition):
            self.position = record
        elif isinstance(record, Odometry):
            self.position = LocalPosition(
                t_s=record.t_s,
                t_boot_s=record.t_boot_s,
                pos_ned_m=record.pos_ned_m,
                vel_ned_m_s=record.vel_ned_m_s,
            )
            self._append(
                UavState(
                    t_s=record.t_boot_s,
                    pos_ned_m=record.pos_ned_m,
                    vel_ned_m_s=record.vel_ned_m_s,
                    roll_rad=record.roll_rad,
                    pitch_rad=record.pitch_rad,
                    yaw_rad=record.yaw_rad,
                    yaw_rate_rad_s=record.yaw_rate_rad_s,
                ),
                record.t_s,
            )
        elif isinstance(record, GimbalAttitude):
            self._add_gimbal(record)
        elif isinstance(record, ExtendedSysState):
            self.extended_sys_state = record
        elif isinstance(record, BatteryState):
            self.battery = record
        elif isinstance(record, DistanceReading):
            self.distance = record
        elif isinstance(record, StatusText):
            self.status_texts.append(record)
        # CommandAck is the link's business, not telemetry

    def _sample_from_attitude(self, att: Attitude) -> None:
        pos = self.position
        if pos is None:
            return
        dt = att.t_boot_s - pos.t_boot_s
        dt = min(max(dt, -self._max_extrapolation_s), self._max_extrapolation_s)
        p, v = pos.pos_ned_m, pos.vel_ned_m_s
        self._append(
            UavState(
                t_s=att.t_boot_s,
                pos_ned_m=(p[0] + v[0] * dt, p[1] + v[1] * dt, p[2] + v[2] * dt),
                vel_ned_m_s=v,
                roll_rad=att.roll_rad,
                pitch_rad=att.pitch_rad,
                yaw_rad=att.yaw_rad,
                yaw_rate_rad_s=att.yaw_rate_rad_s,
            ),
            att.t_s,
        )

    def _add_gimbal(self, att: GimbalAttitude) -> None:
        g = self._gimbal
        if g and att.t_boot_s <= g[-1].t_boot_s:
            if att.t_boot_s < g[-1].t_boot_s - _REBOOT_JUMP_S:
                g.clear()
            else:
                self.out_of_order += 1
                return
        g.append(att)
        while g[0].t_boot_s < att.t_boot_s - self._window_s:
            g.popleft()

    def _append(self, state: UavState, rx_s: float) -> None:
        """Store a sample stamped in boot time (``state.t_s`` is boot seconds here)."""
        if self._samples and state.t_s <= self._samples[-1].t_s:
            if state.t_s < self._samples[-1].t_s - _REBOOT_JUMP_S:
                self._samples.clear()  # a new time base (autopilot reboot): the old history is void
            else:
                self.out_of_order += 1
                return
        self._samples.append(state)
        self._last_sample_rx_s = rx_s
        horizon = state.t_s - self._window_s
        while self._samples[0].t_s < horizon:
            self._samples.popleft()

    # -- reading -------------------------------------------------------------------------------
    def boot_to_local_s(self, t_boot_s: float) -> float:
        """An autopilot boot time in the companion clock. Before any estimate: the boot time itself."""
        offset = self.clock_offset.offset_s
        return t_boot_s if offset is None else t_boot_s + offset

    def local_to_boot_s(self, t_local_s: float) -> float | None:
        """A companion-clock time in the autopilot's boot time; None before any estimate."""
        offset = self.clock_offset.offset_s
        return None if offset is None else t_local_s - offset

    def _to_local(self, state: UavState) -> UavState:
        return dataclasses.replace(state, t_s=self.boot_to_local_s(state.t_s))

    def latest_state(self) -> UavState | None:
        """The newest sample (companion clock), or None before the first attitude + position pair."""
        return self._to_local(self._samples[-1]) if self._samples else None

    def samples(self) -> tuple[UavState, ...]:
        """Every sample in the window, oldest first, stamped in the companion clock."""
        return tuple(self._to_local(s) for s in self._samples)

    def samples_around(self, t_s: float, span_s: float = 0.25) -> tuple[UavState, ...]:
        """Samples with ``t_s - span_s <= sample.t_s <= t_s + span_s`` plus one on each side of that
        interval when there is one, oldest first: what ``interpolate_uav_state(samples, t_s)`` needs."""
        items: Sequence[UavState] = self._samples
        t_boot_s = t_s - (self.boot_to_local_s(0.0))
        lo = max(0, _bisect_t(items, t_boot_s - span_s) - 1)
        hi = min(len(items), _bisect_t(items, t_boot_s + span_s, right=True) + 1)
        return tuple(self._to_local(items[i]) for i in range(lo, hi))

    def gimbal_tilt_at(self, t_s: float, max_gap_s: float) -> tuple[float, float] | None:
        """The camera platform's (roll, pitch) to the horizon at companion time ``t_s``, linear
        between the two gimbal reports around it when they are at most ``max_gap_s`` apart, else the
        nearest report when it is within ``max_gap_s / 2``; None without one (no gimbal, a stalled
        stream, or a time outside the window)."""
        g = self._gimbal
        if not g:
            return None
        t_boot_s = t_s - self.boot_to_local_s(0.0)
        lo, hi = 0, len(g)
        while lo < hi:  # first report at or after t
            mid = (lo + hi) // 2
            if g[mid].t_boot_s < t_boot_s:
                lo = mid + 1
            else:
                hi = mid
        after = g[lo] if lo < len(g) else None
        before = g[lo - 1] if lo > 0 else None
        if before is not None and after is not None and after.t_boot_s - before.t_boot_s <= max_gap_s:
            span = after.t_boot_s - before.t_boot_s
            f = 0.0 if span <= 0.0 else (t_boot_s - before.t_boot_s) / span
            return (
                before.roll_rad + f * (after.roll_rad - before.roll_rad),
                before.pitch_rad + f * (after.pitch_rad - before.pitch_rad),
            )
        near = min((a for a in (before, after) if a is not None), key=lambda a: abs(a.t_boot_s - t_boot_s))
        if abs(near.t_boot_s - t_boot_s) <= 0.5 * max_gap_s:
            return near.roll_rad, near.pitch_rad
        return None

    def state_age_s(self, now_s: float) -> float:
        """Seconds since the message that made the newest sample arrived (inf before any).

        Arrival time, not the sample's own stamp: this is the link's freshness, and an autopilot
        (or SITL) whose clock runs late relative to ours must not read as a lost link.
        """
        return now_s - self._last_sample_rx_s

    def heartbeat_age_s(self, now_s: float) -> float:
        """Seconds since the last HEARTBEAT arrived (inf before any)."""
        return math.inf if self.heartbeat is None else now_s - self.heartbeat.t_s

    @property
    def landed_state(self) -> LandedState:
        ess = self.extended_sys_state
        return LandedState.UNDEFINED if ess is None else ess.landed_state


def _bisect_t(items: Sequence[UavState], t_s: float, *, right: bool = False) -> int:
    lo, hi = 0, len(items)
    while lo < hi:
        mid = (lo + hi) // 2
        t_mid = items[mid].t_s
        if t_mid < t_s or (right and t_mid == t_s):
            lo = mid + 1
        else:
            hi = mid
    return lo
