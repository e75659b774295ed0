"""The PX4-like commander in lockstep: modes, arming rules, the offboard gate and its failsafe."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.core.records import VelocitySetpoint
from sitl_sim.autopilot import CommandResult, LandedState, Px4Mode, custom_mode_of, mode_from_custom
from sitl_sim.lockstep import LockstepSim


class FlatDeck:
    """Test double of a deck-motion scenario: constant attitude and heave."""

    def __init__(self, roll_rad: float = 0.0, pitch_rad: float = 0.0, z_m: float = 0.0) -> None:
        self.v = (roll_rad, pitch_rad, z_m)

    def sample(
        self, t_s: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        t = np.asarray(t_s, dtype=np.float64)
        return tuple(np.full_like(t, v) for v in self.v)  # type: ignore[return-value]


def cfg_with(**sim: object) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update({"wind_mean_m_s": 0.0, "camera_mode": "off", **sim})
    return config_from_mapping(data)


def vel(sim: LockstepSim, n: float, e: float, d: float) -> VelocitySetpoint:
    return VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(n, e, d), yaw_rate_rad_s=0.0)


def airborne(**sim_cfg: object) -> LockstepSim:
    sim = LockstepSim(cfg_with(**sim_cfg), deck=FlatDeck())
    assert sim.arm() == CommandResult.ACCEPTED
    assert sim.takeoff(alt_m=5.0) == CommandResult.ACCEPTED
    sim.run_for(8.0)
    return sim


def test_custom_mode_encoding_is_px4s() -> None:
    assert custom_mode_of(Px4Mode.OFFBOARD) == 6 << 16
    assert custom_mode_of(Px4Mode.HOLD) == (4 << 16) | (3 << 24)
    assert custom_mode_of(Px4Mode.LAND) == (4 << 16) | (6 << 24)
    assert custom_mode_of(Px4Mode.TAKEOFF) == (4 << 16) | (2 << 24)
    assert custom_mode_of(Px4Mode.POSCTL) == 3 << 16
    for mode in Px4Mode:
        main, sub = mode.value
        assert mode_from_custom(main, sub) == mode
    assert mode_from_custom(9, 0) is None


def test_takeoff_climbs_to_the_requested_height_then_holds() -> None:
    sim = airborne()
    s = sim.uav_state()
    assert abs(s.pos_ned_m[2] - (-5.0 - 0.2)) < 0.3, f"hovering at z={s.pos_ned_m[2]:.2f} m"
    assert sim.mode == Px4Mode.HOLD
    assert sim.landed_state == LandedState.IN_AIR


def test_offboard_is_refused_without_a_fresh_setpoint_stream() -> None:
    sim = airborne()
    assert sim.set_mode(Px4Mode.OFFBOARD) == CommandResult.TEMPORARILY_REJECTED
    sim.offer_setpoint(vel(sim, 0, 0, 0))
    sim.step(1.5)  # older than COM_OF_LOSS_T = 1.0 s
    assert sim.set_mode(Px4Mode.OFFBOARD) == CommandResult.TEMPORARILY_REJECTED
    sim.offer_setpoint(vel(sim, 0, 0, 0))
    assert sim.set_mode(Px4Mode.OFFBOARD) == CommandResult.ACCEPTED


def test_velocity_setpoint_is_followed_within_px4_limits() -> None:
    sim = airborne()
    sim.offer_setpoint(vel(sim, 3.0, 0.0, 0.0))
    sim.set_mode(Px4Mode.OFFBOARD)
    peak_tilt = 0.0
    for _ in range(100):
        sim.offer_setpoint(vel(sim, 3.0, -1.0, 0.0))
        sim.step(0.05)
        s = sim.uav_state()
        peak_tilt = max(peak_tilt, math.acos(math.cos(s.roll_rad) * math.cos(s.pitch_rad)))
    s = sim.uav_state()
    assert abs(s.vel_ned_m_s[0] - 3.0) < 0.15, s.vel_ned_m_s
    assert abs(s.vel_ned_m_s[1] + 1.0) < 0.15, s.vel_ned_m_s
    assert peak_tilt <= sim.cfg.sim.mpc_tiltmax_air_rad + 1e-6
    # climb is clamped to MPC_Z_VEL_MAX_UP
    for _ in range(60):
        sim.offer_setpoint(vel(sim, 0.0, 0.0, -10.0))
        sim.step(0.05)
    assert abs(sim.uav_state().vel_ned_m_s[2] + sim.cfg.sim.mpc_z_vel_max_up_m_s) < 0.1


def test_offboard_loss_triggers_the_configured_failsafe_after_com_of_loss_t() -> None:
    for action, expected in (("hold", Px4Mode.HOLD), ("land", Px4Mode.LAND)):
        sim = airborne(com_obl_rc_act=action, com_of_loss_t_s=0.5)
        sim.offer_setpoint(vel(sim, 0.0, 0.0, 0.0))
        assert sim.set_mode(Px4Mode.OFFBOARD) == CommandResult.ACCEPTED
        t_last = sim.t_s
        sim.statustexts()
        sim.step(0.45)
        assert sim.mode == Px4Mode.OFFBOARD
        sim.step(0.1)
        assert sim.mode == expected
        assert sim.failsafe
        texts = [t for t in sim.statustexts() if t.text.startswith("Failsafe")]
        assert len(texts) == 1
        assert texts[0].severity == 4
        assert 0.5 <= texts[0].t_s - t_last <= 0.52


def test_disarm_in_the_air_is_denied_unless_forced_and_arm_needs_the_ground() -> None:
    sim = airborne()
    assert sim.disarm() == CommandResult.DENIED
    assert sim.armed
    assert sim.disarm(force=True) == CommandResult.ACCEPTED
    assert sim.arm() == CommandResult.DENIED  # falling, not landed


def test_land_mode_touches_down_reports_landed_and_auto_disarms() -> None:
    sim = airborne()
    assert sim.land() == CommandResult.ACCEPTED
    sim.run_for(1.0)
    assert sim.landed_state == LandedState.LANDING
    sim.run_for(10.0)
    assert sim.landed_state == LandedState.ON_GROUND
    td = sim.truth().touchdowns
    assert len(td) == 1
    assert td[0].surface.value == "home"
    assert td[0].outcome.value == "landed"
    assert abs(td[0].rel_normal_speed_m_s - sim.cfg.sim.mpc_land_speed_m_s) < 0.15
    sim.run_for(sim.cfg.sim.com_disarm_land_s + 0.1)
    assert not sim.armed


@settings(max_examples=25, deadline=None)
@given(n=st.floats(-30, 30), e=st.floats(-30, 30), d=st.floats(-30, 30), yaw_rate=st.floats(-5, 5))
def test_any_setpoint_keeps_tilt_and_climb_within_limits(
    n: float, e: float, d: float, yaw_rate: float
) -> None:
    sim = LockstepSim(cfg_with(start_alt_m=20.0), deck=FlatDeck())
    sim.offer_setpoint(VelocitySetpoint(t_s=0.0, vel_ned_m_s=(n, e, d), yaw_rate_rad_s=yaw_rate))
    assert sim.set_mode(Px4Mode.OFFBOARD) == CommandResult.ACCEPTED
    c = sim.cfg.sim
    for _ in range(20):
        sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(n, e, d), yaw_rate_rad_s=yaw_rate))
        sim.step(0.1)
        s = sim.uav_state()
        assert math.acos(math.cos(s.roll_rad) * math.cos(s.pitch_rad)) <= c.mpc_tiltmax_air_rad + 1e-6
        assert -c.mpc_z_vel_max_up_m_s - 0.3 <= s.vel_ned_m_s[2] <= c.mpc_z_vel_max_dn_m_s + 0.3
        assert abs(s.yaw_rate_rad_s) <= c.mpc_yawrauto_max_rad_s + 1e-9
