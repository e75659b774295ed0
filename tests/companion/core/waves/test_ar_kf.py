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


def test_the_o_p2_step_is_the_companion_matrix_propagation() -> None:
    rng = np.random.default_rng(3)
    p = 7
    model = ar_kf.ArKfModel(
        coeffs=rng.normal(0.0, 0.3, (3, p)), mean=np.zeros(3), q=np.array([0.1, 0.2, 0.3]), dt_s=0.25
    )
    L = rng.normal(size=(p, p))
    x, P = rng.normal(size=p), L @ L.T
    F = model.transition(1)
    x1, P1 = ar_kf._step(x, P, model.coeffs[1], 0.2)
    want = F @ P @ F.T
    want[0, 0] += 0.2
    np.testing.assert_allclose(x1, F @ x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(P1, want, rtol=1e-12, atol=1e-12)


def _ar2_record(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """An AR(2) with poles at radius 0.95 (a 4 s oscillation on a 0.25 s grid), on the grid."""
    rng = np.random.default_rng(seed)
    a1, a2 = 2 * 0.95 * math.cos(2 * math.pi / 16), -(0.95**2)
    s = np.zeros(n + 200)
    e = rng.normal(0.0, 0.05, s.size)
    for k in range(2, s.size):
        s[k] = a1 * s[k - 1] + a2 * s[k - 2] + e[k]
    t = 0.25 * np.arange(n)
    return t, np.vstack([s[200:], s[200:], s[200:]])


def _four_step_mse(coeffs: np.ndarray, s: np.ndarray) -> float:
    """Mean squared error of the AR's noise-free 4-step (1 s) forecast over the record ``s``."""
    p = coeffs.size
    hist = np.lib.stride_tricks.sliding_window_view(s[:-4], p)[:, ::-1].copy()  # newest first
    for _ in range(4):
        hist = np.concatenate([(hist @ coeffs)[:, None], hist[:, :-1]], axis=1)
    return float(np.mean((hist[:, 0] - s[p + 3 :]) ** 2))


def test_forward_backward_fits_a_short_record_with_a_better_one_second_forecast() -> None:
    _, test = _ar2_record(1000, 3000)
    mse = {True: 0.0, False: 0.0}
    for seed in range(20):
        t, v = _ar2_record(seed, 120)  # 30 s of a 4 s oscillation
        for fb in (True, False):
            m = ar_kf.fit(t, v, np.full(3, 1e-8), 24, 0.25, forward_backward=fb)
            mse[fb] += _four_step_mse(m.coeffs[0], test[0])
    assert mse[True] < 0.97 * mse[False], mse  # measured: 5 % lower
    t, v = _ar2_record(99, 4000)  # and on a long record it finds the process
    m = ar_kf.fit(t, v, np.full(3, 1e-8), 12, 0.25)
    a1, a2 = 2 * 0.95 * math.cos(2 * math.pi / 16), -(0.95**2)
    np.testing.assert_allclose(m.coeffs[0, :2], (a1, a2), atol=0.05)
    assert abs(math.sqrt(m.q[0]) - 0.05) < 0.005


def test_estimated_coefficients_widen_the_forecast_not_the_filtered_state() -> None:
    _, t, v, nv = _stream("swell", 4, 60.0)
    fitted = ar_kf.fit(t, v, nv, 16, 0.25)
    grid_points = int(np.rint(t[-1] / 0.25) - np.rint(t[0] / 0.25)) + 1  # about 60 s / 0.25 s
    assert fitted.n_equations == 2 * (grid_points - 16)  # forward and backward
    known = ar_kf.ArKfModel(coeffs=fitted.coeffs, mean=fitted.mean, q=fitted.q, dt_s=0.25)
    st = ar_kf.start(fitted, t, v, nv)
    ts = t[-1] + np.array([-0.5, 0.0, 1.0, 2.0])
    m1, s1 = ar_kf.forecast(st, fitted, ts)
    m0, s0 = ar_kf.forecast(st, known, ts)
    np.testing.assert_array_equal(m1, m0)
    np.testing.assert_array_equal(s1[:, 0], s0[:, 0])  # the filtered past: as the filter has it
    f = fitted.estimation_factor
    assert f == pytest.approx(1.0 + 16 / fitted.n_equations)
    assert np.all(s1[:, 2:] > s0[:, 2:])
    assert np.all(s1[:, 2:] < s0[:, 2:] * math.sqrt(f) + 1e-12)


def test_the_drift_term_grows_the_forecast_variance_with_the_lead_squared() -> None:
    _, t, v, nv = _stream("swell", 4, 60.0)
    plain = ar_kf.fit(t, v, nv, 16, 0.25)
    drift = ar_kf.fit(t, v, nv, 16, 0.25, drift_gain_per_s2=0.05)
    assert drift.signal_var is not None
    np.testing.assert_allclose(drift.signal_var, v.var(axis=1), rtol=0.05)  # bin means' variance
    st = ar_kf.start(plain, t, v, nv)
    newest_s = st.newest * 0.25
    ts = newest_s + np.array([-0.5, 0.0, 1.0, 2.0])  # two filtered, then 1 s and 2 s ahead
    m0, s0 = ar_kf.forecast(st, plain, ts)
    m1, s1 = ar_kf.forecast(st, drift, ts)
    np.testing.assert_array_equal(m1, m0)  # the mean is the same forecast
    np.testing.assert_array_equal(s1[:, :2], s0[:, :2])  # the filtered past is not widened
    added = s1[:, 2:] ** 2 - s0[:, 2:] ** 2
    expect = 0.05 * 16 / drift.n_equations * drift.signal_var[:, None] * np.array([1.0, 4.0])[None, :]
    np.testing.assert_allclose(added, expect, rtol=1e-9)
    assert np.all(plain.drift_variance(np.array([3.0])) == 0.0)  # off without a gain


def _per_axis_update(
    st: ar_kf.ArKfState, model: ar_kf.ArKfModel, t_s: float, values: np.ndarray, nv: np.ndarray
) -> ar_kf.ArKfState:
    """The correction written one axis at a time (scalar innovation, outer product)."""
    need = math.ceil(t_s / model.dt_s - 1e-9)
    if need > st.newest:
        st = ar_kf._advance(st, model, need - st.newest)
    u = min(max(t_s / model.dt_s - (st.newest - 1), 0.0), 1.0)
    x, P = st.x.copy(), st.P.copy()
    for j in range(3):
        innov = float(values[j] - model.mean[j] - (u * x[j, 0] + (1.0 - u) * x[j, 1]))
        Ph = u * P[j, :, 0] + (1.0 - u) * P[j, :, 1]
        K = Ph / (u * Ph[0] + (1.0 - u) * Ph[1] + float(nv[j]))
        x[j] = x[j] + K * innov
        Pj = P[j] - np.outer(K, Ph)
        P[j] = 0.5 * (Pj + Pj.T)
    return ar_kf.ArKfState(newest=st.newest, x=x, P=P)


def test_the_three_axis_update_gives_the_bits_of_one_axis_at_a_time() -> None:
    _, t, v, nv = _stream("rough", 3, 45.0)
    cut = int(np.searchsorted(t, 40.0))
    model = ar_kf.fit(t[:cut], v[:, :cut], nv, 24, 0.25)
    fast = slow = ar_kf.start(model, t[:cut], v[:, :cut], nv)
    for k in range(cut, t.size):
        fast = ar_kf.update(fast, model, float(t[k]), v[:, k], nv)
        slow = _per_axis_update(slow, model, float(t[k]), v[:, k], nv)
        assert fast.newest == slow.newest
        assert np.array_equal(fast.x, slow.x)
        assert np.array_equal(fast.P, slow.P)


def test_the_closed_form_forecast_variance_is_the_covariance_run_forward() -> None:
    _, t, v, nv = _stream("swell", 4, 50.0)
    model = ar_kf.fit(t, v, nv, 20, 0.25)
    st = ar_kf.start(model, t, v, nv)
    steps = 12
    closed = ar_kf._variance_run(model, st.P, steps)
    for j in range(3):
        x, P = st.x[j], st.P[j]
        for s in range(steps):
            x, P = ar_kf._step(x, P, model.coeffs[j], float(model.q[j]))
            assert closed[j, s] == pytest.approx(float(P[0, 0]), rel=1e-10)
    times = t[-1] + np.array([-20.0, 0.3, 1.7, 2.9])
    assert np.array_equal(ar_kf.forecast(st, model, times)[0], ar_kf.forecast_mean(st, model, times))


def test_the_drift_term_stops_at_the_signal_variance() -> None:
    _, t, v, nv = _stream("swell", 4, 60.0)
    drift = ar_kf.fit(t, v, nv, 16, 0.25, drift_gain_per_s2=10.0)
    assert drift.signal_var is not None
    st = ar_kf.start(drift, t, v, nv)
    ts = st.newest * 0.25 + np.array([1.0, 60.0])
    _, s = ar_kf.forecast(st, drift, ts)
    plain = ar_kf.fit(t, v, nv, 16, 0.25)
    _, s0 = ar_kf.forecast(st, plain, ts)
    assert np.all(s**2 <= np.maximum(s0**2, drift.signal_var[:, None]) + 1e-15)
    assert np.all(s[:, 0] > s0[:, 0])  # 1 s ahead it still widens


def _coupled_sea(seed: int, duration_s: float):  # type: ignore[no-untyped-def]
    """Heave and a roll that follows it (a fixed gain and a frequency-dependent phase), roll seen
    through five times heave's noise: t (n,), noisy (3, n), truth(t) -> (3, n), noise variances."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.1, 0.3, 200)
    a = rng.rayleigh(0.05, 200)
    ph = rng.uniform(0.0, 2.0 * np.pi, 200)
    lag = 2.0 * np.pi * f * 0.8  # roll trails heave by 0.8 s

    def truth(tt: np.ndarray) -> np.ndarray:
        arg = 2.0 * np.pi * np.outer(tt, f) + ph
        heave = np.sin(arg) @ a
        roll = 0.2 * (np.sin(arg - lag) @ a)
        return np.vstack([roll, 0.5 * roll, heave])

    t = np.sort(rng.uniform(0.0, duration_s, int(30 * duration_s)))
    sd = np.array([0.05, 0.05, 0.01])
    v = truth(t) + rng.normal(0.0, 1.0, (3, t.size)) * sd[:, None]
    return t, v, truth, sd**2


def _one_second_rms(model: ar_kf.ArKfModel, t, v, truth, nv, k0: int) -> float:  # type: ignore[no-untyped-def]
    st = ar_kf.start(model, t[:k0], v[:, :k0], nv)
    err = []
    for k in range(k0, t.size):
        st = ar_kf.update(st, model, float(t[k]), v[:, k], nv)
        if k % 10 == 0:
            mean, _ = ar_kf.forecast(st, model, np.array([t[k] + 1.0]))
            err.append(float(mean[0, 0] - truth(np.array([t[k] + 1.0]))[0, 0]))
    return math.sqrt(float(np.mean(np.square(err))))


def test_roll_that_follows_heave_is_predicted_better_when_the_filter_reads_heave() -> None:
    t, v, truth, nv = _coupled_sea(5, 90.0)
    k0 = int(np.searchsorted(t, 60.0))
    apart = ar_kf.fit(t[:k0], v[:, :k0], nv, 24, 0.25)
    coupled = ar_kf.fit(t[:k0], v[:, :k0], nv, 24, 0.25, heave_lags=4)
    assert not apart.coupled
    assert coupled.coupled
    assert coupled.noise_cov is not None
    assert np.all(np.linalg.eigvalsh(coupled.noise_cov) > 0.0)
    rms_apart = _one_second_rms(apart, t, v, truth, nv, k0)
    rms_coupled = _one_second_rms(coupled, t, v, truth, nv, k0)
    assert rms_coupled < 0.8 * rms_apart, f"coupled {rms_coupled:.4f} rad vs apart {rms_apart:.4f} rad"


def test_the_coupled_filter_without_heave_terms_is_the_filter_of_each_axis() -> None:
    _, t, v, nv = _stream("rough", 9, 50.0)
    k0 = int(np.searchsorted(t, 40.0))
    apart = ar_kf.fit(t[:k0], v[:, :k0], nv, 16, 0.25)
    joint = ar_kf.ArKfModel(
        coeffs=apart.coeffs,
        mean=apart.mean,
        q=apart.q,
        dt_s=0.25,
        n_equations=apart.n_equations,
        cross=np.zeros((2, 3)),
        noise_cov=np.diag(apart.q),
    )
    sa = ar_kf.start(apart, t[:k0], v[:, :k0], nv)
    sj = ar_kf.start(joint, t[:k0], v[:, :k0], nv)
    assert sj.P.shape == (48, 48)
    for k in range(k0, t.size):
        sa = ar_kf.update(sa, apart, float(t[k]), v[:, k], nv)
        sj = ar_kf.update(sj, joint, float(t[k]), v[:, k], nv)
    lead = t[-1] + np.array([0.1, 0.5, 1.0, 2.0])
    ma, da = ar_kf.forecast(sa, apart, lead)
    mj, dj = ar_kf.forecast(sj, joint, lead)
    np.testing.assert_allclose(mj, ma, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(dj, da, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ar_kf.forecast_mean(sj, joint, lead), mj, rtol=0.0, atol=0.0)
    assert np.allclose(sj.P, sj.P.T)
    assert np.min(np.linalg.eigvalsh(sj.P)) > -1e-12


def test_filter_q_scale_raises_the_gain_but_not_the_forecast_noise() -> None:
    _, t, v, nv = _stream("rough", 11, 60.0)
    k0 = int(np.searchsorted(t, 45.0))
    plain = ar_kf.fit(t[:k0], v[:, :k0], nv, 16, 0.25)
    eager = ar_kf.fit(t[:k0], v[:, :k0], nv, 16, 0.25, filter_q_scale=3.0)
    sp, se = ar_kf.start(plain, t[:k0], v[:, :k0], nv), ar_kf.start(eager, t[:k0], v[:, :k0], nv)
    gap_p, gap_e = [], []
    for k in range(k0, t.size):
        now = np.array([t[k]])
        sp = ar_kf.update(sp, plain, float(t[k]), v[:, k], nv)
        se = ar_kf.update(se, eager, float(t[k]), v[:, k], nv)
        gap_p.append(float(ar_kf.forecast_mean(sp, plain, now)[0, 0] - v[0, k]))
        gap_e.append(float(ar_kf.forecast_mean(se, eager, now)[0, 0] - v[0, k]))
    # The eager filter moves further toward each observation it takes (a larger gain) ...
    assert float(np.mean(np.square(gap_e))) < float(np.mean(np.square(gap_p)))
    # ... and on one state both models forecast the same std: the forecast runs the fitted noise.
    lead = t[-1] + np.array([0.5, 1.0, 2.0])
    np.testing.assert_allclose(
        ar_kf.forecast(se, eager, lead)[1], ar_kf.forecast(se, plain, lead)[1], rtol=1e-12
    )
