"""Flight logs: rosbag2 with MCAP storage, written without blocking the app, read back tolerantly.

Writing: :class:`FlightLogger` (asyncio-friendly, a writer thread) or :class:`FlightLogWriter`
(synchronous). Reading: :func:`read_flight_log` (our logs, even when cut short) and
:func:`read_foreign_deck` (ROS 1 / ROS 2 bags carrying a deck pose). Topics and frames:
:mod:`companion.io.flight_log.messages`.
"""

from companion.io.flight_log.convert import identification_record
from companion.io.flight_log.errors import (
    FlightLogError,
    ForeignBagError,
    LogReadError,
    LogWriteError,
    NotAZerotiltLogError,
)
from companion.io.flight_log.foreign import ForeignDeck, read_foreign_deck
from companion.io.flight_log.messages import Topic, build_typestore
from companion.io.flight_log.reader import FlightLog, find_mcap, read_flight_log
from companion.io.flight_log.records import (
    HEALTH_LEVELS,
    CameraFrame,
    HealthReport,
    Identification,
    IdentificationStarted,
    LogRecord,
    MissionTransition,
    ModeEstimate,
    MpcSolution,
    PredictionRecord,
    RunInfo,
)
from companion.io.flight_log.writer import (
    FlightLogger,
    FlightLogWriter,
    LoggerStats,
    epoch_offset_ns_now,
    new_log_path,
)

__all__ = [
    "HEALTH_LEVELS",
    "CameraFrame",
    "FlightLog",
    "FlightLogError",
    "FlightLogWriter",
    "FlightLogger",
    "ForeignBagError",
    "ForeignDeck",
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
    "Topic",
    "build_typestore",
    "epoch_offset_ns_now",
    "find_mcap",
    "identification_record",
    "new_log_path",
    "read_flight_log",
    "read_foreign_deck",
]
