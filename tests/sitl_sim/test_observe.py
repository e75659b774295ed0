"""Observation models feeding the companion's estimators: the default method must beat the baselines."""

from __future__ import annotations

import numpy as np
import pytest

from companion.config.sections.waves import WavesConfig
from companion.core.records import DeckPrediction
from companion.core.waves import make_estimator
from sitl_sim.observe import make_observation_model, observe
from sitl_sim.seas import SeaError, make_deck_motion


def _rms_1s(method: str, seed: int) -> float:
    deck = make_deck_motion("harsh", seed)
    stream = observe(deck, make_observation_model("vision"), t_start_s=0.0, duration_s=80.0, seed=seed)
    est = make_estimator(WavesConfig(), method)
    state = est.init()
    errs: list[float] = []
    for k, obs in enumerate(stream.records()):
        state = est.observe(state, obs)
        if est.identify_due(state, obs.t_s):
            state, window = est.begin_identification(state, obs.t_s)
            state = est.apply_identification(state, est.identify(window))
        if obs.t_s > 60.0 and k % 10 == 0:
            pred = est.predict(state, obs.t_s + 1.0, 0.1, 1)
            assert isinstance(pred, DeckPrediction)
            r, p, _ = deck.sample(np.array([obs.t_s + 1.0]))
            errs += [float(pred.roll_rad[0] - r[0]), float(pred.pitch_rad[0] - p[0])]
    return float(np.sqrt(np.mean(np.square(errs))))


def test_default_estimator_beats_ar_and_the_paper_on_a_harsh_sea() -> None:
    rms = {m: _rms_1s(m, seed=11) for m in (WavesConfig().method, "ar", "paper-fft-kf")}
    best = WavesConfig().method
    assert rms[best] <= 0.025, f"1 s RMS {rms[best]:.4f} rad, target 0.025"
    assert rms[best] < rms["ar"], rms
    assert rms[best] < rms["paper-fft-kf"], rms


def test_imu_stream_is_100_hz_low_noise_without_drops() -> None:
    deck = make_deck_motion("calm", 0)
    s = observe(deck, make_observation_model("imu"), t_start_s=5.0, duration_s=10.0, seed=0)
    assert s.t_s.size == 1000
    assert float(s.t_s[0]) == pytest.approx(5.0, abs=0.003)
    r, _, _ = deck.sample(s.t_s)
    assert float(np.std(s.roll_rad - r)) == pytest.approx(0.002, rel=0.15)


def test_unknown_observation_model_is_a_clear_error() -> None:
    with pytest.raises(SeaError, match="sonar"):
        make_observation_model("sonar")
