"""An append-only, persistent log of observations with O(1) amortised appends.

A :class:`SampleLog` value is immutable from the outside: appending returns a new log and never
changes what an older log value sees. Inside, logs share a preallocated buffer; an append writes
in place only at the buffer's frontier (the slot no log value can see yet). Appending to an older
value whose frontier has moved on copies its live part first, so branching stays correct.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["SampleLog"]

FloatArray = npt.NDArray[np.float64]

_MIN_CAPACITY = 1024


class _Buffer:
    """Shared storage: row 0 time, rows 1-3 roll, pitch, z. ``frontier`` = slots written so far."""

    __slots__ = ("data", "frontier")

    def __init__(self, capacity: int) -> None:
        self.data = np.empty((4, capacity), dtype=np.float64)
        self.frontier = 0


@dataclass(frozen=True, kw_only=True)
class SampleLog:
    """Observations ``[start, end)`` of a shared buffer; keeps at least ``keep_s`` of history."""

    keep_s: float
    buffer: _Buffer
    start: int = 0
    end: int = 0

    @classmethod
    def empty(cls, keep_s: float, capacity: int = _MIN_CAPACITY) -> SampleLog:
        """A log that keeps at least ``keep_s`` seconds of observations."""
        return cls(keep_s=keep_s, buffer=_Buffer(max(capacity, 16)))

    @property
    def n(self) -> int:
        """Number of observations held."""
        return self.end - self.start

    @property
    def last_t_s(self) -> float:
        """Time of the newest observation (``-inf`` when empty)."""
        return float(self.buffer.data[0, self.end - 1]) if self.n else -np.inf

    def last_values(self) -> FloatArray:
        """Newest roll, pitch, z, shape (3,) (a copy)."""
        return np.array(self.buffer.data[1:, self.end - 1])

    def append(self, t_s: float, roll_rad: float, pitch_rad: float, z_ned_m: float) -> SampleLog:
        """A new log with one more observation (``t_s`` must exceed :attr:`last_t_s`; not checked)."""
        buf = self.buffer
        start, end = self.start, self.end
        if buf.frontier != end or end == buf.data.shape[1]:
            # Trim history older than keep_s, then copy into a fresh buffer sized for growth.
            t = buf.data[0, start:end]
            start += int(np.searchsorted(t, t_s - self.keep_s, side="left"))
            live = end - start
            new = _Buffer(max(_MIN_CAPACITY, 2 * (live + 1)))
            new.data[:, :live] = buf.data[:, start:end]
            buf, start, end = new, 0, live
        buf.data[:, end] = (t_s, roll_rad, pitch_rad, z_ned_m)
        buf.frontier = end + 1
        return SampleLog(keep_s=self.keep_s, buffer=buf, start=start, end=end + 1)

    def window(self, t_from_s: float) -> tuple[FloatArray, FloatArray]:
        """Copies of ``t_s`` (n,) and ``values`` (3, n) of observations with ``t_s >= t_from_s``."""
        t = self.buffer.data[0, self.start : self.end]
        i0 = self.start + int(np.searchsorted(t, t_from_s, side="left"))
        return (
            np.array(self.buffer.data[0, i0 : self.end]),
            np.array(self.buffer.data[1:, i0 : self.end]),
        )
