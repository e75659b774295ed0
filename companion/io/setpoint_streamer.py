"""The setpoint stream: SET_POSITION_TARGET_LOCAL_NED at a fixed rate, whatever the compute does.

PX4 leaves OFFBOARD when setpoints stop (``COM_OF_LOSS_T``) and refuses to enter it unless they
already flow, so the stream is its own task and never waits for vision or the MPC: every period it
sends the latest controller output, or — if that output is older than ``stale_s`` — the hold
setpoint (:meth:`VelocitySetpoint.hold_at`). The MPC and vision run in executors; this task only
reads the latest value.

Timing contract: sends are on the grid ``t0 + k / rate_hz`` of the injected monotonic clock, each
sleep computed from the clock to the next grid point, so a late wake-up never shifts the later
sends (no accumulated sleeps); when the loop was blocked past whole periods the missed slots are
skipped, not burst. Default 20 Hz, up to 50 Hz (``[link] setpoint_rate_hz``). Actual intervals
between consecutive sends are recorded for the report (p50/p99/max).
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

import numpy as np

from companion.core.clock import Clock
from companion.core.records import VelocitySetpoint

__all__ = ["IntervalStats", "SetpointStreamer"]

_log = logging.getLogger(__name__)

Sleep = Callable[[float], Awaitable[None]]


@dataclass(frozen=True, kw_only=True, slots=True)
class IntervalStats:
    """Percentiles of the intervals between consecutive sends, in milliseconds."""

    n: int
    p50_ms: float
    p99_ms: float
    max_ms: float

    def as_dict(self) -> dict[str, float]:
        """The report's ``setpoint_interval_ms`` object."""
        return {"p50": self.p50_ms, "p99": self.p99_ms, "max": self.max_ms}


class SetpointStreamer:
    """Streams the latest :class:`VelocitySetpoint` through ``send`` at ``rate_hz``.

    ``update`` (from the controller, any time) replaces the latest output; its ``t_s`` is the time
    on ``clock`` at which it was computed. ``set_active(False)`` stops sending (the link is lost
    and the autopilot's failsafe is in charge, or the mission has handed over); intervals spanning
    an inactive stretch are not counted.
    """

    def __init__(
        self,
        send: Callable[[VelocitySetpoint], None],
        clock: Clock,
        *,
        rate_hz: float,
        stale_s: float,
        sleep: Sleep = asyncio.sleep,
        max_recorded: int = 200_000,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"setpoint rate must be > 0 Hz, got {rate_hz!r}")
        if not (math.isfinite(stale_s) and stale_s > 0.0):
            raise ValueError(f"stale threshold must be > 0 s, got {stale_s!r}")
        self._send = send
        self._clock = clock
        self._sleep = sleep
        self.period_s = 1.0 / rate_hz
        self._stale_s = stale_s
        self._latest: VelocitySetpoint | None = None
        self._active = True
        self._last_send_s: float | None = None
        self._intervals_s: deque[float] = deque(maxlen=max_recorded)
        self.sent = 0
        self.holds_sent = 0
        self.skipped_slots = 0
        self.last_sent: VelocitySetpoint | None = None

    def update(self, setpoint: VelocitySetpoint) -> None:
        """The controller's newest output."""
        self._latest = setpoint

    def set_active(self, active: bool) -> None:
        if active != self._active:
            _log.info("setpoint stream %s", "resumed" if active else "stopped", extra={"active": active})
        self._active = active
        if not active:
            self._last_send_s = None

    @property
    def active(self) -> bool:
        return self._active

    def select(self, now_s: float) -> VelocitySetpoint:
        """What would be sent at ``now_s``: the latest output if fresh, else the hold setpoint."""
        latest = self._latest
        if latest is None or now_s - latest.t_s > self._stale_s:
            return VelocitySetpoint.hold_at(now_s)
        return latest

    def tick(self, now_s: float) -> VelocitySetpoint | None:
        """One slot: send (when active) and record the interval. Returns what was sent."""
        if not self._active:
            return None
        sp = self.select(now_s)
        self._send(sp)
        if self._last_send_s is not None:
            self._intervals_s.append(now_s - self._last_send_s)
        self._last_send_s = now_s
        self.sent += 1
        self.holds_sent += sp.hold
        self.last_sent = sp
        return sp

    async def run(self) -> None:
        """Stream until cancelled."""
        period = self.period_s
        next_s = self._clock.now_s()
        while True:
            self.tick(self._clock.now_s())
            next_s += period
            now_s = self._clock.now_s()
            if next_s <= now_s:  # blocked past one or more whole slots: skip them, keep the grid
                missed = math.floor((now_s - next_s) / period) + 1
                self.skipped_slots += missed
                next_s += missed * period
            await self._sleep(next_s - now_s)

    def intervals_s(self) -> tuple[float, ...]:
        return tuple(self._intervals_s)

    def interval_stats(self) -> IntervalStats:
        """p50/p99/max of the recorded send intervals (NaN-free: zeros before two sends)."""
        if not self._intervals_s:
            return IntervalStats(n=0, p50_ms=0.0, p99_ms=0.0, max_ms=0.0)
        ms = np.fromiter(self._intervals_s, dtype=np.float64) * 1e3
        p50, p99 = np.percentile(ms, [50.0, 99.0])
        return IntervalStats(n=int(ms.size), p50_ms=float(p50), p99_ms=float(p99), max_ms=float(ms.max()))
