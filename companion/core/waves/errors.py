"""Errors of the deck-motion estimator."""

from __future__ import annotations

__all__ = ["UnknownMethodError", "WavesError", "WindowError"]


class WavesError(Exception):
    """Base of every deck-motion estimation error."""


class UnknownMethodError(WavesError):
    """``waves.method`` names no registered estimator."""


class WindowError(WavesError):
    """An identification was asked of a window that cannot support it (too short, malformed)."""
