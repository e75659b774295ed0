"""The Kalman observer: exact discretisation, closed-form prediction, mode add/drop, PSD covariance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.waves import kalman
from companion.core.waves.records import AxisModes, IdentifiedModes

NOISE = kalman.NoiseModel(paper=False, q_mode=(1e-5, 1e-5, 1e-4), q_offset=(1e-5, 1e-5, 1e-4), p0=10.0)
PAPER = kalman.NoiseModel(paper=True, q_mode=(0.01,) * 3, q_offset=(0.01,) * 3, p0=10.0)


def _modes(t_ref: float, roll: list[tuple[float, float, float]]) -> IdentifiedModes:
    f, a, p = (np.array(x, dtype=float) for x in zip(*roll, strict=True))
    ax = AxisModes(freq_hz=f, amplitude=a, phase_rad=p)
    return IdentifiedModes(
        method="lsq-kf",
        t_ref_s=t_ref,
        window_s=60.0,
        fft_accuracy_hz=1 / 60,
        axes=(ax, AxisModes.empty(), AxisModes.empty()),
    )


def _filter_with(roll: list[tuple[float, float, float]], t_s: float = 10.0) -> kalman.ModeFilter:
    f = kalman.empty_filter(t_s, np.zeros(3), 1.0)
    return kalman.apply_modes(f, _modes(t_s, roll), PAPER, match_tolerance_hz=1e-3, filtered_axes=(0,))


def test_prediction_of_a_pure_sinusoid_matches_the_closed_form() -> None:
    f_hz, amp, phase = 0.13, 0.25, 1.1
    filt = _filter_with([(f_hz, amp, phase)])
    t = filt.t_s + np.linspace(-2.0, 5.0, 71)
    got = kalman.values_at(filt, t)[0]
    np.testing.assert_allclose(got, amp * np.sin(2 * np.pi * f_hz * (t - filt.t_s) + phase), atol=1e-12)


def test_exact_transition_equals_closed_form_over_any_step() -> None:
    f_hz, amp, phase = 0.21, 0.4, -0.7
    filt = _filter_with([(f_hz, amp, phase)])
    no_noise = kalman.NoiseModel(paper=True, q_mode=(0.0,) * 3, q_offset=(0.0,) * 3, p0=1.0)
    g = filt
    for dt in (0.03, 0.5, 3.7, 0.001, 11.0):  # uneven steps, including a long gap
        g = kalman.propagate(g, g.t_s + dt, no_noise)
    want = amp * math.sin(2 * math.pi * f_hz * (g.t_s - filt.t_s) + phase)
    assert g.x[0] == pytest.approx(want, abs=1e-12)


def test_amplitude_and_phase_use_atan2_and_hypot_in_every_quadrant() -> None:
    for phase in (0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi, 2.5, -2.5):
        filt = _filter_with([(0.1, 0.3, phase)])
        amp, ph = kalman.amplitude_phase(filt)
        assert amp[0] == pytest.approx(0.3)
        assert abs(math.remainder(ph[0] - phase, 2 * math.pi)) < 1e-12


def test_reidentification_keeps_surviving_modes_drops_vanished_adds_new() -> None:
    filt = _filter_with([(0.10, 0.3, 0.2), (0.20, 0.1, 1.0)])
    rng = np.random.default_rng(0)
    # Give the filter a history: a few updates make its state and covariance non-trivial.
    for _ in range(20):
        t = filt.t_s + 1 / 30
        filt = kalman.propagate(filt, t, NOISE)
        filt, _ = kalman.update(filt, np.array([rng.normal(0, 0.1)]), np.array([0]), np.array([1e-4]))
    i_keep = int(np.argmin(np.abs(filt.omega - 2 * np.pi * 0.10)))
    x_keep = filt.x[2 * i_keep : 2 * i_keep + 2].copy()
    P_keep = filt.P[2 * i_keep : 2 * i_keep + 2, 2 * i_keep : 2 * i_keep + 2].copy()
    new = _modes(filt.t_s - 0.5, [(0.1004, 0.29, 0.0), (0.31, 0.05, 0.7)])
    g = kalman.apply_modes(filt, new, NOISE, match_tolerance_hz=0.004, filtered_axes=(0, 1, 2))
    freqs = np.sort(g.omega / (2 * np.pi))
    np.testing.assert_allclose(freqs, [0.1004, 0.31])
    j = int(np.argmin(np.abs(g.omega - 2 * np.pi * 0.1004)))
    np.testing.assert_array_equal(g.x[2 * j : 2 * j + 2], x_keep)
    np.testing.assert_array_equal(g.P[2 * j : 2 * j + 2, 2 * j : 2 * j + 2], P_keep)
    # The new mode starts from the identification, propagated from t_ref to the filter's time.
    k = 1 - j
    amp, ph = kalman.amplitude_phase(g)
    assert amp[k] == pytest.approx(0.05)
    want = 0.7 + 2 * np.pi * 0.31 * 0.5
    assert abs(math.remainder(ph[k] - want, 2 * np.pi)) < 1e-9
    # Offsets keep their state.
    np.testing.assert_array_equal(g.x[-3:], filt.x[-3:])


def test_cluster_reinit_replaces_a_survivor_next_to_a_new_mode() -> None:
    filt = _filter_with([(0.10, 0.3, 0.2)])
    new = _modes(filt.t_s, [(0.1001, 0.2, 1.5), (0.108, 0.1, 0.0)])
    g = kalman.apply_modes(filt, new, NOISE, match_tolerance_hz=0.004, filtered_axes=(0,), cluster_hz=0.025)
    amp, _ = kalman.amplitude_phase(g)
    j = int(np.argmin(np.abs(g.omega - 2 * np.pi * 0.1001)))
    assert amp[j] == pytest.approx(0.2), "re-split neighbourhood: re-initialised"


@settings(max_examples=60, deadline=None)
@given(
    dts=st.lists(st.floats(1e-4, 5.0), min_size=1, max_size=25),
    zs=st.lists(st.floats(-1.0, 1.0), min_size=25, max_size=25),
    r=st.floats(1e-8, 1.0),
    paper=st.booleans(),
)
def test_covariance_stays_symmetric_psd(dts: list[float], zs: list[float], r: float, paper: bool) -> None:
    noise = PAPER if paper else NOISE
    filt = _filter_with([(0.05, 0.2, 0.0), (0.13, 0.1, 1.0), (0.131, 0.05, 2.0)])
    axes = np.array([0, 1, 2])
    for dt, z in zip(dts, zs, strict=False):
        filt = kalman.propagate(filt, filt.t_s + dt, noise)
        filt, innov = kalman.update(filt, np.array([z, 0.5 * z, -z]), axes, np.full(3, r))
        assert np.all(np.isfinite(innov))
        np.testing.assert_allclose(filt.P, filt.P.T, atol=1e-12)
        scale = max(1.0, float(np.max(np.abs(filt.P))))
        assert float(np.min(np.linalg.eigvalsh(filt.P))) >= -1e-9 * scale


def test_forecast_variance_is_the_covariance_propagated_to_each_lead() -> None:
    f = _filter_with([(0.1, 0.3, 0.2), (0.23, 0.1, 1.0)])
    rng = np.random.default_rng(3)
    for _ in range(20):  # a few updates give the covariance some structure
        f = kalman.propagate(f, f.t_s + 0.033, NOISE)
        f, _ = kalman.update(f, rng.normal(0.0, 0.1, 3), np.arange(3, dtype=np.intp), np.full(3, 1e-4))
    leads = np.array([0.0, 0.4, 1.0, 2.5])
    var = kalman.forecast_var(f, f.t_s + leads, NOISE)
    H = f.observation_matrix(np.arange(3, dtype=np.intp))
    for k, lead in enumerate(leads):
        ahead = kalman.propagate(f, f.t_s + lead, NOISE)  # one exact step: eq. 8 and eq. 9
        np.testing.assert_allclose(var[:, k], np.diag(H @ ahead.P @ H.T), rtol=1e-9, atol=1e-15)
    assert np.all(var[:, -1] > var[:, 0])  # the process noise grows it with the lead
