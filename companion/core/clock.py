"""Time as the core sees it: a monotonic number of seconds, injected, never read from the OS here.

The wall clock lives in :mod:`companion.io.clock`; the simulated clock below is what lockstep
simulation and tests use.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "ClockError", "SimClock"]


class ClockError(ValueError):
    """A simulated clock was asked to run backwards, by a non-finite step, or from a bad start."""


@runtime_checkable
class Clock(Protocol):
    """A monotonic clock in seconds. Only differences are meaningful."""

    def now_s(self) -> float:
        """Current time in seconds; never decreases."""
        ...


class SimClock:
    """Simulated time, advanced explicitly. Monotonic by construction."""

    __slots__ = ("_t_s",)

    def __init__(self, start_s: float = 0.0) -> None:
        if not math.isfinite(start_s):
            raise ClockError(f"start time must be finite, got {start_s!r} s")
        self._t_s = float(start_s)

    def now_s(self) -> float:
        return self._t_s

    def advance(self, dt_s: float) -> float:
        """Move time forward by ``dt_s >= 0`` seconds and return the new time."""
        if not math.isfinite(dt_s) or dt_s < 0.0:
            raise ClockError(f"time step must be finite and >= 0, got {dt_s!r} s")
        self._t_s += dt_s
        return self._t_s

    def advance_to(self, t_s: float) -> float:
        """Move time forward to ``t_s``; a time in the past is an error."""
        if not math.isfinite(t_s) or t_s < self._t_s:
            raise ClockError(f"cannot move clock from {self._t_s!r} s back to {t_s!r} s")
        self._t_s = float(t_s)
        return self._t_s
