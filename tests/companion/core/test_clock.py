from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.clock import Clock, ClockError, SimClock
from companion.io.clock import WallClock


def test_sim_clock_advances_exactly() -> None:
    clock = SimClock(10.0)
    assert clock.now_s() == 10.0
    assert clock.advance(0.25) == 10.25
    assert clock.advance_to(12.0) == 12.0
    assert clock.now_s() == 12.0


@pytest.mark.parametrize("step", [-0.1, math.nan, math.inf])
def test_sim_clock_refuses_bad_steps(step: float) -> None:
    clock = SimClock()
    with pytest.raises(ClockError, match="time step must be finite and >= 0"):
        clock.advance(step)
    assert clock.now_s() == 0.0


def test_sim_clock_refuses_to_go_back() -> None:
    clock = SimClock(5.0)
    with pytest.raises(ClockError, match=r"from 5\.0 s back to 4\.0 s"):
        clock.advance_to(4.0)


def test_sim_clock_refuses_non_finite_start() -> None:
    with pytest.raises(ClockError):
        SimClock(math.nan)


@given(st.lists(st.floats(min_value=0.0, max_value=1e3), max_size=50))
def test_sim_clock_is_monotonic(steps: list[float]) -> None:
    clock = SimClock()
    last = clock.now_s()
    for step in steps:
        now = clock.advance(step)
        assert now >= last
        last = now


def test_both_clocks_satisfy_the_protocol() -> None:
    assert isinstance(SimClock(), Clock)
    wall = WallClock()
    assert isinstance(wall, Clock)
    a = wall.now_s()
    assert wall.now_s() >= a
