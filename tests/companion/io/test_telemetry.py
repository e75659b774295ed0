"""The telemetry buffer: boot-time offset estimate, UavState samples, the window handed to vision."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.io.telemetry import (
    Attitude,
    BootClockOffset,
    Heartbeat,
    LocalPosition,
    TelemetryBuffer,
)


def _att(t_boot_s: float, roll: float = 0.0) -> Attitude:
    return Attitude(
        t_s=0.0,
        t_boot_s=t_boot_s,
        roll_rad=roll,
        pitch_rad=0.0,
        yaw_rad=0.0,
        roll_rate_rad_s=0.0,
        pitch_rate_rad_s=0.0,
        yaw_rate_rad_s=0.0,
    )


def _pos(t_boot_s: float, x: float = 0.0, vx: float = 0.0) -> LocalPosition:
    return LocalPosition(t_s=0.0, t_boot_s=t_boot_s, pos_ned_m=(x, 0.0, -2.0), vel_ned_m_s=(vx, 0.0, 0.0))


def _buffer(**kw: float) -> TelemetryBuffer:
    args = {"window_s": 10.0, "offset_window_s": 5.0, "max_extrapolation_s": 0.1} | kw
    return TelemetryBuffer(**args)


@settings(max_examples=100, deadline=None)
@given(
    offset=st.floats(-1e4, 1e4),
    latencies=st.lists(st.floats(0.0, 0.2), min_size=1, max_size=50),
)
def test_offset_is_true_offset_plus_the_smallest_latency(offset: float, latencies: list[float]) -> None:
    est = BootClockOffset(window_s=100.0)
    for k, lat in enumerate(latencies):
        t_boot = 10.0 + 0.01 * k
        est.observe(t_boot_s=t_boot, t_local_s=t_boot + offset + lat)
    assert est.offset_s == pytest.approx(offset + min(latencies), abs=1e-6)


def test_offset_window_forgets_an_old_lucky_sample_and_follows_drift() -> None:
    est = BootClockOffset(window_s=1.0)
    est.observe(t_boot_s=0.0, t_local_s=100.0)  # offset 100 with zero latency
    for k in range(1, 300):  # then the clock drifts by +0.05 s and every packet takes 10 ms
        t_boot = 0.01 * k
        est.observe(t_boot_s=t_boot, t_local_s=t_boot + 100.05 + 0.01)
    assert est.offset_s == pytest.approx(100.06)


def test_autopilot_reboot_resets_the_offset() -> None:
    est = BootClockOffset(window_s=100.0)
    est.observe(t_boot_s=500.0, t_local_s=1000.0)
    est.observe(t_boot_s=0.5, t_local_s=1001.0)  # boot time restarted near zero
    assert est.resets == 1
    assert est.offset_s == pytest.approx(1000.5)


def test_samples_are_made_per_attitude_with_position_extrapolated_at_most_the_limit() -> None:
    buf = _buffer(max_extrapolation_s=0.05)
    buf.add(_att(0.99))  # no position yet: no sample
    assert buf.latest_state() is None
    buf.add(_pos(1.0, x=1.0, vx=2.0))
    buf.add(_att(1.02))
    buf.add(_att(1.50))  # half a second after the position: clamped to 50 ms
    first, second = buf.samples()
    assert first.pos_ned_m[0] == pytest.approx(1.0 + 2.0 * 0.02)
    assert second.pos_ned_m[0] == pytest.approx(1.0 + 2.0 * 0.05)


def test_samples_are_stamped_in_the_companion_clock_with_the_current_offset() -> None:
    buf = _buffer()
    buf.add(_pos(0.0))
    for k in range(10):
        t_boot = 0.01 * k
        buf.observe_boot_time(t_boot_s=t_boot, t_local_s=1000.0)  # a burst: all arrive at once
        buf.add(_att(t_boot))
    samples = buf.samples()
    # spacing is the autopilot's, whatever the arrival pattern: 10 ms
    assert [b.t_s - a.t_s for a, b in itertools.pairwise(samples)] == pytest.approx([0.01] * 9)
    assert samples[-1].t_s == pytest.approx(1000.0)  # newest sample ~ when it arrived


def test_samples_around_brackets_the_query_time() -> None:
    buf = _buffer()
    buf.add(_pos(0.0))
    for k in range(100):
        buf.add(_att(0.01 * k, roll=0.01 * k))
    got = buf.samples_around(0.505, span_s=0.02)
    times = [s.t_s for s in got]
    assert times[0] < 0.505 - 0.02 < times[1]
    assert times[-2] < 0.505 + 0.02 < times[-1]
    assert times == sorted(times)
    # past the end: the newest samples, never an empty tuple while the buffer has data
    assert buf.samples_around(5.0, span_s=0.02)[-1].t_s == pytest.approx(0.99)


def test_window_trims_old_samples_and_out_of_order_ones_are_dropped() -> None:
    buf = _buffer(window_s=1.0)
    buf.add(_pos(0.0))
    for k in range(300):
        buf.add(_att(0.01 * k))
    buf.add(_att(2.5))  # older than the newest (2.99): dropped, counted
    samples = buf.samples()
    assert samples[0].t_s >= 2.99 - 1.0 - 1e-9
    assert buf.out_of_order == 1


def test_ages_are_infinite_before_data_and_measured_after() -> None:
    buf = _buffer()
    assert math.isinf(buf.heartbeat_age_s(5.0))
    assert math.isinf(buf.state_age_s(5.0))
    buf.add(Heartbeat(t_s=4.0, mav_type=2, autopilot=12, base_mode=0, custom_mode=0, system_status=4))
    assert buf.heartbeat_age_s(5.0) == pytest.approx(1.0)
