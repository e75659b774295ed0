"""UAV prediction model (eq. 13-15) and its lifted horizon form."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.control.errors import ControlConfigError
from companion.core.control.model import axis_matrices, lagged_axis_matrices, lift_axis, uav_model_matrices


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


def _euler_lagged(s0: np.ndarray, jerk: float, dt_s: float, lag_s: float, n: int) -> np.ndarray:
    """ṗ = w, ẇ = (v_c - w)/τ, v̇_c = a_c, ȧ_c = u integrated with 1000 Euler substeps per step."""
    s = s0.astype(float).copy()
    h = dt_s / 1000.0
    for _ in range(1000 * n):
        _, w, v_c, a_c = s
        s = s + h * np.array([w, (v_c - w) / lag_s, a_c, jerk])
    return s


def test_lagged_axis_is_the_exact_discretisation_of_the_lag_and_triple_integrator() -> None:
    d, e = lagged_axis_matrices(0.01, 0.25)
    s0 = np.array([1.0, -0.5, 0.8, 2.0])
    s = s0.copy()
    for _ in range(20):
        s = d @ s + e[:, 0] * 3.0
    np.testing.assert_allclose(s, _euler_lagged(s0, 3.0, 0.01, 0.25, 20), rtol=2e-4, atol=1e-6)
    # the command part is the paper's triple integrator: v_c, a_c advance exactly as eq. 14-15's v, a
    d3, e3 = axis_matrices(0.01)
    np.testing.assert_allclose(d[2:, 2:], d3[1:, 1:], atol=1e-15)
    np.testing.assert_allclose(e[2:, 0], e3[1:, 0], atol=1e-15)


def test_lagged_lift_rows_are_the_vehicle_and_the_command() -> None:
    lag = 0.25
    lifted = lift_axis(0.01, 100, 40, lag_s=lag)
    assert lifted.psi.shape == (300, 4)
    rng = np.random.default_rng(2)
    s0 = rng.normal(size=4)
    u = rng.normal(size=40)
    d, e = lagged_axis_matrices(0.01, lag)
    s = s0.copy()
    states = np.zeros((4, 100))
    for m in range(100):
        s = d @ s + e[:, 0] * u[min(m, 39)]
        states[:, m] = s
    y = lifted.rollout(s0, u).reshape(3, 100)
    np.testing.assert_allclose(y[0], states[0], rtol=1e-10, atol=1e-12)  # vehicle position
    np.testing.assert_allclose(y[1], states[1], rtol=1e-10, atol=1e-12)  # vehicle velocity w
    np.testing.assert_allclose(y[2], (states[2] - states[1]) / lag, rtol=1e-9, atol=1e-10)  # ẇ
    cmd = lifted.command(s0, u).reshape(2, 100)
    np.testing.assert_allclose(cmd, states[2:], rtol=1e-10, atol=1e-12)


def test_without_a_lag_the_command_rows_are_the_plan_velocity_and_acceleration() -> None:
    lifted = lift_axis(0.01, 50, 20)
    s0 = np.array([0.3, -1.0, 0.5])
    u = np.linspace(-2.0, 2.0, 20)
    y = lifted.rollout(s0, u)
    np.testing.assert_array_equal(lifted.command(s0, u), y[50:])


def test_a_negative_lag_is_refused() -> None:
    with pytest.raises(ControlConfigError, match="lag"):
        lift_axis(0.01, 20, 10, lag_s=-0.1)
