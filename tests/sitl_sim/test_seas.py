"""Truth-side deck motion: reproducible, calibrated, vectorised."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_sim.observe import make_observation_model, observe
from sitl_sim.seas import SCENARIOS, SeaError, make_deck_motion


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_same_seed_same_motion_and_shapes(scenario: str) -> None:
    t = np.linspace(0.0, 30.0, 301).reshape(7, 43)
    a = make_deck_motion(scenario, 3).sample(t)
    b = make_deck_motion(scenario, 3).sample(t)
    c = make_deck_motion(scenario, 4).sample(t)
    for x, y in zip(a, b, strict=True):
        assert x.shape == t.shape
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a[0], c[0])


def test_unknown_scenario_is_a_clear_error() -> None:
    with pytest.raises(SeaError, match="stormy"):
        make_deck_motion("stormy", 0)


def test_paper_gazebo_has_the_authors_modes() -> None:
    m = make_deck_motion("paper-gazebo", 0)
    np.testing.assert_allclose(m.roll.freq_hz, [0.1, 0.13, 0.011, 0.05, 0.03])
    np.testing.assert_allclose(m.roll.amplitude.sum(), 0.74)
    np.testing.assert_allclose(m.pitch.amplitude.sum(), 0.49)


def test_tilt_is_arccos_of_cos_roll_cos_pitch() -> None:
    m = make_deck_motion("harsh", 1)
    t = np.linspace(0, 20, 50)
    r, p, _ = m.sample(t)
    np.testing.assert_allclose(m.tilt_rad(t), np.arccos(np.cos(r) * np.cos(p)))


def test_harsh_calibration_fractions_of_time_near_level() -> None:
    """Over 30 seeds x 600 s: within 10 deg ~15 % of the time, within 20 deg ~half (measured 14.5/49.2 %)."""
    t = np.arange(0.0, 600.0, 0.2)
    tilts = np.concatenate([make_deck_motion("harsh", s).tilt_rad(t) for s in range(30)])
    within10 = float(np.mean(tilts < math.radians(10.0)))
    within20 = float(np.mean(tilts < math.radians(20.0)))
    assert 0.11 <= within10 <= 0.19, f"within 10 deg {within10:.3f}, want ~0.15"
    assert 0.42 <= within20 <= 0.58, f"within 20 deg {within20:.3f}, want ~0.5"
    for s in range(30):
        m = make_deck_motion("harsh", s)
        main_modes = m.roll.freq_hz >= 1.0 / 12.0
        assert 4 <= int(main_modes.sum()) <= 5
        assert 0.5 - 1e-9 <= float(m.roll.amplitude[main_modes].sum()) <= 0.8 + 1e-9


def test_irregular_is_broadband_and_moderate() -> None:
    m = make_deck_motion("irregular", 2)
    assert m.roll.n > 100
    r, _, z = m.sample(np.arange(0.0, 600.0, 0.1))
    assert 0.03 < float(r.std()) < 0.3
    assert 0.1 < float(z.std()) < 1.5


def test_vision_stream_is_uneven_with_drops_and_bounded_noise() -> None:
    m = make_deck_motion("paper-gazebo", 0)
    s = observe(m, make_observation_model("vision"), t_start_s=0.0, duration_s=100.0, seed=1)
    dt = np.diff(s.t_s)
    assert np.all(dt > 0.0)
    assert 0.03 < float(np.mean(1.0 - s.t_s.size / 3000.0)) < 0.07
    assert float(dt.std()) > 0.002
    r, _, _ = m.sample(s.t_s)
    err = s.roll_rad - r
    assert float(np.max(np.abs(err))) <= 0.02
    assert float(err.std()) == pytest.approx(0.02 / math.sqrt(3.0), rel=0.1)
    recs = s.records()
    assert recs[5].t_s == s.t_s[5]
    assert recs[5].roll_rad == s.roll_rad[5]


def test_rough_is_as_rough_as_harsh_with_a_continuous_spectrum() -> None:
    """Over 20 seeds x 600 s: within 10 deg 15-30 % of the time (measured 22.8 % on 30 seeds), and no
    handful of lines carries the motion (the ten largest of 1040 roll components hold < 40 % of its
    variance; the lightly damped roll resonance makes it narrow-band, as real roll is)."""
    t = np.arange(0.0, 600.0, 0.2)
    tilts = np.concatenate([make_deck_motion("rough", s).tilt_rad(t) for s in range(20)])
    within10 = float(np.mean(tilts < math.radians(10.0)))
    assert 0.15 <= within10 <= 0.30, f"within 10 deg {within10:.3f}"
    m = make_deck_motion("rough", 3)
    var = np.sort(m.roll.amplitude**2)[::-1]
    assert m.roll.n > 500
    assert float(var[:10].sum() / var.sum()) < 0.4


def test_swell_has_two_peaks() -> None:
    """Heave carries both systems: 30-70 % of its variance below 0.11 Hz (the swell met by the boat;
    measured 37-58 % on seeds 0-7), the rest from the wind sea."""
    for seed in range(5):
        m = make_deck_motion("swell", seed)
        f, e = m.heave.freq_hz, m.heave.amplitude**2
        low = float(e[f < 0.11].sum() / e.sum())
        assert 0.3 < low < 0.7, f"seed {seed}: heave share below 0.11 Hz {low:.2f}"


def test_spectral_seas_are_reproducible_and_heave_is_ned() -> None:
    a = make_deck_motion("rough", 10001)
    b = make_deck_motion("rough", 10001)
    np.testing.assert_array_equal(a.heave.amplitude, b.heave.amplitude)
    _, _, z = a.sample(np.arange(0.0, 300.0, 0.1))
    assert 0.3 < float(z.std()) < 3.0
