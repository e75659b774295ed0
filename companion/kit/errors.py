"""Errors of the field tools; each says what to change (a file, a flag, a config key)."""

from __future__ import annotations

__all__ = ["CalibrationFailedError", "KitError", "PadLayoutError"]


class KitError(Exception):
    """Base of the field tools' errors."""


class PadLayoutError(KitError):
    """The configured pad cannot be printed as configured (tags overlapping or off the pad)."""


class CalibrationFailedError(KitError):
    """Too few usable views, or a calibration whose result cannot be trusted."""
