"""Errors of the replay shell."""

from __future__ import annotations

__all__ = ["ReplayError"]


class ReplayError(Exception):
    """Replay cannot run: unreadable input, an unusable config or method. Messages name the file."""
