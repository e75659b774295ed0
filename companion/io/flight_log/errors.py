"""Errors of the flight-log writer and readers."""

from __future__ import annotations

__all__ = ["FlightLogError", "ForeignBagError", "LogReadError", "LogWriteError", "NotAZerotiltLogError"]


class FlightLogError(Exception):
    """Base of every flight-log failure."""


class LogWriteError(FlightLogError):
    """The log could not be created or written (disk, permissions, a record that cannot be encoded)."""


class LogReadError(FlightLogError):
    """A log could not be read at all (missing, not MCAP, no readable data). Messages name the file."""


class NotAZerotiltLogError(LogReadError):
    """The file or directory is readable but is not a zerotilt log (read it as a foreign bag)."""


class ForeignBagError(LogReadError):
    """A foreign ROS 1/ROS 2 bag could not be opened, or carries no usable deck-pose topic."""
