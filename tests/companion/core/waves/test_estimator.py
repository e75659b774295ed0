"""The estimator as the app and mission use it: observe, identify, predict, health, bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.config.loader import loads_config
from companion.config.sections.waves import WavesConfig, wave_methods
from companion.core.records import DeckObservation, DeckPrediction
from companion.core.waves import ESTIMATOR_METHODS, NotReady, UnknownMethodError, make_estimator
from companion.core.waves.estimator import WaveEstimator, WavesState
from companion.core.waves.methods.paper_fft_kf import PaperFftKfConfig
from companion.core.waves.samples import SampleLog


def _obs(t: float, roll: float, pitch: float = 0.0, z: float = 0.0) -> DeckObservation:
    return DeckObservation(
        t_s=t,
        pos_ned_m=(0.0, 0.0, z),
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=0.0,
        tilt_noise_rad=0.01,
        pos_noise_m=0.02,
    )


def _deck(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    roll = 0.25 * np.sin(2 * np.pi * 0.11 * t + 0.3) + 0.1 * np.sin(2 * np.pi * 0.19 * t)
    pitch = 0.15 * np.sin(2 * np.pi * 0.09 * t + 1.0)
    z = 0.3 * np.sin(2 * np.pi * 0.1 * t + 2.0)
    return roll, pitch, z


def _times(t0: float, t1: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(t0, t1, 1 / 30) + rng.uniform(-0.004, 0.004, round((t1 - t0) * 30))
    return t[rng.uniform(size=t.size) > 0.05]


def _feed(est: WaveEstimator, state: WavesState, t: np.ndarray, noise: float = 0.0) -> WavesState:
    rng = np.random.default_rng(1)
    r, p, z = _deck(t)
    for k in range(t.size):
        state = est.observe(
            state, _obs(float(t[k]), r[k] + rng.normal(0, noise), p[k] + rng.normal(0, noise), z[k])
        )
        if est.identify_due(state, float(t[k])):
            state, window = est.begin_identification(state, float(t[k]))
            state = est.apply_identification(state, est.identify(window))
    return state


def test_every_configured_method_is_registered_and_unknown_is_an_error() -> None:
    assert set(ESTIMATOR_METHODS) == set(wave_methods())
    for m in wave_methods():
        assert make_estimator(WavesConfig(), m).method == m
    with pytest.raises(UnknownMethodError, match="kalman9000"):
        make_estimator(WavesConfig(), "kalman9000")
    cfg = loads_config('[waves]\nmethod = "ar"\n')
    assert make_estimator(cfg.waves).method == "ar"


def test_not_ready_before_anything_is_identified_never_a_fake_prediction() -> None:
    est = make_estimator(WavesConfig(), "lsq-kf")
    state = est.init()
    assert isinstance(est.predict(state, 0.0, 0.01, 100), NotReady)
    state = _feed(est, state, _times(0.0, 5.0))
    out = est.predict(state, 5.0, 0.01, 100)
    assert isinstance(out, NotReady)
    assert "identified" in out.reason
    h = est.health(state, 5.0)
    assert not h.ready
    assert not h.confident


@pytest.mark.parametrize("method", ["lsq-kf", "paper-fft-kf"])
def test_clean_deck_is_predicted_and_confidence_is_reached(method: str) -> None:
    est = make_estimator(WavesConfig(), method)
    state = _feed(est, est.init(), _times(0.0, 60.0), noise=0.005)
    t_last = state.log.last_t_s
    pred = est.predict(state, t_last, 0.01, 101)
    assert isinstance(pred, DeckPrediction)
    r, p, z = _deck(pred.times_s())
    err = np.hypot(pred.roll_rad - r, pred.pitch_rad - p)
    h = est.health(state, t_last)
    if method == "lsq-kf":
        assert float(np.max(err)) < 0.01, f"1 s prediction error up to {np.max(err):.4f} rad"
        assert float(np.max(np.abs(pred.z_ned_m - z))) < 0.02, "lsq-kf predicts heave"
        assert h.confident, h.reason
        assert h.skill_1p0_rad < 0.02
    else:
        # 60 s of data is a 0.0167 Hz FFT accuracy: the paper's gate (0.01 Hz) is not met yet.
        assert not h.confident
        assert 1 / 60 <= h.fft_accuracy_hz <= 1 / 50, "resolution of the last (<= 60 s) window"
        assert h.fft_accuracy_hz > PaperFftKfConfig().fft_accuracy_threshold_hz
        assert h.n_modes[0] >= 2
        assert h.n_modes[2] == 0


def test_bad_samples_are_rejected_counted_and_never_reach_the_filter() -> None:
    est = make_estimator(WavesConfig(), "lsq-kf")
    state = _feed(est, est.init(), _times(0.0, 40.0))
    before = est.predict(state, 40.0, 0.05, 20)
    t_last = state.log.last_t_s
    bad = [
        _obs(t_last, 0.3),  # duplicate timestamp
        _obs(t_last - 1.0, 0.3),  # out of order
        _obs(t_last + 0.01, 3.0),  # absurd roll
    ]
    nan_obs = _obs(t_last + 0.02, 0.0)
    object.__setattr__(nan_obs, "roll_rad", math.nan)  # as if a corrupt record slipped through
    for o in [*bad, nan_obs]:
        state = est.observe(state, o)
    rej = est.health(state, t_last).rejected
    assert (rej.duplicate, rej.out_of_order, rej.out_of_range, rej.non_finite) == (1, 1, 1, 1)
    assert rej.total == 4
    after = est.predict(state, 40.0, 0.05, 20)
    assert isinstance(before, DeckPrediction)
    assert isinstance(after, DeckPrediction)
    np.testing.assert_array_equal(before.roll_rad, after.roll_rad)


@pytest.mark.parametrize("method", ["lsq-kf", "paper-fft-kf", "ar", "hold"])
def test_long_gap_drops_confidence_and_it_recovers(method: str) -> None:
    paper = PaperFftKfConfig(fft_accuracy_threshold_hz=0.05)
    cfg = dataclasses.replace(WavesConfig(), methods=WavesConfig().methods.with_record(paper))
    est = make_estimator(cfg, method)
    state = _feed(est, est.init(), _times(0.0, 50.0))
    # The stream stops for 30 s: predictions stay finite, confidence drops.
    for t in (52.0, 65.0, 80.0):
        pred = est.predict(state, t, 0.01, 100)
        if isinstance(pred, DeckPrediction):
            assert np.all(np.isfinite(pred.roll_rad))
        assert not est.health(state, t).confident
    state = _feed(est, state, _times(80.0, 120.0, seed=3))
    h = est.health(state, state.log.last_t_s)
    if method == "lsq-kf":
        assert h.confident, f"{method} did not recover: {h.reason}"
    assert h.n_skill_0p5 >= WavesConfig().min_skill_samples, "skill checks resume after the gap"
    assert h.last_obs_age_s < 0.1


def test_identification_runs_on_a_snapshot_while_observations_continue() -> None:
    """The app runs identify() in an executor; observations that arrive meanwhile are kept."""
    est = make_estimator(WavesConfig(), "lsq-kf")
    state = _feed(est, est.init(), _times(0.0, 30.0))
    state, window = est.begin_identification(state, 30.0)
    assert not est.identify_due(state, 30.5), "no second identification while one is in flight"
    later = _times(30.0, 31.0, seed=5)
    r, p, z = _deck(later)
    for k in range(later.size):
        state = est.observe(state, _obs(float(later[k]), r[k], p[k], z[k]))
    state = est.apply_identification(state, est.identify(window))
    filt = state.method_state.modal.filt
    assert filt is not None
    assert filt.t_s == state.log.last_t_s
    pred = est.predict(state, state.log.last_t_s, 0.1, 11)
    assert isinstance(pred, DeckPrediction)
    rr, _, _ = _deck(pred.times_s())
    assert float(np.max(np.abs(pred.roll_rad - rr))) < 0.02


def test_sample_log_values_are_persistent_under_branching() -> None:
    log = SampleLog.empty(keep_s=100.0, capacity=16)
    for k in range(10):
        log = log.append(float(k), float(k), 0.0, 0.0)
    a = log.append(10.0, 100.0, 0.0, 0.0)
    b = log.append(10.0, 200.0, 0.0, 0.0)  # a branch from the same value
    assert a.window(0.0)[1][0, -1] == 100.0
    assert b.window(0.0)[1][0, -1] == 200.0
    assert log.n == 10
    assert a.n == b.n == 11
    for k in range(11, 40):  # growth past the capacity keeps history
        a = a.append(float(k), float(k), 0.0, 0.0)
    t, _ = a.window(0.0)
    np.testing.assert_array_equal(t, np.arange(0.0, 40.0))


def test_the_modes_forecast_carries_a_std_when_asked_and_none_by_default() -> None:
    def predicted(scale: float) -> DeckPrediction:
        cfg = loads_config(f"[waves.lsq-kf]\nmodal_std_scale = {scale}\n").waves
        est = make_estimator(cfg, "lsq-kf")
        pred = est.predict(_feed(est, est.init(), _times(0.0, 40.0), noise=0.01), 40.0, 0.25, 9)
        assert isinstance(pred, DeckPrediction)
        return pred

    off, one, two = predicted(0.0), predicted(1.0), predicted(2.0)
    assert not off.has_std  # the default: the modes give none
    np.testing.assert_array_equal(one.roll_rad, off.roll_rad)  # the same forecast
    assert one.roll_std_rad is not None
    assert two.roll_std_rad is not None
    assert np.all(one.roll_std_rad > 0.0)
    assert one.roll_std_rad[-1] > one.roll_std_rad[0]  # wider two seconds ahead than now
    np.testing.assert_allclose(two.roll_std_rad, 2.0 * one.roll_std_rad)  # roll is on its modes
