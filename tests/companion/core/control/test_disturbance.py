"""The wind-disturbance observer: drag from attitude, the residual the autopilot has not rejected, the
feed-forward and the into-wind heading; bad telemetry never crashes it."""

from __future__ import annotations

import dataclasses
import math

import pytest

from companion.config.sections.wind import WindConfig
from companion.core.control.disturbance import (
    GRAVITY_M_S2,
    WindEstimate,
    drift_allowance_m,
    feed_forward_m_s,
    heading_into_wind_rad,
    in_gale,
    in_gust,
    observe_disturbance,
    upwind_hold_ne_m,
    yaw_rate_into_wind_rad_s,
)
from companion.core.records import UavState

CFG = WindConfig()


def _uav(t_s: float, *, pitch: float = 0.0, roll: float = 0.0, yaw: float = 0.0, vn: float = 0.0) -> UavState:
    return UavState(
        t_s=t_s,
        pos_ned_m=(0.0, 0.0, -5.0),
        vel_ned_m_s=(vn, 0.0, 0.0),
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        yaw_rate_rad_s=0.0,
    )


def _run(samples: list[UavState], setpoint: tuple[float, float] | None = None) -> WindEstimate:
    est: WindEstimate | None = None
    for uav in samples:
        est = observe_disturbance(est, uav, CFG)
        if setpoint is not None:
            est = WindEstimate(
                t_s=est.t_s,
                vel_ned_m_s=est.vel_ned_m_s,
                drag_ned_m_s2=est.drag_ned_m_s2,
                residual_ned_m_s2=est.residual_ned_m_s2,
                last_setpoint_ne_m_s=setpoint,
            )
    assert est is not None
    return est


def test_a_drone_pitched_nose_down_at_rest_feels_a_north_wind() -> None:
    pitch = math.radians(-20.0)  # nose down, thrust leaning north: the wind blows from the north
    est = _run([_uav(0.05 * k, pitch=pitch) for k in range(100)])
    dn, de = est.drag_ned_m_s2
    assert dn < 0.0  # drag points south, downwind
    assert math.isclose(est.drag_m_s2, GRAVITY_M_S2 * math.tan(-pitch), rel_tol=1e-3)
    assert abs(de) < 1e-9
    # facing the way it leans: nose north, into the wind
    assert math.isclose(heading_into_wind_rad(est, 1.0, CFG), 0.0, abs_tol=1e-9)


def test_the_heading_turns_nose_into_an_east_wind_and_is_left_alone_in_calm_air() -> None:
    roll = math.radians(15.0)  # heading north, rolled right: thrust leans east, wind from the east
    est = _run([_uav(0.05 * k, roll=roll) for k in range(100)])
    assert math.isclose(heading_into_wind_rad(est, 0.0, CFG), math.pi / 2.0, abs_tol=1e-6)
    rate = yaw_rate_into_wind_rad_s(est, 0.0, CFG)
    assert rate == CFG.yaw_rate_max_rad_s  # 90 deg away: the capped rate, turning towards east
    calm = _run([_uav(0.05 * k) for k in range(20)])
    assert heading_into_wind_rad(calm, 0.7, CFG) == 0.7
    assert yaw_rate_into_wind_rad_s(calm, 0.7, CFG) == 0.0


def test_an_unrejected_push_shows_in_the_residual_and_the_feed_forward_opposes_it() -> None:
    # commanded 0 m/s, level, yet accelerating south at 1 m/s^2: the loop's P term (pushing north
    # against the growing southward speed) does not explain it, so r < -1 and the feed-forward points north
    samples = [_uav(0.05 * k, vn=-0.05 * k) for k in range(60)]
    est = _run(samples, setpoint=(0.0, 0.0))
    assert est.residual_ned_m_s2[0] < -1.0
    fn, fe = feed_forward_m_s(est, CFG)
    assert fn > 0.0
    assert abs(fe) < 1e-9
    assert math.hypot(fn, fe) <= CFG.feed_forward_max_m_s + 1e-12


def test_no_setpoint_means_no_residual_and_no_estimate_means_no_feed_forward() -> None:
    est = _run([_uav(0.05 * k, vn=-0.05 * k) for k in range(60)])
    assert est.residual_ned_m_s2 == (0.0, 0.0)
    assert feed_forward_m_s(None, CFG) == (0.0, 0.0)


def test_gaps_and_repeats_keep_the_estimate_and_a_flipped_drone_teaches_nothing() -> None:
    est = _run([_uav(0.05 * k, pitch=-0.3) for k in range(40)])
    assert observe_disturbance(est, _uav(est.t_s, pitch=-0.3), CFG) is est  # the same sample again
    after_gap = observe_disturbance(est, _uav(est.t_s + 5.0, pitch=-0.3), CFG)
    assert after_gap.drag_ned_m_s2 == est.drag_ned_m_s2  # no difference across the gap: filters kept
    assert after_gap.t_s == est.t_s + 5.0
    upside_down = _run([_uav(0.05 * k, roll=2.0) for k in range(10)])
    assert upside_down.drag_ned_m_s2 == (0.0, 0.0)  # the thrust model does not apply: nothing learnt


HOLD = dataclasses.replace(CFG, upwind_hold=True)


def test_the_upwind_hold_puts_the_pad_on_the_leaning_camera_axis() -> None:
    pitch = math.radians(-20.0)  # nose north and down: a north wind, the body's down axis tilted south
    est = _run([_uav(0.05 * k, pitch=pitch) for k in range(100)])
    hn, he = upwind_hold_ne_m(est, 3.0, HOLD)
    assert hn > 0.0  # upwind of the pad
    assert abs(he) < 1e-9
    # the body's down axis from the hold point, 3 m up, meets the deck at the pad (north = 0)
    axis_n_per_down = math.tan(pitch)  # z_n / z_d of the body down axis: south of a nose-down drone
    assert math.isclose(hn + 3.0 * axis_n_per_down, 0.0, abs_tol=1e-3)
    half = upwind_hold_ne_m(est, 3.0, dataclasses.replace(HOLD, upwind_hold_fraction=0.5))
    assert math.isclose(half[0], 0.5 * hn, rel_tol=1e-9)
    assert upwind_hold_ne_m(est, 0.0, HOLD) == (0.0, 0.0)  # meets the pad at touchdown
    assert upwind_hold_ne_m(est, -1.0, HOLD) == (0.0, 0.0)  # below the filtered pad: no hold
    capped = upwind_hold_ne_m(est, 100.0, HOLD)
    assert math.isclose(math.hypot(*capped), HOLD.upwind_hold_max_m, rel_tol=1e-9)


def test_no_upwind_hold_when_off_in_light_air_without_an_estimate_or_a_height() -> None:
    est = _run([_uav(0.05 * k, pitch=math.radians(-20.0)) for k in range(100)])
    assert upwind_hold_ne_m(est, 3.0, dataclasses.replace(CFG, upwind_hold=False)) == (0.0, 0.0)
    assert upwind_hold_ne_m(None, 3.0, HOLD) == (0.0, 0.0)
    assert upwind_hold_ne_m(est, math.nan, HOLD) == (0.0, 0.0)
    calm = _run([_uav(0.05 * k, pitch=math.radians(-1.0)) for k in range(100)])  # drag 0.17 m/s^2
    assert upwind_hold_ne_m(calm, 3.0, HOLD) == (0.0, 0.0)


def test_a_gust_is_drag_above_its_slow_mean_and_the_start_is_no_gust() -> None:
    steady = [_uav(0.05 * k, pitch=math.radians(-25.0)) for k in range(400)]  # 20 s settled
    est = _run(steady[:5])
    assert not in_gust(est, CFG)  # the mean starts as the running average: no start-up transient
    est = _run(steady)
    assert math.isclose(math.hypot(*est.drag_mean_ned_m_s2), est.drag_m_s2, rel_tol=1e-6)
    assert not in_gust(est, CFG)
    gust = [_uav(20.0 + 0.05 * k, pitch=math.radians(-38.0)) for k in range(1, 40)]  # 2 s leaning further
    for uav in gust:
        est = observe_disturbance(est, uav, CFG)
    assert est.gust_fraction > CFG.lull_gust_fraction
    assert in_gust(est, CFG)
    assert not in_gust(est, dataclasses.replace(CFG, lull_gust_fraction=5.0))
    assert not in_gust(None, CFG)


def test_the_drift_allowance_grows_with_the_mean_drag_above_its_start_and_is_capped() -> None:
    on = dataclasses.replace(CFG, drift_allowance_m_per_m_s2=0.1)
    est = WindEstimate(t_s=0.0, vel_ned_m_s=(0.0, 0.0, 0.0), drag_mean_ned_m_s2=(-5.0, 0.0))
    assert drift_allowance_m(est, on) == pytest.approx(0.1 * (5.0 - on.drift_allowance_from_m_s2))
    assert drift_allowance_m(est, dataclasses.replace(CFG, drift_allowance_m_per_m_s2=0.0)) == 0.0
    breeze = dataclasses.replace(est, drag_mean_ned_m_s2=(-1.5, 0.0))
    assert drift_allowance_m(breeze, on) == 0.0
    gale = dataclasses.replace(est, drag_mean_ned_m_s2=(-50.0, 0.0))
    assert drift_allowance_m(gale, on) == on.drift_allowance_max_m
    assert drift_allowance_m(None, on) == 0.0


def test_the_gale_mean_averages_the_whole_flight_for_its_first_minute_and_then_forgets() -> None:
    """Drag at 30 deg of lean for 30 s, then 15 deg: after 60 s the gale mean is the flight's average,
    between the two, while the 15 s slow mean has moved e^-2 of the way back to the second; a minute later the
    gale mean has followed too. in_gale compares it with wind.gale_drag_m_s2 after
    wind.gale_min_observed_s."""
    strong, light = GRAVITY_M_S2 * math.tan(math.radians(30.0)), GRAVITY_M_S2 * math.tan(math.radians(15.0))
    samples = [_uav(0.05 * k, pitch=math.radians(-30.0 if k < 600 else -15.0)) for k in range(1201)]
    est = _run(samples)
    assert est.drag_gale_mean_m_s2 == pytest.approx(0.5 * (strong + light), rel=0.02)
    assert est.drag_mean_m_s2 == pytest.approx(light + (strong - light) * math.exp(-2.0), rel=0.02)
    for k in range(1201, 2401):
        est = observe_disturbance(est, _uav(0.05 * k, pitch=math.radians(-15.0)), CFG)
    assert est.drag_gale_mean_m_s2 < light + 0.4 * (strong - light)
    limit = dataclasses.replace(CFG, gale_drag_m_s2=0.9 * strong)
    early = _run(samples[:200])  # 10 s of a 30 deg lean: not yet
    assert early.drag_gale_mean_m_s2 > limit.gale_drag_m_s2
    assert not in_gale(early, limit)
    assert in_gale(_run(samples[:500]), limit)
    assert not in_gale(_run(samples[:500]), dataclasses.replace(CFG, gale_drag_m_s2=0.0))  # 0: off
    assert not in_gale(None, limit)
