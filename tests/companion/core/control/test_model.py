"""UAV prediction model (eq. 13-15) and its lifted horizon form."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.control.errors import ControlConfigError
from companion.core.control.model import axis_matrices, lift_axis, uav_model_matrices


def test_model_matrices_are_the_kronecker_form_of_eq_14_15() -> None:
    dt = 0.01
    d, e = uav_model_matrices(dt)
    d1 = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    e1 = np.array([[dt**3 / 6], [dt**2 / 2], [dt]])
    assert d.shape == (12, 12)
    assert e.shape == (12, 4)
    for axis in range(4):
        blk = slice(3 * axis, 3 * axis + 3)
        np.testing.assert_allclose(d[blk, blk], d1)
        np.testing.assert_allclose(e[blk, axis : axis + 1], e1)
    off_diag = d.copy()
    for axis in range(4):
        off_diag[3 * axis : 3 * axis + 3, 3 * axis : 3 * axis + 3] = 0.0
    assert np.all(off_diag == 0.0)


def test_constant_jerk_gives_the_closed_form_kinematics() -> None:
    d, e = axis_matrices(0.01)
    s = np.array([1.0, 2.0, 3.0])
    for _ in range(100):
        s = d @ s + e[:, 0] * 6.0
    t = 1.0
    expected = [1 + 2 * t + 3 * t**2 / 2 + t**3, 2 + 3 * t + 3 * t**2, 3 + 6 * t]
    np.testing.assert_allclose(s, expected, rtol=1e-12)


def test_lifted_rollout_matches_stepping_with_inputs_held_after_mc() -> None:
    lifted = lift_axis(0.01, 100, 40)
    rng = np.random.default_rng(1)
    s0 = rng.normal(size=3)
    u = rng.normal(size=40)
    d, e = axis_matrices(0.01)
    s = s0.copy()
    expected = np.zeros((3, 100))
    for m in range(100):
        s = d @ s + e[:, 0] * u[min(m, 39)]
        expected[:, m] = s
    y = lifted.rollout(s0, u)
    np.testing.assert_allclose(y.reshape(3, 100), expected, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(lifted.state_at(7, s0, u), expected[:, 6], rtol=1e-10)


def test_control_horizon_longer_than_prediction_is_refused() -> None:
    with pytest.raises(ControlConfigError, match="M_c=50"):
        lift_axis(0.01, 20, 50)
