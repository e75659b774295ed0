"""The mission state machine's records: one input per tick, the state it keeps, what it asks for.

The input is plain fields the app fills from the link's telemetry, the vision stage, the wave
estimator's health and the MPC's status, so the mission depends on none of those packages.
Ages are seconds on the companion clock (``math.inf`` when the thing never happened).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from companion.core.mission.errors import MissionInputError
from companion.core.records import UavState

__all__ = [
    "Landed",
    "MissionCommand",
    "MissionInput",
    "MissionState",
    "MissionStatus",
    "MissionStep",
    "ModeRequest",
    "MpcHealth",
    "Outcome",
    "Reference",
    "Transition",
]


class MissionState(enum.Enum):
    PREFLIGHT = "preflight"  # waiting for link, telemetry and frames
    STANDBY = "standby"  # waiting for the operator to engage (pilot's OFFBOARD switch or a command)
    TAKEOFF = "takeoff"  # armed in OFFBOARD, climbing to takeoff_alt_m
    SEARCH = "search"  # climbing (up to search_alt_max_m) until the pad is seen
    ALIGN = "align"  # tracking the pad at hover_height_m until centred and slow
    GATHER = "gather"  # hovering over the pad until the deck predictor is confident
    LAND = "land"  # MPC-NE descent with J2 on
    REACQUIRE = "reacquire"  # pad lost during descent: climbing back (resumes LAND once it is steady)
    TOUCHDOWN = "touchdown"  # contact reported: pressing down until it is confirmed
    DISARM = "disarm"  # touchdown confirmed: asking to disarm
    HOLD = "hold"  # MPC overrun/exception: zero velocity until it is healthy again
    LAND_NOW = "land_now"  # low battery: the autopilot lands where it is
    DONE = "done"  # terminal: disarmed after a landing
    FAILSAFE = "failsafe"  # terminal: link lost, the autopilot's failsafe acts, we command nothing
    ABORTED = "aborted"  # terminal: retries exhausted or a timeout; the autopilot holds
    RELINQUISHED = "relinquished"  # terminal: the autopilot left OFFBOARD (pilot); we command nothing

    @property
    def terminal(self) -> bool:
        return self in _TERMINAL

    @property
    def commanding(self) -> bool:
        """The companion steers the vehicle in this state (it has been engaged)."""
        return self in _COMMANDING


_COMMANDING = frozenset(
    {
        MissionState.TAKEOFF,
        MissionState.SEARCH,
        MissionState.ALIGN,
        MissionState.GATHER,
        MissionState.LAND,
        MissionState.REACQUIRE,
        MissionState.TOUCHDOWN,
        MissionState.DISARM,
        MissionState.HOLD,
    }
)
_TERMINAL = frozenset(
    {MissionState.DONE, MissionState.FAILSAFE, MissionState.ABORTED, MissionState.RELINQUISHED}
)


class Landed(enum.Enum):
    """The autopilot's landed state, reduced (MAV_LANDED_STATE ON_GROUND / IN_AIR+TAKEOFF+LANDING)."""

    UNKNOWN = "unknown"
    ON_GROUND = "on_ground"
    IN_AIR = "in_air"

    @classmethod
    def from_mav_landed_state(cls, value: int) -> Landed:
        """Reduce a MAV_LANDED_STATE value (EXTENDED_SYS_STATE.landed_state): 1 ON_GROUND; 2 IN_AIR,
        3 TAKEOFF, 4 LANDING are in the air; anything else (0 UNDEFINED, unknown values) is UNKNOWN."""
        if value == 1:
            return cls.ON_GROUND
        if value in (2, 3, 4):
            return cls.IN_AIR
        return cls.UNKNOWN


class MpcHealth(enum.Enum):
    OK = "ok"  # the last iteration finished within budget
    IDLE = "idle"  # the MPC has not been asked to run (no pad, not tracking)
    OVERRUN = "overrun"  # the last iteration exceeded its budget
    FAILED = "failed"  # the last iteration raised or returned no solution


class Reference(enum.Enum):
    """What the app streams to the autopilot."""

    NONE = "none"  # nothing: the stream is stopped
    STOP = "stop"  # zero velocity, zero yaw rate (VelocitySetpoint.hold_at)
    CLIMB = "climb"  # straight up at ``climb_rate_m_s``
    TRACK_PAD = "track_pad"  # MPC, J1 only: over the pad at ``height_above_pad_m``
    LAND_ON_PAD = "land_on_pad"  # MPC with J2 (``j2_enabled``): descend, touch down when level;
    # with J2 off it tracks ``height_above_pad_m`` (the waiting height, or 0 to land now)
    PRESS_DOWN = "press_down"  # straight down at ``descent_rate_m_s`` (after contact)


class ModeRequest(enum.Enum):
    """The autopilot mode the mission wants; the app reconciles it with the HEARTBEAT's mode."""

    NONE = "none"  # do not command a mode
    OFFBOARD = "offboard"
    HOLD = "hold"  # AUTO.LOITER
    LAND = "land"  # AUTO.LAND


class Outcome(enum.Enum):
    NONE = "none"
    LANDED = "landed"
    EMERGENCY_LANDED = "emergency_landed"
    FAILSAFE = "failsafe"
    ABORTED = "aborted"
    RELINQUISHED = "relinquished"


def _finite_or_inf_age(name: str, value: float) -> None:
    if math.isnan(value) or value < 0.0:
        raise MissionInputError(f"MissionInput.{name} must be >= 0 s (inf for never), got {value!r}")


def _finite_non_negative(name: str, value: float, unit: str = "") -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise MissionInputError(f"MissionInput.{name} must be finite and >= 0{unit}, got {value!r}")


_OPTIONAL_FINITE = (
    "height_above_pad_m",
    "pad_offset_horiz_m",
    "pad_rel_speed_horiz_m_s",
    "height_above_deck_mean_m",
)


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionInput:
    """Everything one tick of the mission looks at.

    ``heartbeat_age_s``: since the autopilot's last HEARTBEAT; ``telemetry_age_s``: since the newest
    UavState sample; ``frame_age_s``: since the last camera frame arrived; ``pad_obs_age_s``: since
    the last frame in which the pad was found. ``height_above_pad_m`` (up positive),
    ``pad_offset_horiz_m`` and ``pad_rel_speed_horiz_m_s`` come from the latest pad observation
    (None when there is none); ``pad_offset_horiz_m`` is measured from where the drone holds over
    the pad (the pad itself, or with ``wind.upwind_hold`` the point upwind of it). ``uav`` is the
    newest UavState (NED, so altitude is ``-z``).
    ``mpc_consecutive_overruns`` counts the MPC iterations in a row over budget.
    ``battery_frac`` is the remaining charge in [0, 1] (None: unknown). ``engage_count`` and
    ``release_count`` count the operator's engage and release commands so far (a new one is a
    count above the status's ``engages_seen``/``releases_seen``). ``heave_std_m``: the standard
    deviation of the observed pad height over the last ``mission.heave_window_s`` (0: unknown or a
    still deck), measured over ``heave_observed_s`` of observations so far;
    ``height_above_deck_mean_m``: the drone's height above that window's mean pad height (None
    without one), the height the waiting states hold.
    ``approach_offset_ne_m``: where the approach from downwind comes in from, relative to the pad
    (north, east; m), when one is wanted (None: in light air or with the approach off);
    ``uav_from_pad_ne_m``: the drone's horizontal position relative to the pad's filtered one.
    ``drift_allowance_m``: how much further than ``land_offset_max_m`` LAND lets the drone drift (the
    wind's allowance, :func:`companion.core.control.disturbance.drift_allowance_m`).
    ``pad_lost_grace_s``: how long a pad loss may last now before ALIGN, GATHER or LAND give up on it,
    when longer than their configured limits (0: those limits; ``wind.lean_ride_out_s`` while the
    filtered pad lies outside the camera's image at the drone's attitude).
    """

    t_s: float
    heartbeat_age_s: float
    telemetry_age_s: float
    frame_age_s: float
    uav: UavState | None
    armed: bool
    offboard: bool
    landed: Landed
    pad_obs_age_s: float
    height_above_pad_m: float | None = None
    pad_offset_horiz_m: float | None = None
    pad_rel_speed_horiz_m_s: float | None = None
    predictor_confident: bool = False
    predictor_skill_rad: float = math.inf
    mpc: MpcHealth = MpcHealth.IDLE
    mpc_consecutive_overruns: int = 0
    battery_frac: float | None = None
    engage_count: int = 0
    release_count: int = 0
    heave_std_m: float = 0.0
    heave_observed_s: float = 0.0
    height_above_deck_mean_m: float | None = None
    approach_offset_ne_m: tuple[float, float] | None = None
    uav_from_pad_ne_m: tuple[float, float] | None = None
    drift_allowance_m: float = 0.0
    pad_lost_grace_s: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.t_s):
            raise MissionInputError(f"MissionInput.t_s must be finite, got {self.t_s!r}")
        for name in ("heartbeat_age_s", "telemetry_age_s", "frame_age_s", "pad_obs_age_s"):
            _finite_or_inf_age(name, getattr(self, name))
        _finite_non_negative("heave_observed_s", self.heave_observed_s, " s")
        _finite_non_negative("heave_std_m", self.heave_std_m)
        _finite_non_negative("drift_allowance_m", self.drift_allowance_m)
        _finite_non_negative("pad_lost_grace_s", self.pad_lost_grace_s, " s")
        for name in _OPTIONAL_FINITE:
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise MissionInputError(f"MissionInput.{name} must be finite or None, got {value!r}")
        for name in ("approach_offset_ne_m", "uav_from_pad_ne_m"):
            vec = getattr(self, name)
            if vec is not None and not all(math.isfinite(v) for v in vec):
                raise MissionInputError(f"MissionInput.{name} must be finite or None, got {vec!r}")
        if math.isnan(self.predictor_skill_rad):
            raise MissionInputError("MissionInput.predictor_skill_rad is NaN (use inf for unknown)")
        if self.battery_frac is not None and not 0.0 <= self.battery_frac <= 1.0:
            raise MissionInputError(f"MissionInput.battery_frac must be in [0, 1], got {self.battery_frac!r}")
        if self.mpc_consecutive_overruns < 0:
            raise MissionInputError(
                f"MissionInput.mpc_consecutive_overruns must be >= 0, got {self.mpc_consecutive_overruns}"
            )

    @property
    def alt_m(self) -> float | None:
        """Altitude above the local origin (home), m, up positive."""
        return None if self.uav is None else -self.uav.pos_ned_m[2]


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionCommand:
    """What the mission asks of the app this tick.

    ``stream``: keep the setpoint stream running (False: stop commanding altogether).
    ``want_armed``: True/False to have the app arm/disarm, None to leave arming alone.
    ``keep_station``: with ``STOP``/``CLIMB``, fly back towards where this phase began instead of
    plain zero horizontal velocity (``mission.station_keeping_*``).
    ``gate_descent``: with ``j2_enabled``, the descent gate (``mission.descent_gate``) may hold the
    descent for a level deck (False: land now, on low battery).
    """

    reference: Reference
    stream: bool
    want_mode: ModeRequest
    want_armed: bool | None
    j2_enabled: bool = False
    height_above_pad_m: float = 0.0
    climb_rate_m_s: float = 0.0
    descent_rate_m_s: float = 0.0
    keep_station: bool = False
    gate_descent: bool = True


@dataclass(frozen=True, kw_only=True, slots=True)
class Transition:
    t_s: float
    from_state: MissionState
    to_state: MissionState
    reason: str


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionStatus:
    """The state machine's whole memory. ``timer_s`` is when the current state's own condition
    (aligned, on ground, MPC healthy, unconfident) started holding, or None while it does not.
    ``pad_alt_m`` is the pad's altitude when it was last seen (for climbing back to hover height).
    ``offboard_last``: the autopilot was in OFFBOARD at the previous tick (an engage is its rising
    edge); ``engages_seen``/``releases_seen``: the operator's commands already acted on.
    ``approach_done``: this ALIGN's approach leg from downwind is over (or was never needed)."""

    state: MissionState
    entered_s: float
    started_s: float
    timer_s: float | None = None
    pad_alt_m: float | None = None
    offboard_seen: bool = False
    offboard_last: bool = False
    engages_seen: int = 0
    releases_seen: int = 0
    attempts: int = 0
    reacquires: int = 0
    confidence_drops: int = 0
    mpc_faults: int = 0
    outcome: Outcome = Outcome.NONE
    land_gate_s: float | None = None  # when the landing gate last opened (not on a resumed descent)
    touchdown_s: float | None = None
    approach_done: bool = False


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionStep:
    status: MissionStatus
    command: MissionCommand
    transitions: tuple[Transition, ...]
