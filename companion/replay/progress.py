"""A plain progress line on stderr for long replays (no dependency: a percentage and a count)."""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Prints ``label  42% (2100/5000)`` every ``step_percent``, on one line on a terminal; silent
    below ``min_total`` items so short replays stay quiet."""

    def __init__(
        self, label: str, *, stream: TextIO | None = None, min_total: int = 5000, step_percent: int = 5
    ) -> None:
        self._label = label
        self._stream = sys.stderr if stream is None else stream
        self._min_total = min_total
        self._step = step_percent
        self._last = -step_percent
        self._tty = self._stream.isatty()

    def __call__(self, done: int, total: int) -> None:
        """``done`` of ``total`` items processed."""
        if total < self._min_total:
            return
        pct = min(100, (100 * done) // total)
        if pct - self._last < self._step and pct < 100:
            return
        if pct == 100 and self._last == 100:
            return
        self._last = pct
        end = "\r" if self._tty and pct < 100 else "\n"
        self._stream.write(f"{self._label} {pct:3d}% ({done}/{total}){end}")
        self._stream.flush()
