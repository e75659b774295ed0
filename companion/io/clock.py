"""The wall clock: :class:`companion.core.clock.Clock` backed by the OS monotonic clock."""

from __future__ import annotations

import time

__all__ = ["WallClock"]


class WallClock:
    """Monotonic wall-clock seconds (``time.monotonic``); satisfies the core's ``Clock`` protocol."""

    __slots__ = ()

    def now_s(self) -> float:
        return time.monotonic()
