"""The prediction limit: exact on a known sinusoid, calibrated, and no worse than a real estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.predict_limit import LimitPredictor
from sitl_sim.observe import make_observation_model, observe
from sitl_sim.seas import DeckMotion, SineModes, make_deck_motion


def test_a_single_known_sine_is_predicted_to_the_noise_floor() -> None:
    roll = SineModes(freq_hz=np.array([0.1]), amplitude=np.array([0.3]), phase_rad=np.array([0.4]))
    pitch = SineModes(freq_hz=np.array([0.07]), amplitude=np.array([0.2]), phase_rad=np.array([1.0]))
    t = np.arange(0.0, 40.0, 1.0 / 30.0)
    rng = np.random.default_rng(0)
    y = np.vstack([roll.evaluate(t), pitch.evaluate(t)]) + rng.normal(0.0, 0.01, (2, t.size))
    lim = LimitPredictor(roll=roll, pitch=pitch, noise_var_rad2=1e-4, window_s=20.0)
    mean, std = lim.predict(t, y, 39.0, np.array([1.0]))
    assert abs(mean[0, 0] - roll.evaluate(np.array([40.0]))[0]) < 4e-3
    assert abs(mean[1, 0] - pitch.evaluate(np.array([40.0]))[0]) < 4e-3
    assert np.all(std < 4e-3)


def test_rough_limit_is_calibrated_and_below_the_noise_free_hold() -> None:
    m = make_deck_motion("rough", 5)
    assert isinstance(m, DeckMotion)
    model = make_observation_model("vision")
    s = observe(m, model, t_start_s=0.0, duration_s=52.0, seed=5)
    lim = LimitPredictor(
        roll=m.roll, pitch=m.pitch, noise_var_rad2=model.angle_sigma_rad**2, window_s=12.0, max_horizon_s=1.0
    )
    y = np.vstack([s.roll_rad, s.pitch_rad])
    z: list[float] = []
    err: list[float] = []
    hold: list[float] = []
    for k in range(int(np.searchsorted(s.t_s, 40.0)), s.t_s.size, 30):
        t0 = float(s.t_s[k])
        mean, std = lim.predict(s.t_s, y, t0, np.array([1.0]))
        r, p, _ = m.sample(np.array([t0 + 1.0]))
        r0, p0, _ = m.sample(np.array([t0]))
        e = np.array([mean[0, 0] - r[0], mean[1, 0] - p[0]])
        err.extend(e)
        hold.extend([r0[0] - r[0], p0[0] - p[0]])
        z.extend(np.abs(e) / std[:, 0])
    assert math.sqrt(np.mean(np.square(err))) < 0.5 * math.sqrt(np.mean(np.square(hold)))
    assert 0.75 < float(np.mean(np.array(z) < 1.645)) <= 1.0


def test_heave_sharing_the_roll_components_sharpens_the_roll_limit() -> None:
    # Roll seen through heavy noise; heave is the same sine (2 m per rad) seen almost noise-free.
    roll = SineModes(freq_hz=np.array([0.13]), amplitude=np.array([0.3]), phase_rad=np.array([0.4]))
    pitch = SineModes(freq_hz=np.array([0.07]), amplitude=np.array([0.2]), phase_rad=np.array([1.0]))
    heave = SineModes(freq_hz=np.array([0.13]), amplitude=np.array([0.6]), phase_rad=np.array([0.4]))
    t = np.arange(0.0, 12.0, 1.0 / 30.0)
    rng = np.random.default_rng(1)
    noise = np.vstack([rng.normal(0.0, 0.1, (2, t.size)), rng.normal(0.0, 0.001, (1, t.size))])
    y = np.vstack([roll.evaluate(t), pitch.evaluate(t), heave.evaluate(t)]) + noise
    alone = LimitPredictor(
        roll=roll, pitch=pitch, noise_var_rad2=0.01, window_s=4.0, dense_s=4.0, max_horizon_s=1.0
    )
    joint = LimitPredictor(
        roll=roll,
        pitch=pitch,
        noise_var_rad2=0.01,
        heave=heave,
        heave_noise_var_m2=1e-6,
        window_s=4.0,
        dense_s=4.0,
        max_horizon_s=1.0,
    )
    truth = roll.evaluate(np.array([12.0]))[0]
    _, s2 = alone.predict(t, y[:2], 11.0, np.array([1.0]))
    m3, s3 = joint.predict(t, y, 11.0, np.array([1.0]))
    assert s3[0, 0] < 0.1 * s2[0, 0], (s3, s2)
    assert abs(m3[0, 0] - truth) < 5e-3
    assert s3[1, 0] > 0.5 * s2[1, 0]  # pitch shares nothing with heave: no help
    with pytest.raises(ValueError, match="3 observed axes"):
        joint.predict(t, y[:2], 11.0, np.array([1.0]))
