"""Eq. 18 in its continuous reading: continuity and the barrier's shape."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from companion.core.control.landing_cost import contact_cost, landing_f, switch_height_m
from companion.core.control.records import LandingTerm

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


def _contact_j(heights_m: np.ndarray, tilt_sq: np.ndarray, width_m: float = 0.02) -> float:
    term = LandingTerm(
        deck_z_ned_m=np.zeros_like(tilt_sq), tilt_sq_rad2=tilt_sq, alpha_l=0.0, h_d_m=0.35, alpha_contact=1.0
    )
    return contact_cost(heights_m / width_m, *term.contact_weights())[0]


def test_contact_term_is_the_tilt_where_the_gear_first_meets_the_deck() -> None:
    """A plan that crosses the contact height pays that step's tilt², whatever its descent rate; a plan
    that stays above pays nothing; dipping and climbing again does not earn the later tilt back."""
    n = 200
    tilt_sq = np.linspace(0.0, 0.2, n) ** 2  # tilt grows along the horizon
    steps = np.arange(n)
    for rate_m_per_step in (0.005, 0.02, 0.1):  # slow, medium, fast crossing at step 80
        gear_m = (80 - steps) * rate_m_per_step
        assert abs(_contact_j(gear_m, tilt_sq) - tilt_sq[80]) < 0.03 * tilt_sq[80]
    assert _contact_j(np.full(n, 0.5), tilt_sq) < 1e-9
    dip_and_climb = np.where(steps < 120, (80 - steps) * 0.02, (steps - 160) * 0.02)
    assert abs(_contact_j(dip_and_climb, tilt_sq) - tilt_sq[80]) < 0.03 * tilt_sq[80]


@given(st.integers(min_value=0, max_value=2**32 - 1), st.booleans())
def test_contact_derivative_matches_finite_differences(seed: int, descending: bool) -> None:
    """Both paths: a plan going only down, and one that climbs in between."""
    rng = np.random.default_rng(seed)
    s_c = rng.normal(scale=3.0, size=30)
    if descending:
        s_c = np.sort(s_c)[::-1] + 0.01 * np.arange(30)[::-1]  # strictly decreasing
    d, tau0 = rng.normal(size=30), float(rng.uniform(0, 1))
    _, grad = contact_cost(s_c, d, tau0)
    assert grad is not None
    eps = 1e-6
    fd = [
        (contact_cost(s_c + eps * e, d, tau0)[0] - contact_cost(s_c - eps * e, d, tau0)[0]) / (2 * eps)
        for e in np.eye(30)
    ]
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-7)
