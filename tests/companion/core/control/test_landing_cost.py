"""Eq. 18 in its continuous reading: continuity and the barrier's shape."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from companion.core.control.landing_cost import landing_f, switch_height_m

H_D = 1.1


def test_f_is_continuous_everywhere_including_the_switch() -> None:
    z = np.linspace(-0.5, 4.0, 450_001)  # 1e-5 m spacing
    f = landing_f(z, H_D)[0]
    jumps = np.abs(np.diff(f))
    # the steepest slope is the lower sigmoid's 25 1/m: 1e-5 m may move f by at most 2.5e-4
    assert jumps.max() < 3e-4, f"largest jump {jumps.max():.2e} at z={z[np.argmax(jumps)]:.5f} m"
    zs = switch_height_m(H_D)
    assert abs(zs - 0.1625) < 1e-12
    left, right = landing_f(np.array([zs - 1e-9, zs + 1e-9]), H_D)[0]
    assert abs(left - right) < 1e-8


def test_barrier_shape_plateau_between_deck_and_waiting_height() -> None:
    f = lambda z: float(landing_f(np.array([z]), H_D)[0][0])  # noqa: E731
    assert f(0.0) < 1e-4  # touchdown is free
    assert abs(f(0.1) - 0.5) < 1e-12  # the deck barrier's midpoint
    assert min(f(z) for z in np.linspace(0.2, 0.6, 41)) > 0.95  # plateau: expensive while tilted
    assert abs(f(H_D) - 0.5) < 1e-12  # h_d marks the waiting region's edge
    assert f(H_D + 0.6) < 0.02  # waiting above h_d is cheap
    z = np.linspace(0.2, 4.0, 200)
    assert np.all(np.diff(landing_f(z, H_D)[0]) <= 1e-15), "f must fall monotonically above the plateau"


@given(st.floats(min_value=-0.3, max_value=3.0), st.floats(min_value=0.3, max_value=3.0))
def test_derivatives_match_finite_differences(z: float, h_d: float) -> None:
    zs = switch_height_m(h_d)
    if abs(z - zs) < 1e-4:
        return  # the kink where the branches meet
    eps = 1e-6
    f, df, d2f = landing_f(np.array([z - eps, z, z + eps]), h_d)
    assert abs((f[2] - f[0]) / (2 * eps) - df[1]) < 1e-4 * max(1.0, abs(df[1]))
    assert abs((df[2] - df[0]) / (2 * eps) - d2f[1]) < 1e-3 * max(1.0, abs(d2f[1]))
