"""Records the flight log carries beside :mod:`companion.core.records`.

They are the shell's view of what happened (health, mission transitions, identified modes, MPC
solutions, camera frames, run information). Built with keyword arguments, frozen, finite.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from companion.core.mission.records import MissionCommand
from companion.core.pipeline import VehicleStatus
from companion.core.records import (
    DeckObservation,
    DeckPrediction,
    PadPoseInCamera,
    RecordError,
    UavState,
    VelocitySetpoint,
)

__all__ = [
    "FRAME_EVENTS",
    "HEALTH_LEVELS",
    "TEXT_LOG_LEVELS",
    "CameraFrame",
    "CameraModel",
    "ControlTick",
    "CoreStart",
    "FrameEvent",
    "HealthReport",
    "Identification",
    "IdentificationStarted",
    "LogRecord",
    "MissionTransition",
    "ModeEstimate",
    "MpcSolution",
    "PredictionRecord",
    "RunInfo",
    "TextLog",
    "core_code_digest",
]


@functools.cache
def core_code_digest() -> str:
    """SHA-256 (hex) of the functional core's Python sources (``companion/core``: relative paths
    and contents, in sorted order): the same digest, the same decisions on the same inputs.

    Read once per process, at the first call (the app's log opening, a replay's start: just after
    the core was imported), so it names the code this process runs even if the files change
    afterwards (a development tree)."""
    import hashlib
    from pathlib import Path

    import companion.core

    root = Path(companion.core.__file__).parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


# What a FrameEvent says happened to a frame at the core.
FRAME_EVENTS: tuple[str, ...] = ("arrived", "no_pad")

# DiagnosticStatus levels, in order: OK=0, WARN=1, ERROR=2, STALE=3.
HEALTH_LEVELS: tuple[str, ...] = ("ok", "warn", "error", "stale")


def _finite(record: object, *names: str) -> None:
    for name in names:
        value = getattr(record, name)
        values = value if isinstance(value, tuple) else (value,)
        if not all(math.isfinite(v) for v in values):
            raise RecordError(f"{type(record).__name__}.{name} must be finite, got {value!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class HealthReport:
    """One component's health at ``t_s``: ``level`` in :data:`HEALTH_LEVELS`, free key/value figures."""

    t_s: float
    name: str
    level: str
    message: str = ""
    values: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        _finite(self, "t_s")
        if self.level not in HEALTH_LEVELS:
            raise RecordError(f"HealthReport.level must be one of {HEALTH_LEVELS}, got {self.level!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class MissionTransition:
    """The mission state machine moved from ``from_state`` to ``to_state`` at ``t_s``, for ``reason``."""

    t_s: float
    from_state: str
    to_state: str
    reason: str = ""

    def __post_init__(self) -> None:
        _finite(self, "t_s")


@dataclass(frozen=True, kw_only=True, slots=True)
class ModeEstimate:
    """One identified oscillation mode on ``axis`` ("roll", "pitch", "heave"): A sin(2 pi f t + phase)."""

    axis: str
    frequency_hz: float
    amplitude: float
    phase_rad: float

    def __post_init__(self) -> None:
        _finite(self, "frequency_hz", "amplitude", "phase_rad")


@dataclass(frozen=True, kw_only=True, slots=True)
class IdentificationStarted:
    """The app called ``begin_identification(state, t_s)``; replay re-runs the identification on
    the window the estimator had then.

    ``n_observations`` is ``state.n_obs`` of the state it was called on (the observations the
    estimator had accepted). With it, replay places the call exactly however late the record was
    logged; without it, the record's position among the logged observations is used.
    """

    t_s: float
    method: str
    n_observations: int | None = None

    def __post_init__(self) -> None:
        _finite(self, "t_s")


@dataclass(frozen=True, kw_only=True, slots=True)
class Identification:
    """A mode identification applied at ``t_s`` (``apply_identification``) by ``method``.

    ``t_started_s`` is the ``t_s`` of its :class:`IdentificationStarted`; ``accuracy`` is the
    method's accuracy figure (the paper's FFT accuracy in Hz for the FFT methods);
    ``n_observations`` is ``state.n_obs`` of the state it was applied to (see
    :class:`IdentificationStarted`).
    """

    t_s: float
    method: str
    modes: tuple[ModeEstimate, ...]
    accuracy: float = 0.0
    t_started_s: float | None = None
    n_observations: int | None = None

    def __post_init__(self) -> None:
        _finite(self, "t_s", "accuracy")
        if self.t_started_s is not None:
            _finite(self, "t_started_s")


@dataclass(frozen=True, kw_only=True)
class PredictionRecord:
    """The deck prediction the app made at ``t_s`` with ``method`` (and handed to the controller).

    ``n_observations`` and ``n_identifications`` are ``state.n_obs`` and ``state.n_ident`` of the
    estimator state it was made from (a snapshot handed to an executor: log them from the
    snapshot); with them replay makes its prediction from exactly that state however late the
    record was logged. A prediction that did not come from the estimator (a fallback) should carry
    another ``method`` name: replay compares only its own method's.
    """

    t_s: float
    method: str
    prediction: DeckPrediction
    n_observations: int | None = None
    n_identifications: int | None = None

    def __post_init__(self) -> None:
        _finite(self, "t_s")


@dataclass(frozen=True, kw_only=True, slots=True)
class MpcSolution:
    """One MPC solve at ``t_s``: its figures and the first command it produced.

    ``plan_z_ned_m`` is the planned down coordinate of the drone on the grid ``t_s + k * plan_dt_s``
    (may be empty).
    """

    t_s: float
    solve_time_s: float
    cost: float
    iterations: int
    status: str
    j2_enabled: bool
    vel_cmd_ned_m_s: tuple[float, float, float]
    yaw_rate_cmd_rad_s: float
    plan_dt_s: float = 0.01
    plan_z_ned_m: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _finite(
            self,
            "t_s",
            "solve_time_s",
            "cost",
            "vel_cmd_ned_m_s",
            "yaw_rate_cmd_rad_s",
            "plan_dt_s",
            "plan_z_ned_m",
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraFrame:
    """A logged camera frame: JPEG bytes as written, capture time ``t_s``."""

    t_s: float
    jpeg: bytes

    def __post_init__(self) -> None:
        _finite(self, "t_s")


@dataclass(frozen=True, kw_only=True, slots=True)
class RunInfo:
    """What ran: software version, the effective config as TOML text, the command, the time base.

    Message stamps are ``round(t_s * 1e9) + epoch_offset_ns`` nanoseconds, so ``t_s`` (the process
    clock) is recovered exactly enough and viewers still show wall dates. Plots, replay and the
    landing report show seconds since ``t_start_s``.
    """

    software_version: str
    config_toml: str
    command: str
    epoch_offset_ns: int = 0
    t_start_s: float | None = None
    """The run's start on the process clock: the log's timeline begins here (its UNIX time is
    ``round(t_start_s * 1e9) + epoch_offset_ns``). None: the writer takes the first record's time."""

    @property
    def start_unix_ns(self) -> int | None:
        """The run's start in UNIX nanoseconds (None before it is known)."""
        return None if self.t_start_s is None else round(self.t_start_s * 1e9) + self.epoch_offset_ns


@dataclass(frozen=True, kw_only=True, slots=True)
class CoreStart:
    """The core the app built: ``make_core(cfg, method=method)`` with deck estimator
    ``waves_method``, then ``init_core(setup, t_s, seed=seed)`` (``t_s`` on the companion clock);
    ``prediction_n`` samples per prediction; ``code_digest`` identifies the core's source code
    (:func:`core_code_digest`), so a replay can tell a difference in the code from one in the
    inputs. Logged once, right after the run information."""

    t_s: float
    method: str
    waves_method: str
    seed: int
    prediction_n: int
    code_digest: str = ""

    def __post_init__(self) -> None:
        _finite(self, "t_s")


@dataclass(frozen=True, kw_only=True, slots=True)
class FrameEvent:
    """A camera frame at the core. ``arrived``: ``on_frame(state, t_s)`` was called (``t_s`` the
    arrival on the companion clock; ``t_capture_s`` its capture time there). ``no_pad``: vision or
    fusion found no pad in it (``reason``; ``t_s`` when that was known). A frame with the pad
    becomes a logged :class:`~companion.core.records.DeckObservation` instead; a frame vision
    skipped while busy has only its ``arrived``."""

    t_s: float
    t_capture_s: float
    event: str
    reason: str = ""

    def __post_init__(self) -> None:
        _finite(self, "t_s", "t_capture_s")
        if self.event not in FRAME_EVENTS:
            raise RecordError(f"FrameEvent.event must be one of {FRAME_EVENTS}, got {self.event!r}")


@dataclass(frozen=True, kw_only=True)
class ControlTick:
    """One control tick of the app: what :func:`companion.core.pipeline.tick` was given and what
    came of it, so replay can run the same tick on the same inputs.

    ``vehicle`` is the exact :class:`~companion.core.pipeline.VehicleStatus` passed to ``tick``
    (``t_s`` is its time). The core state the tick ran on (a snapshot handed to an executor) is
    placed by the counts of core events it had seen: ``n_frames`` frames arrived (``on_frame``),
    ``n_observations`` deck observations (``on_deck_observation``), ``n_ident_started``
    identifications begun (``identification_window``) and ``n_ident_applied`` applied. Results:
    ``setpoint`` (None: stop commanding), ``command``, where the prediction came from, the
    controller's hold reason (``HoldReason`` value, "none" when it did not hold, "" when it did
    not run), and ``compute_s``, the time
    given to ``report_compute`` (``wall_s``/``cpu_s`` the tick's wall and CPU time). A tick that
    raised has ``error`` set, ``command`` None and no setpoint.
    """

    vehicle: VehicleStatus
    n_frames: int
    n_observations: int
    n_ident_started: int
    n_ident_applied: int
    setpoint: VelocitySetpoint | None
    command: MissionCommand | None
    prediction_source: str = ""
    hold_reason: str = ""
    compute_s: float = 0.0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    error: str = ""

    def __post_init__(self) -> None:
        _finite(self, "compute_s", "wall_s", "cpu_s")
        if min(self.n_frames, self.n_observations, self.n_ident_started, self.n_ident_applied) < 0:
            raise RecordError(f"ControlTick counts must be >= 0, got {self.counts}")

    @property
    def t_s(self) -> float:
        return self.vehicle.t_s

    @property
    def counts(self) -> tuple[int, int, int, int]:
        """(frames, observations, identifications begun, identifications applied) seen by the tick."""
        return (self.n_frames, self.n_observations, self.n_ident_started, self.n_ident_applied)


# rcl_interfaces/Log severities (DEBUG=10 ... FATAL=50, as Python's logging levels).
TEXT_LOG_LEVELS: tuple[str, ...] = ("debug", "info", "warn", "error", "fatal")


@dataclass(frozen=True, kw_only=True, slots=True)
class TextLog:
    """One line of the app's text log at ``t_s``: ``level`` in :data:`TEXT_LOG_LEVELS`, the logger's
    ``name``, the message with its key=value fields, and where it was emitted."""

    t_s: float
    level: str
    name: str
    message: str
    file: str = ""
    function: str = ""
    line: int = 0

    def __post_init__(self) -> None:
        _finite(self, "t_s")
        if self.level not in TEXT_LOG_LEVELS:
            raise RecordError(f"TextLog.level must be one of {TEXT_LOG_LEVELS}, got {self.level!r}")


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraModel:
    """The camera's pinhole model for the logged images at ``t_s`` (plumb-bob distortion)."""

    t_s: float
    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    distortion: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _finite(self, "t_s", "fx_px", "fy_px", "cx_px", "cy_px", "distortion")

    def scaled(self, width_px: int, height_px: int) -> CameraModel:
        """The same camera for images resized to ``width_px`` x ``height_px``."""
        sx, sy = width_px / self.width_px, height_px / self.height_px
        return CameraModel(
            t_s=self.t_s,
            width_px=width_px,
            height_px=height_px,
            fx_px=self.fx_px * sx,
            fy_px=self.fy_px * sy,
            cx_px=self.cx_px * sx,
            cy_px=self.cy_px * sy,
            distortion=self.distortion,
        )


LogRecord = (
    DeckObservation
    | UavState
    | VelocitySetpoint
    | PadPoseInCamera
    | PredictionRecord
    | Identification
    | IdentificationStarted
    | MpcSolution
    | MissionTransition
    | HealthReport
    | CameraFrame
    | RunInfo
    | CoreStart
    | FrameEvent
    | ControlTick
    | TextLog
    | CameraModel
)
