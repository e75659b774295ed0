"""ar-kf: the signal model in a Kalman filter, its forecast and its calibrated std."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.config.sections.waves import WavesConfig
from companion.core.records import DeckPrediction
from companion.core.waves import ar_kf, make_estimator
from sitl_sim.observe import make_observation_model, observe
from sitl_sim.seas import make_deck_motion


def _stream(scenario: str, seed: int, duration_s: float):  # type: ignore[no-untyped-def]
    m = make_deck_motion(scenario, seed)
    model = make_observation_model("vision")
    s = observe(m, model, t_start_s=0.0, duration_s=duration_s, seed=seed)
    v = np.vstack([s.roll_rad, s.pitch_rad, s.z_ned_m])
    nv = np.array([model.angle_sigma_rad**2, model.angle_sigma_rad**2, model.heave_noise_m**2])
    return m, s.t_s, v, nv


def test_forecast_beats_hold_and_its_interval_covers_about_90_percent() -> None:
    m, t, v, nv = _stream("rough", 7, 110.0)
    fit_end = int(np.searchsorted(t, 60.0))
    model = ar_kf.fit(t[:fit_end], v[:, :fit_end], nv, 32, 0.25)
    st = ar_kf.start(model, t[:fit_end], v[:, :fit_end], nv)
    err, hold, covered = [], [], []
    for k in range(fit_end, t.size):
        st = ar_kf.update(st, model, float(t[k]), v[:, k], nv)
        if k % 15:
            continue
        mean, std = ar_kf.forecast(st, model, np.array([t[k] + 1.0]))
        r, _, _ = m.sample(np.array([t[k] + 1.0]))
        e = float(mean[0, 0] - r[0])
        err.append(e)
        hold.append(float(v[0, k] - r[0]))
        covered.append(abs(e) <= 1.645 * float(std[0, 0]))
    rms = math.sqrt(float(np.mean(np.square(err))))
    assert rms < 0.4 * math.sqrt(float(np.mean(np.square(hold))))
    assert 0.75 <= float(np.mean(covered)) <= 0.98


def test_std_grows_with_horizon_and_a_gap_is_bridged() -> None:
    _, t, v, nv = _stream("swell", 2, 70.0)
    model = ar_kf.fit(t, v, nv, 16, 0.25)
    st = ar_kf.start(model, t, v, nv)
    _, std = ar_kf.forecast(st, model, t[-1] + np.array([0.1, 0.5, 1.0, 2.0]))
    assert np.all(np.diff(std, axis=1) > 0.0)
    late = ar_kf.update(st, model, float(t[-1]) + 30.0, v[:, -1], nv)  # a 30 s gap: no crash, finite
    mean, std2 = ar_kf.forecast(late, model, np.array([t[-1] + 31.0]))
    assert np.all(np.isfinite(mean))
    assert np.all(np.isfinite(std2))
    moved = ar_kf.rebase(
        st, model, ar_kf.ArKfModel(coeffs=model.coeffs, mean=model.mean + 0.1, q=model.q, dt_s=0.25)
    )
    a, _ = ar_kf.forecast(st, model, np.array([t[-1] + 0.5]))
    b, _ = ar_kf.forecast(moved, model, np.array([t[-1] + 0.5]))
    assert np.all(np.isfinite(b))
    assert not np.allclose(a, b)


def test_a_short_window_gets_a_lower_order_and_a_too_short_one_a_clear_error() -> None:
    t = np.linspace(0.0, 10.0, 300)
    v = np.vstack([np.sin(t), np.cos(t), 0.1 * np.sin(2 * t)])
    assert ar_kf.fit(t, v, np.full(3, 1e-4), 32, 0.25).order == 13
    t = np.linspace(0.0, 2.0, 60)
    with pytest.raises(ValueError, match="AR needs"):
        ar_kf.fit(t, np.zeros((3, t.size)), np.full(3, 1e-4), 32, 0.25)


def _run(method: str, scenario: str, seed: int, duration_s: float):  # type: ignore[no-untyped-def]
    _, _t, _v, _ = _stream(scenario, seed, duration_s)
    m = make_deck_motion(scenario, seed)
    model = make_observation_model("vision")
    recs = observe(m, model, t_start_s=0.0, duration_s=duration_s, seed=seed).records()
    est = make_estimator(WavesConfig(), method)
    state = est.init()
    first = None
    for obs in recs:
        state = est.observe(state, obs)
        if first is None:
            first = est.predict(state, obs.t_s, 0.05, 20)
        if est.identify_due(state, obs.t_s):
            state, window = est.begin_identification(state, obs.t_s)
            state = est.apply_identification(state, est.identify(window))
    return est, state, first, recs[-1].t_s


def test_the_ar_kf_method_predicts_with_std_and_is_not_ready_before_it_knows() -> None:
    est, state, first, t_end = _run("ar-kf", "rough", 3, 45.0)
    assert not isinstance(first, DeckPrediction)
    pred = est.predict(state, t_end, 0.05, 20)
    assert isinstance(pred, DeckPrediction)
    assert pred.has_std
    sd = pred.std_at(pred.times_s())
    assert sd is not None
    assert np.all(sd[0] > 0.0)
    assert sd[0][-1] > sd[0][0]


def test_lsq_kf_falls_back_on_the_signal_model_on_a_continuous_sea() -> None:
    est, state, _, t_end = _run("lsq-kf", "rough", 4, 60.0)
    assert state.method_state.signal.filt is not None, "the ar-kf fallback runs"
    assert state.choice[0] == 1, f"choice {state.choice}"
    assert state.choice[1] == 1, f"choice {state.choice}"
    pred = est.predict(state, t_end, 0.05, 20)
    assert isinstance(pred, DeckPrediction)
