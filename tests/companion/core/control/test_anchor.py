"""The MPC's starting state: measured pose, previous plan's derivatives."""

from __future__ import annotations

import math

import numpy as np

from companion.core.control.anchor import plan_anchored_state
from companion.core.control.records import PredictedTrajectory
from companion.core.records import UavState


def test_anchored_state_takes_derivatives_from_a_fresh_plan() -> None:
    dt = 0.01
    t = 10.0 + dt * np.arange(1, 101)
    vel = np.array([0.5, -0.25, 0.1])
    pos = (t - 10.0)[:, None] * vel[None, :]
    plan = PredictedTrajectory(
        t_s=t, pos_ned_m=pos, yaw_rad=0.2 * (t - 10.0), deck_tilt_sq_rad2=np.zeros(100)
    )
    measured = UavState(
        t_s=10.05,
        pos_ned_m=(0.0, 0.0, -3.0),
        vel_ned_m_s=(3.0, 3.0, 3.0),
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=0.0,
    )
    ref = plan_anchored_state(measured, plan, 10.05, dt)
    np.testing.assert_allclose(ref.vel_ned_m_s, vel, atol=1e-9)
    np.testing.assert_allclose(ref.acc_ned_m_s2, 0.0, atol=1e-6)
    assert math.isclose(ref.yaw_rate_rad_s, 0.2, rel_tol=1e-9)
    assert ref.pos_ned_m == measured.pos_ned_m
    # a stale plan (or none) leaves the measured state alone
    assert plan_anchored_state(measured, plan, 11.0, dt) == measured
    assert plan_anchored_state(measured, None, 10.05, dt) == measured
