"""Errors of the control package."""

from __future__ import annotations

__all__ = ["ControlConfigError", "ControlError", "UnknownMethodError"]


class ControlError(Exception):
    """Base class of the control package's errors."""


class ControlConfigError(ControlError):
    """The control configuration cannot build a controller (e.g. M_c > M_p)."""


class UnknownMethodError(ControlError, KeyError):
    """A landing method name that is not in the registry."""
