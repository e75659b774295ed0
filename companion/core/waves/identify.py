"""Mode identification on a window of deck observations (pure, heavy: run it off the setpoint path).

* :func:`identify_fft` - the paper's FFT (sec. III-A-1): one FFT per axis over the window, the
  samples taken as if uniformly spaced (as the paper's pipeline does), modes are spectral peaks at
  the bin frequencies, amplitudes ``2|X_k|/N``, gated by ``A_gate`` (eq. 2).
* :func:`identify_lsq` - the better identification: a zero-padded, windowed FFT of a resampled copy
  only seeds the frequencies; a joint nonlinear least-squares fit (Gauss-Newton on frequencies,
  amplitudes and phases) on the *real* timestamps refines them, and the residual's spectrum is
  searched again for modes hidden under a larger neighbour (closely spaced modes).
* :func:`identify_ar` - an AR(p) least-squares baseline on a uniformly resampled grid.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from companion.config.sections.waves import WavesConfig
from companion.core.waves.errors import WindowError
from companion.core.waves.records import AxisModes, IdentifiedModes, ObservationWindow

__all__ = ["ar_extend", "ar_gain", "identify_ar", "identify_fft", "identify_lsq", "sine_fit"]

FloatArray = npt.NDArray[np.float64]
_TWO_PI = 2.0 * math.pi


def _check(window: ObservationWindow, cfg: WavesConfig) -> None:
    if window.n < 8 or window.duration_s < min(cfg.min_window_s, 1.0):
        raise WindowError(
            f"identification needs >= 8 samples over >= {min(cfg.min_window_s, 1.0)} s, "
            f"got {window.n} over {window.duration_s:.3f} s"
        )


def _gate(amplitude: FloatArray, gate: float) -> npt.NDArray[np.bool_]:
    """Eq. 2: keep modes with ``A >= A_gate * max(A)``."""
    if amplitude.size == 0:
        return np.zeros(0, dtype=bool)
    return np.asarray(amplitude >= gate * float(np.max(amplitude)), dtype=bool)


def _peaks(mag: FloatArray) -> npt.NDArray[np.intp]:
    """Indices of strict local maxima of ``mag`` (interior points)."""
    if mag.size < 3:
        return np.zeros(0, dtype=np.intp)
    inner = (mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])
    return np.flatnonzero(inner) + 1


# ----------------------------------------------------------------------------------------------
# The paper's FFT (faithful baseline)
# ----------------------------------------------------------------------------------------------


def _fft_axis(y: FloatArray, dt_s: float, cfg: WavesConfig) -> AxisModes:
    n = y.size
    offset = float(np.mean(y))
    spec = np.fft.rfft(y - offset)
    freq = np.fft.rfftfreq(n, dt_s)
    amp = 2.0 * np.abs(spec) / n
    idx = _peaks(amp)
    idx = idx[(freq[idx] >= cfg.min_freq_hz) & (freq[idx] <= cfg.max_freq_hz)]
    if idx.size == 0:
        return AxisModes(freq_hz=np.zeros(0), amplitude=np.zeros(0), phase_rad=np.zeros(0), offset=offset)
    idx = idx[np.argsort(amp[idx])[::-1][: cfg.max_modes_per_axis]]
    idx = idx[_gate(amp[idx], cfg.amplitude_gate)]
    f = np.asarray(freq[idx], dtype=np.float64)
    phase_start = np.angle(spec[idx]) + 0.5 * math.pi  # sin convention, at the window's first sample
    phase_ref = phase_start + _TWO_PI * f * (n - 1) * dt_s  # eq. 1 phase at the last sample
    return AxisModes(freq_hz=f, amplitude=amp[idx], phase_rad=np.mod(phase_ref, _TWO_PI), offset=offset)


def identify_fft(window: ObservationWindow, cfg: WavesConfig) -> IdentifiedModes:
    """The paper's FFT identification of roll and pitch (heave is not modelled: held, as in the paper).

    Samples are treated as uniformly spaced at the window's mean interval, which is what a plain FFT
    on a camera stream does (the paper blames the uneven stream for misidentification).
    """
    _check(window, cfg)
    dt_s = window.duration_s / (window.n - 1)
    axes = (
        _fft_axis(window.values[0], dt_s, cfg),
        _fft_axis(window.values[1], dt_s, cfg),
        AxisModes.empty(),
    )
    return IdentifiedModes(
        method="paper-fft-kf",
        t_ref_s=float(window.t_s[-1]),
        window_s=window.duration_s,
        fft_accuracy_hz=1.0 / (window.n * dt_s),
        axes=axes,
    )


# ----------------------------------------------------------------------------------------------
# Least squares on the real timestamps (the better identification)
# ----------------------------------------------------------------------------------------------


def _bin_means(t_s: FloatArray, y: FloatArray, bin_s: float) -> tuple[FloatArray, FloatArray]:
    """Mean time and mean values of samples in bins of ``bin_s`` (real timestamps kept), y (k, n)."""
    k = np.floor((t_s - t_s[0]) / bin_s).astype(np.intp)
    counts = np.bincount(k)
    used = counts > 0
    tb = np.bincount(k, weights=t_s)[used] / counts[used]
    yb = np.stack([np.bincount(k, weights=row)[used] / counts[used] for row in y])
    return tb, yb


def _solve_normal(A: FloatArray, b: FloatArray) -> FloatArray:
    """Least squares ``min |A x - b|`` via column-scaled normal equations with a tiny ridge
    (``A`` is tall and well conditioned once scaled; much cheaper than an SVD per iteration)."""
    scale = np.sqrt(np.einsum("ij,ij->j", A, A))
    scale = np.where(scale > 0.0, scale, 1.0)
    As = A / scale
    G = As.T @ As
    G.flat[:: G.shape[0] + 1] += 1e-10  # the diagonal
    try:
        x = np.linalg.solve(G, As.T @ b)
    except np.linalg.LinAlgError:
        x, *_ = np.linalg.lstsq(As, b, rcond=None)
    return np.asarray(x / scale, dtype=np.float64)


def sine_fit(
    t_s: FloatArray, y: FloatArray, freq_hz: FloatArray, *, iterations: int = 8
) -> tuple[FloatArray, FloatArray, FloatArray, float, FloatArray, float]:
    """Joint nonlinear least squares of ``y ~ c + sum_i a_i cos(w_i tau) + b_i sin(w_i tau)``.

    ``t_s``, ``y``: (n,) real (uneven) sample times and values; ``freq_hz``: (m,) starting
    frequencies. Gauss-Newton on ``(w, a, b, c)`` with the frequency step clamped to a quarter of the
    window's resolution, then the linear coefficients are re-solved (variable projection).
    ``tau = t - t_mid``. Returns ``(freq_hz, a, b, c, coef_var, residual_rms)`` with ``coef_var``
    (m,) the mean least-squares variance of ``a_i, b_i`` (units^2), all for the centred time.
    """
    tau = t_s - 0.5 * (t_s[0] + t_s[-1])
    span = float(t_s[-1] - t_s[0])
    w = _TWO_PI * np.asarray(freq_hz, dtype=np.float64)
    m = w.size
    max_step = 0.25 * _TWO_PI / max(span, 1e-9)

    def linear(w_: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        ph = np.outer(tau, w_)
        X = np.hstack([np.cos(ph), np.sin(ph), np.ones((tau.size, 1))])
        coef = _solve_normal(X, y)
        return X, np.asarray(coef, dtype=np.float64), y - X @ coef

    X, coef, resid = linear(w)
    for _ in range(iterations if m else 0):
        a, b = coef[:m], coef[m : 2 * m]
        ph = np.outer(tau, w)
        D = tau[:, None] * (-a * np.sin(ph) + b * np.cos(ph))
        J = np.hstack([X, D])
        step = _solve_normal(J, resid)
        dw = np.clip(step[2 * m + 1 :], -max_step, max_step)
        w_new = np.abs(w + dw)
        X_new, coef_new, resid_new = linear(w_new)
        if float(resid_new @ resid_new) > float(resid @ resid):
            dw *= 0.25
            w_new = np.abs(w + dw)
            X_new, coef_new, resid_new = linear(w_new)
            if float(resid_new @ resid_new) > float(resid @ resid):
                break
        w, X, coef, resid = w_new, X_new, coef_new, resid_new
        if float(np.max(np.abs(dw))) < 1e-6:
            break
    dof = max(tau.size - (3 * m + 1), 1)
    sigma2 = float(resid @ resid) / dof
    try:
        cov_diag = np.diag(np.linalg.inv(X.T @ X)) * sigma2
    except np.linalg.LinAlgError:
        cov_diag = np.full(2 * m + 1, sigma2)
    coef_var = 0.5 * (cov_diag[:m] + cov_diag[m : 2 * m])
    return (
        w / _TWO_PI,
        coef[:m],
        coef[m : 2 * m],
        float(coef[2 * m]),
        np.asarray(coef_var, dtype=np.float64),
        math.sqrt(float(resid @ resid) / max(tau.size, 1)),
    )


def _spectrum_peaks(
    t_s: FloatArray, y: FloatArray, cfg: WavesConfig, fs: float, *, pad: int = 8
) -> tuple[FloatArray, FloatArray]:
    """Peak frequencies and amplitudes of a Hann-windowed, zero-padded FFT of a copy resampled at ``fs``."""
    n = max(int((t_s[-1] - t_s[0]) * fs), 8)
    tu = t_s[0] + np.arange(n) / fs
    yu = np.interp(tu, t_s, y)
    yu = yu - yu.mean()
    win = np.hanning(n)
    nfft = int(2 ** math.ceil(math.log2(n * pad)))
    spec = np.abs(np.fft.rfft(yu * win, nfft)) * 2.0 / win.sum()
    freq = np.fft.rfftfreq(nfft, 1.0 / fs)
    idx = _peaks(spec)
    idx = idx[(freq[idx] >= cfg.min_freq_hz) & (freq[idx] <= cfg.max_freq_hz)]
    if idx.size == 0:
        return np.zeros(0), np.zeros(0)
    # Parabolic interpolation of the log magnitude around each peak bin.
    lm = np.log(np.maximum(spec, 1e-300))
    den = lm[idx - 1] - 2.0 * lm[idx] + lm[idx + 1]
    delta = np.where(den < 0.0, 0.5 * (lm[idx - 1] - lm[idx + 1]) / np.where(den == 0, 1, den), 0.0)
    df = freq[1] - freq[0]
    return freq[idx] + np.clip(delta, -0.5, 0.5) * df, spec[idx]


_Fit = tuple[FloatArray, FloatArray, FloatArray, float, FloatArray, float]


def _prune(
    t_s: FloatArray, y: FloatArray, fit: _Fit, cfg: WavesConfig, f_min: float, merge_hz: float
) -> _Fit:
    """Drop modes out of band, under the gate (eq. 2) or merged into a near-identical neighbour."""
    f, a, b = fit[0], fit[1], fit[2]
    amp = np.hypot(a, b)
    ok = (f >= f_min) & (f <= cfg.max_freq_hz) & _gate(amp, cfg.amplitude_gate)
    kept: list[int] = []
    for i in np.argsort(amp)[::-1]:
        if ok[i] and all(abs(f[i] - f[j]) >= merge_hz for j in kept):
            kept.append(int(i))
    if len(kept) == f.size:
        return fit
    return sine_fit(t_s, y, f[np.array(sorted(kept), dtype=np.intp)])


def _in_band(t_s: FloatArray, y: FloatArray, fit: _Fit, cfg: WavesConfig, f_min: float) -> _Fit:
    """``fit`` with every mode inside ``[f_min, max_freq_hz]``. The Gauss-Newton refinement that
    follows a prune can carry a frequency below the window's resolution, where a sine cannot be told
    from the offset and its amplitude is unbounded (tens of radians of roll that the predictor would
    then extrapolate). Such modes are dropped and the linear coefficients re-solved on the remaining
    frequencies, which stay as they are."""
    f = fit[0]
    ok = (f >= f_min) & (f <= cfg.max_freq_hz)
    if bool(ok.all()):
        return fit
    return sine_fit(t_s, y, f[ok], iterations=0)


def _residual(t_s: FloatArray, y: FloatArray, fit: _Fit) -> FloatArray:
    tau = t_s - 0.5 * (t_s[0] + t_s[-1])
    ph = np.outer(tau, _TWO_PI * fit[0])
    return np.asarray(y - (fit[3] + np.cos(ph) @ fit[1] + np.sin(ph) @ fit[2]), dtype=np.float64)


def _grow(
    t_s: FloatArray,
    y: FloatArray,
    fit: _Fit,
    cfg: WavesConfig,
    f_min: float,
    merge_hz: float,
    rounds: int,
    fs: float,
) -> _Fit:
    """Search the residual's spectrum for modes the fit lacks, add them and refit jointly."""
    for _round in range(rounds):
        room = cfg.max_modes_per_axis - fit[0].size
        if room <= 0:
            break
        pf, pa = _spectrum_peaks(t_s, _residual(t_s, y, fit), cfg, fs)
        keep = pf >= f_min
        pf, pa = pf[keep], pa[keep]
        if pf.size == 0:
            break
        amp = np.hypot(fit[1], fit[2])
        ref = max(float(np.max(amp)) if amp.size else 0.0, float(np.max(pa)))
        # A candidate must pass the gate and stand clear of the residual's noise floor.
        floor = 4.0 * fit[5] * math.sqrt(2.0 / max(t_s.size, 1))
        sel = (pa >= cfg.amplitude_gate * ref) & (pa >= floor)
        cand, cand_amp = pf[sel], pa[sel]
        if cand.size == 0:
            break
        cand = cand[np.argsort(cand_amp)[::-1]][:room]
        fit = _prune(t_s, y, sine_fit(t_s, y, np.concatenate([fit[0], cand])), cfg, f_min, merge_hz)
    return fit


def _score(fit: _Fit, n: int) -> float:
    """BIC-like: ``n ln(rms^2) + (3m + 1) ln n`` (lower is better)."""
    return n * math.log(max(fit[5], 1e-12) ** 2) + (3 * fit[0].size + 1) * math.log(max(n, 2))


def _lsq_axis(
    t_s: FloatArray,
    y: FloatArray,
    cfg: WavesConfig,
    fs: float,
    t_ref_s: float,
    prior: AxisModes | None,
    prior_rms: float,
) -> tuple[AxisModes, float, FloatArray]:
    span = float(t_s[-1] - t_s[0])
    f_min = max(cfg.min_freq_hz, 0.5 / span)
    merge_hz = 0.15 / span
    fits: list[_Fit] = []
    if prior is not None and prior.n:
        warm = _prune(t_s, y, sine_fit(t_s, y, prior.freq_hz, iterations=4), cfg, f_min, merge_hz)
        fits.append(_grow(t_s, y, warm, cfg, f_min, merge_hz, rounds=1, fs=fs))
    # A cold start too when there is no prior or the warm fit looks worse than the noise suggests.
    if not fits or fits[0][5] > 1.5 * max(_noise_floor(t_s, y), prior_rms):
        fits.append(_grow(t_s, y, sine_fit(t_s, y, np.zeros(0)), cfg, f_min, merge_hz, rounds=3, fs=fs))
    fit = _in_band(t_s, y, min(fits, key=lambda ft: _score(ft, t_s.size)), cfg, f_min)
    f, a, b, c, var, rms = fit
    amp = np.hypot(a, b)
    tau_ref = t_ref_s - 0.5 * (t_s[0] + t_s[-1])
    phase_ref = np.mod(np.arctan2(a, b) + _TWO_PI * f * tau_ref, _TWO_PI)
    modes = AxisModes(freq_hz=f, amplitude=amp, phase_rad=phase_ref, offset=c, var_amplitude=var)
    return modes, rms, _residual(t_s, y, fit)


def _noise_floor(t_s: FloatArray, y: FloatArray) -> float:
    """Noise level of ``y`` from its second differences (robust to the smooth deck motion)."""
    if y.size < 4:
        return 0.0
    d2 = np.diff(y, 2)
    return float(np.median(np.abs(d2))) / 0.6745 / math.sqrt(6.0)


def _ar_fit(y: FloatArray, p: int) -> FloatArray:
    """AR(p) least squares ``y_k = sum_i a_i y_{k-1-i}`` on a uniform series ``y`` (n,), coeffs (p,)."""
    lag = np.lib.stride_tricks.sliding_window_view(y, p + 1)
    A = lag[:, :p][:, ::-1]
    return _solve_normal(np.ascontiguousarray(A), lag[:, p])


def ar_extend(coeffs: FloatArray, hist: FloatArray, n_steps: int) -> FloatArray:
    """Run AR models forward: ``coeffs`` (k, p), ``hist`` (k, p) oldest..newest; returns (k, p + n)."""
    k, p = coeffs.shape
    series = np.zeros((k, p + n_steps))
    series[:, :p] = hist
    rev = coeffs[:, ::-1]  # oldest..newest order, to dot with the last p samples
    for i in range(n_steps):
        series[:, p + i] = np.einsum("ji,ji->j", rev, series[:, i : i + p])
    return series


def ar_gain(coeffs: FloatArray, n_steps: int) -> FloatArray:
    """The AR forecast as a linear map: ``G`` (k, n_steps, p) with ``y_{+s} = G[:, s-1] @ hist``.

    ``hist`` is the (k, p) history oldest..newest; computed once per identification so a forecast
    is one small matrix product instead of a loop over steps."""
    k, p = coeffs.shape
    basis = np.tile(np.eye(p), (k, 1))  # (k p, p): unit histories
    series = ar_extend(np.repeat(coeffs, p, axis=0), basis, n_steps)[:, p:]  # (k p, n_steps)
    return np.ascontiguousarray(series.reshape(k, p, n_steps).transpose(0, 2, 1))


def _residual_ar(t_s: FloatArray, resid: FloatArray, p: int, dt: float) -> FloatArray:
    """AR(p) of a fit's residual on the raw samples (what the modes miss: a continuous spectrum),
    resampled exactly as ``predict`` resamples its history; zeros unless it beats predicting zero
    by 20 % at every horizon the skill is judged on (0.25, 0.5 and 1 s)."""
    n = int((t_s[-1] - t_s[0]) / dt) + 1
    if n < 3 * p + 2:
        return np.zeros(p)
    tu = t_s[-1] - dt * np.arange(n)[::-1]
    r = np.interp(tu, t_s, resid)
    coef = _ar_fit(r, p)
    steps = max(round(1.0 / dt), 1)
    starts = np.arange(p, n - steps, max((n - steps - p) // 60, 1))
    if starts.size == 0:
        return np.zeros(p)
    hist = np.stack([r[s - p : s] for s in starts])
    pred = ar_extend(np.repeat(coef[None, :], starts.size, axis=0), hist, steps)[:, p:]
    for h_s in (0.25, 0.5, 1.0):
        k = min(max(round(h_s / dt), 1), steps)
        truth = r[starts - 1 + k]  # hist ends at r[s - 1]; step k is r[s - 1 + k]
        if float(np.mean((pred[:, k - 1] - truth) ** 2)) >= 0.8 * float(np.mean(truth**2)):
            return np.zeros(p)
    return coef


def _modes_at(ax: AxisModes, t_s: FloatArray, t_ref_s: float) -> FloatArray:
    """Eq. 1 evaluated at ``t_s``: ``offset + sum_i A_i sin(2 pi f_i (t - t_ref) + Phi_i)``."""
    ph = np.outer(t_s - t_ref_s, _TWO_PI * ax.freq_hz) + ax.phase_rad
    return np.asarray(ax.offset + np.sin(ph) @ ax.amplitude, dtype=np.float64)


def identify_lsq(
    window: ObservationWindow, cfg: WavesConfig, *, decimate_hz: float, ar_order: int, ar_dt_s: float
) -> IdentifiedModes:
    """Least-squares identification of roll, pitch and heave on the real timestamps (see module doc),
    the window thinned to about ``decimate_hz`` (bin means), plus an AR(``ar_order``) on a grid of
    ``ar_dt_s`` of each axis' residual, kept only where it predicts the residual, and the same AR of
    the observations (:func:`identify_ar`)."""
    _check(window, cfg)
    tb, yb = _bin_means(window.t_s, window.values, 1.0 / decimate_hz)
    if tb.size < 8:
        raise WindowError(f"identification needs >= 8 bins, got {tb.size}")
    t_ref = float(window.t_s[-1])
    prior = window.prior if window.prior is not None and window.prior.method == "lsq-kf" else None
    results = [
        _lsq_axis(
            tb,
            yb[j],
            cfg,
            decimate_hz,
            t_ref,
            prior.axes[j] if prior else None,
            prior.residual_rms[j] if prior else 0.0,
        )
        for j in range(3)
    ]
    ar = np.stack(
        [
            _residual_ar(
                window.t_s, window.values[j] - _modes_at(results[j][0], window.t_s, t_ref), ar_order, ar_dt_s
            )
            for j in range(3)
        ]
    )
    raw = identify_ar(window, cfg, order=ar_order, dt_s=ar_dt_s)
    return IdentifiedModes(
        method="lsq-kf",
        t_ref_s=t_ref,
        window_s=window.duration_s,
        fft_accuracy_hz=1.0 / max(window.duration_s, 1e-9),
        axes=(results[0][0], results[1][0], results[2][0]),
        residual_rms=(results[0][1], results[1][1], results[2][1]),
        ar_coeffs=ar,
        ar_mean=np.zeros(3),
        raw_ar_coeffs=raw.ar_coeffs,
        raw_ar_mean=raw.ar_mean,
    )


# ----------------------------------------------------------------------------------------------
# AR(p) baseline
# ----------------------------------------------------------------------------------------------


def identify_ar(window: ObservationWindow, cfg: WavesConfig, *, order: int, dt_s: float) -> IdentifiedModes:
    """AR(p = ``order``) least squares per axis on the window resampled to ``dt_s``
    (``y_k = sum a_i y_{k-i}``)."""
    _check(window, cfg)
    p = order
    n = int(window.duration_s / dt_s) + 1
    if n < 2 * p + 2:
        raise WindowError(f"AR({p}) needs >= {2 * p + 2} resampled points, got {n}")
    tu = window.t_s[-1] - dt_s * np.arange(n)[::-1]
    coeffs = np.zeros((3, p))
    means = np.zeros(3)
    for j in range(3):
        yu = np.interp(tu, window.t_s, window.values[j])
        means[j] = float(yu.mean())
        coeffs[j] = _ar_fit(yu - means[j], p)
    return IdentifiedModes(
        method="ar",
        t_ref_s=float(window.t_s[-1]),
        window_s=window.duration_s,
        fft_accuracy_hz=1.0 / max(window.duration_s, 1e-9),
        axes=(AxisModes.empty(), AxisModes.empty(), AxisModes.empty()),
        ar_coeffs=coeffs,
        ar_mean=means,
    )
