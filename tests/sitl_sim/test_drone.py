"""The PX4-like velocity controller in wind: trim at start, holding station in a gale, the tilt limit."""

from __future__ import annotations

import math

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.core.records import VelocitySetpoint
from sitl_sim.autopilot import Px4Mode
from sitl_sim.drone import DroneState, VelocityController
from sitl_sim.lockstep import LockstepSim


def _cfg(**sim: object) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(
        {"camera_mode": "off", "turbulence_scale": 0.0, "gust_rate_hz": 0.0, "start_alt_m": 5.0, **sim}
    )
    return config_from_mapping(data)


def _hold_zero_velocity(sim: LockstepSim, seconds: float) -> float:
    """Stream zero-velocity set points; the largest horizontal distance from the start, m."""
    n0, e0 = sim.world.drone.n_m, sim.world.drone.e_m
    worst = 0.0
    for k in range(round(seconds * 20)):
        sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(0.0, 0.0, 0.0), yaw_rate_rad_s=0.0))
        if k == 0:
            sim.set_mode(Px4Mode.OFFBOARD)
        sim.step(0.05)
        s = sim.world.drone
        worst = max(worst, math.hypot(s.n_m - n0, s.e_m - e0))
    return worst


def test_a_drone_started_in_a_steady_gale_is_in_trim() -> None:
    sim = LockstepSim(_cfg(wind_mean_m_s=15.0))
    s = sim.world.drone
    # 15 m/s of drag on 4 kg: (0.08 * 225 + 0.2 * 15) / 4 = 5.25 m/s^2 -> 28 deg nose down into a north wind
    assert math.degrees(s.pitch_rad) < -25.0
    assert _hold_zero_velocity(sim, 5.0) < 0.1


def test_a_sudden_gale_is_ridden_out_the_integrator_is_not_frozen_by_the_acc_limit() -> None:
    """From calm trim into 15 m/s: the P part saturates MPC_ACC_HOR at once; the integrator must still
    build the lean (with it frozen the drone drifted downwind for ever at ~3 m/s)."""
    sim = LockstepSim(_cfg(wind_mean_m_s=0.0))
    sim.world.wind._mean = 15.0  # the gale arrives after the start-up trim
    _hold_zero_velocity(sim, 20.0)
    s = sim.world.drone
    assert abs(s.vn_m_s) < 0.2  # stopped drifting
    assert math.degrees(s.pitch_rad) < -25.0


def test_the_tilt_limit_still_bounds_a_wind_beyond_the_drones_reach() -> None:
    cfg = _cfg(wind_mean_m_s=0.0, mpc_tiltmax_air_rad=0.35)
    ctl = VelocityController(cfg.sim)
    s = DroneState(vn_m_s=-5.0)
    for _ in range(2000):  # 20 s asking for 0 m/s while moving at -5 m/s: the output stays at the limit
        cmd = ctl.update(s, 0.0, 0.0, 0.0, 0.0, 0.01)
    assert abs(cmd.pitch_rad) <= 0.35 + 1e-9
    assert ctl.sat_tilt
    # tracking anti-windup keeps the integrator near what the limit lets through, not growing for ever
    assert math.hypot(ctl.i_n, ctl.i_e) < 2.0 * 9.81 * math.tan(0.35)


def test_the_wind_limits_of_the_default_drone() -> None:
    from sitl_sim.drone import wind_limits

    sim = Config().sim
    at12 = wind_limits(sim, 12.0)
    assert math.isclose(at12.drag_m_s2, (0.08 * 144.0 + 0.2 * 12.0) / 4.0)
    assert math.isclose(math.degrees(at12.trim_tilt_rad), 19.5, abs_tol=0.1)
    # at MPC_TILTMAX_AIR (45 deg: 9.81 m/s^2 of lean) the drag equals g at ~21 m/s
    top = wind_limits(sim, at12.max_wind_m_s)
    assert math.isclose(top.margin_m_s2, 0.0, abs_tol=1e-9)
    assert 20.0 < at12.max_wind_m_s < 22.0
    weak = wind_limits(_cfg(thrust_to_weight=1.2).sim, 12.0)  # thrust, not tilt, binds: sqrt(1.44-1) g
    assert weak.max_wind_m_s < at12.max_wind_m_s
    assert math.isclose(
        wind_limits(_cfg(thrust_to_weight=1.2).sim, weak.max_wind_m_s).margin_m_s2, 0.0, abs_tol=1e-9
    )
