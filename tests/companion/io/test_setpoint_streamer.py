"""The setpoint stream keeps its rate and grid whatever the controller does."""

from __future__ import annotations

import asyncio
import itertools
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from companion.core.clock import SimClock
from companion.core.records import VelocitySetpoint
from companion.io.clock import WallClock
from companion.io.setpoint_streamer import SetpointStreamer


def _sp(t_s: float, vn: float = 1.0) -> VelocitySetpoint:
    return VelocitySetpoint(t_s=t_s, vel_ned_m_s=(vn, 0.0, 0.0), yaw_rate_rad_s=0.0)


class SimSleeper:
    """``sleep`` that advances a SimClock; ``hiccups`` adds extra delay to chosen sleeps."""

    def __init__(self, clock: SimClock) -> None:
        self.clock = clock
        self.hiccups: dict[int, float] = {}
        self.calls = 0
        self.stop_after = 0
        self.done = asyncio.Event()

    async def __call__(self, dt_s: float) -> None:
        self.calls += 1
        if self.calls >= self.stop_after:
            self.done.set()
        self.clock.advance(max(0.0, dt_s) + self.hiccups.get(self.calls, 0.0))
        await asyncio.sleep(0)


async def _run_for(streamer: SetpointStreamer, sleeper: SimSleeper, n_sleeps: int) -> None:
    sleeper.stop_after = n_sleeps
    task = asyncio.create_task(streamer.run())
    await sleeper.done.wait()
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task


async def test_sends_stay_on_the_clock_grid_after_a_late_wakeup() -> None:
    clock = SimClock(100.0)
    sleeper = SimSleeper(clock)
    sent_at: list[float] = []
    streamer = SetpointStreamer(
        lambda sp: sent_at.append(clock.now_s()), clock, rate_hz=20.0, stale_s=1.0, sleep=sleeper
    )
    sleeper.hiccups = {5: 0.013}  # one wake-up 13 ms late
    await _run_for(streamer, sleeper, 20)
    phases = [round(((t - 100.0) / 0.05) % 1.0, 6) for t in sent_at]
    late = phases[5]
    assert late == pytest.approx(0.26)  # the late send itself ...
    assert all(p in (0.0, 1.0) for i, p in enumerate(phases) if i != 5)  # ... and back on the grid


async def test_a_loop_blocked_for_several_periods_skips_slots_instead_of_bursting() -> None:
    clock = SimClock()
    sleeper = SimSleeper(clock)
    sent_at: list[float] = []
    streamer = SetpointStreamer(
        lambda sp: sent_at.append(clock.now_s()), clock, rate_hz=50.0, stale_s=1.0, sleep=sleeper
    )
    sleeper.hiccups = {3: 0.105}  # blocked 105 ms at 50 Hz: five slots gone
    await _run_for(streamer, sleeper, 12)
    gaps = [b - a for a, b in itertools.pairwise(sent_at)]
    assert min(gaps) >= 0.02 - 1e-9 - 0.005  # never two sends in a burst
    assert streamer.skipped_slots == 5
    assert streamer.interval_stats().max_ms == pytest.approx(125.0, abs=1e-6)


async def test_stale_controller_output_is_replaced_by_hold() -> None:
    clock = SimClock()
    streamer = SetpointStreamer(lambda sp: None, clock, rate_hz=20.0, stale_s=0.2)
    assert streamer.tick(0.0) == VelocitySetpoint.hold_at(0.0)  # nothing yet: hold
    streamer.update(_sp(1.0))
    sent = streamer.tick(1.15)
    assert sent is not None
    assert not sent.hold
    assert sent.vel_ned_m_s == (1.0, 0.0, 0.0)
    sent = streamer.tick(1.25)  # 250 ms old > 200 ms
    assert sent is not None
    assert sent.hold
    assert sent.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert streamer.holds_sent == 2


async def test_inactive_stream_sends_nothing_and_does_not_count_the_gap() -> None:
    clock = SimClock()
    sent: list[VelocitySetpoint] = []
    streamer = SetpointStreamer(sent.append, clock, rate_hz=20.0, stale_s=0.2)
    streamer.tick(0.0)
    streamer.tick(0.05)
    streamer.set_active(False)
    assert streamer.tick(0.1) is None
    streamer.set_active(True)
    streamer.tick(5.0)
    streamer.tick(5.05)
    assert len(sent) == 4
    assert streamer.interval_stats().max_ms == pytest.approx(50.0)


def _burn_cpu(seconds: float) -> int:
    """A pure-Python loop holding the GIL as much as the interpreter lets it (an 'MPC solve')."""
    end = time.perf_counter() + seconds
    n = 0
    while time.perf_counter() < end:
        n += 1
    return n


@pytest.mark.slow
async def test_rate_holds_at_50hz_while_the_controller_is_slow_and_an_executor_burns_cpu() -> None:
    clock = WallClock()
    streamer = SetpointStreamer(lambda sp: None, clock, rate_hz=50.0, stale_s=0.1)
    loop = asyncio.get_running_loop()

    async def slow_controller() -> None:
        with ThreadPoolExecutor(max_workers=1) as pool:
            for _ in range(3):  # each "solve" takes 300 ms of CPU: the output goes stale
                await loop.run_in_executor(pool, _burn_cpu, 0.3)
                streamer.update(_sp(clock.now_s()))

    previous = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)  # as the app runs it: the loop shares the GIL with the solver
    try:
        t0 = clock.now_s()
        task = asyncio.create_task(streamer.run())
        await slow_controller()
        elapsed = clock.now_s() - t0
    finally:
        sys.setswitchinterval(previous)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    stats = streamer.interval_stats()
    expected = elapsed * 50.0
    # this machine is shared: the bounds leave room for the OS descheduling us (a loaded 2-core
    # machine measured p50 32 ms), not for a stream that waits on the controller (which would send
    # ~3 setpoints in this second, not ~50, at ~300 ms intervals)
    assert streamer.sent >= 0.6 * expected, f"sent {streamer.sent} in {elapsed:.3f} s, want ~{expected:.0f}"
    assert 15.0 <= stats.p50_ms <= 50.0, stats
    assert stats.max_ms < 250.0, stats
    assert streamer.holds_sent > 0  # the stale gaps were covered by hold, not silence
    assert streamer.sent > streamer.holds_sent  # and fresh outputs went out in between
