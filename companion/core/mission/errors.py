"""Errors of the mission state machine."""

from __future__ import annotations

__all__ = ["MissionError", "MissionInputError"]


class MissionError(Exception):
    """Base of the mission package's errors."""


class MissionInputError(MissionError, ValueError):
    """A tick's input record holds a value the state machine cannot reason about (NaN, negative age)."""
