"""Flight logs: rosbag2 with MCAP storage, written without blocking the app, read back tolerantly.

Writing: :class:`FlightLogger` (asyncio-friendly, a writer thread) or :class:`FlightLogWriter`
(synchronous). Reading: :func:`read_flight_log` (our logs, even when cut short) and
:func:`read_foreign_deck` (ROS 1 / ROS 2 bags carrying a deck pose). Topics and frames:
:mod:`companion.io.flight_log.messages`.

What the app logs so that ``zerotilt replay`` reproduces its predictions (all from the loop
thread, with ``logger.log(record)``):

* every :class:`~companion.core.records.DeckObservation` handed to the estimator, in that order;
* ``IdentificationStarted(t_s, method, n_observations=state.waves.n_obs)`` when
  ``begin_identification`` is called (``n_obs`` of the state it is called on);
* ``identification_record(t_s, modes, t_started_s=..., n_observations=state.waves.n_obs)`` when
  ``apply_identification`` is called (``n_obs`` of the state it is applied to);
* ``PredictionRecord(t_s, method, prediction, n_observations=snap.waves.n_obs,
  n_identifications=snap.waves.n_ident)`` for each prediction the estimator made, ``snap`` being
  the state the tick ran on (a fallback prediction gets another ``method`` name).

What it logs so that replay re-runs the mission and the controller (:func:`companion.core.pipeline.tick`):

* ``CoreStart(t_s, method, waves_method, seed, prediction_n, code_digest=core_code_digest())``
  once, at the log's start (the core's ``make_core``/``init_core`` arguments, its code);
* ``FrameEvent(t_s, t_capture_s, "arrived")`` at each ``on_frame`` call (and ``"no_pad"`` with a
  reason when vision or fusion found no pad in a frame);
* ``ControlTick(vehicle=..., n_frames=..., n_observations=..., n_ident_started=...,
  n_ident_applied=..., setpoint=..., command=..., compute_s=...)`` after each tick: the exact
  ``VehicleStatus`` given to ``tick``, the counts of those core events the tick's state snapshot had
  seen, what the tick returned, and the time given to ``report_compute``.

UavState, VelocitySetpoint, PadPoseInCamera, MpcSolution, MissionTransition, HealthReport
(``wave_health_record(est.health(...))`` at ~1 Hz) and camera frames (``log_image``) are for the
plots and for viewers (Foxglove, PlotJuggler). The writer adds the camera model (CameraInfo), the
/tf frames of the drone and the deck, and :class:`FlightLogger` the process's text log (/rosout).
"""

from companion.io.flight_log.convert import identification_record, wave_health_record
from companion.io.flight_log.errors import (
    FlightLogError,
    ForeignBagError,
    LogReadError,
    LogWriteError,
    NotAZerotiltLogError,
)
from companion.io.flight_log.foreign import ForeignDeck, read_foreign_deck
from companion.io.flight_log.messages import Topic, build_typestore
from companion.io.flight_log.reader import FlightLog, find_mcap, read_flight_log, read_run_info
from companion.io.flight_log.records import (
    FRAME_EVENTS,
    HEALTH_LEVELS,
    TEXT_LOG_LEVELS,
    CameraFrame,
    CameraModel,
    ControlTick,
    CoreStart,
    FrameEvent,
    HealthReport,
    Identification,
    IdentificationStarted,
    LogRecord,
    MissionTransition,
    ModeEstimate,
    MpcSolution,
    PredictionRecord,
    RunInfo,
    TextLog,
    core_code_digest,
)
from companion.io.flight_log.writer import (
    FlightLogger,
    FlightLogWriter,
    LoggerStats,
    epoch_offset_ns_now,
    new_log_path,
)

__all__ = [
    "FRAME_EVENTS",
    "HEALTH_LEVELS",
    "TEXT_LOG_LEVELS",
    "CameraFrame",
    "CameraModel",
    "ControlTick",
    "CoreStart",
    "FlightLog",
    "FlightLogError",
    "FlightLogWriter",
    "FlightLogger",
    "ForeignBagError",
    "ForeignDeck",
    "FrameEvent",
    "HealthReport",
    "Identification",
    "IdentificationStarted",
    "LogReadError",
    "LogRecord",
    "LogWriteError",
    "LoggerStats",
    "MissionTransition",
    "ModeEstimate",
    "MpcSolution",
    "NotAZerotiltLogError",
    "PredictionRecord",
    "RunInfo",
    "TextLog",
    "Topic",
    "build_typestore",
    "core_code_digest",
    "epoch_offset_ns_now",
    "find_mcap",
    "identification_record",
    "new_log_path",
    "read_flight_log",
    "read_foreign_deck",
    "read_run_info",
    "wave_health_record",
]
