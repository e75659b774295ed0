"""``ar-kf``: an autoregressive model of the deck's *signal* observed through a Kalman filter.

A continuous wave spectrum has no few lines to find; what describes it is its autocovariance,
which an AR(p) model on a uniform grid captures. The plain ``ar`` method runs that model on the
noisy observations themselves, so the sensor's noise enters every forecast through the p weights.
Here the AR model is the stochastic model of the noise-free signal ``s`` on the grid
``g_k = k dt``:

    s_k = sum_i a_i s_{k-i} + w_k,  w_k ~ N(0, q);    y(t) = (1 - u) s_k + u s_{k+1} + v,  v ~ N(0, r)

with ``t = g_k + u dt`` (each observation on its *real* timestamp, interpolated between the two
grid values around it) and ``r`` the sensor's own variance. The filter's state is the last p grid
values (the newest one not yet complete), so a re-identification changes the model and keeps the
state. The forecast is the state run forward without noise; its covariance run forward gives the
standard deviation of every predicted sample (the calibrated uncertainty the landing uses).

Identification (heavy, on a window): bin means on the grid, least-squares AR(p), and the driving
noise ``q`` = the fit's residual variance. That residual also holds the bins' own noise; removing
it (``q - r_bin (1 + sum a_i^2)``) makes the filter overconfident: its 90 % interval covered
about 45 % on ``rough`` against about 90 % with the plain residual (``bench predict``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["ArKfModel", "ArKfState", "fit", "forecast", "start", "update"]

FloatArray = npt.NDArray[np.float64]
_N_AXES = 3


@dataclass(frozen=True, kw_only=True)
class ArKfModel:
    """AR(p) of each axis' signal: ``coeffs`` (3, p) (a_1 .. a_p), ``mean`` (3,), ``q`` (3,) the
    driving noise variance per grid step, ``dt_s`` the grid step."""

    coeffs: FloatArray
    mean: FloatArray
    q: FloatArray
    dt_s: float

    @property
    def order(self) -> int:
        """p."""
        return int(self.coeffs.shape[1])

    def transition(self, j: int) -> FloatArray:
        """The companion matrix F (p, p) of axis ``j``: newest value first."""
        p = self.order
        F = np.zeros((p, p))
        F[0, :] = self.coeffs[j]
        F[np.arange(1, p), np.arange(p - 1)] = 1.0
        return F


@dataclass(frozen=True, kw_only=True)
class ArKfState:
    """``x`` (3, p): the deviations from the mean of ``s_{k+1}, s_k, ..., s_{k+2-p}`` with
    ``k + 1 = newest``; ``P`` (3, p, p) their covariance."""

    newest: int
    x: FloatArray
    P: FloatArray


def _bins(t_s: FloatArray, v: FloatArray, dt_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Grid times, per-axis bin means (3, m) and counts (m,) on ``round(t / dt)``; empty bins are
    filled by interpolation (count 0)."""
    idx = np.rint(t_s / dt_s).astype(np.int64)
    k0 = int(idx[0])
    m = int(idx[-1]) - k0 + 1
    counts = np.asarray(np.bincount(idx - k0, minlength=m), dtype=np.float64)
    sums = np.stack([np.bincount(idx - k0, weights=v[j], minlength=m) for j in range(v.shape[0])])
    grid = np.asarray((k0 + np.arange(m)) * dt_s, dtype=np.float64)
    have = counts > 0
    means = np.empty(sums.shape, dtype=np.float64)
    for j in range(v.shape[0]):
        means[j, have] = sums[j, have] / counts[have]
        means[j, ~have] = np.interp(grid[~have], grid[have], means[j, have])
    return grid, means, counts


def fit(t_s: FloatArray, values: FloatArray, noise_var: FloatArray, order: int, dt_s: float) -> ArKfModel:
    """Fit the model on a window (``t_s`` (n,), ``values`` (3, n)); ``noise_var`` (3,) the sensor's
    variances. Raises ValueError when the window is too short for the order."""
    grid, means, _ = _bins(t_s, values, dt_s)
    m = grid.size
    if m < 3 * order + 2:
        raise ValueError(f"AR({order}) needs >= {3 * order + 2} grid points of {dt_s} s, got {m}")
    mean = means.mean(axis=1)
    coeffs = np.zeros((_N_AXES, order))
    q = np.zeros(_N_AXES)
    for j in range(_N_AXES):
        y = means[j] - mean[j]
        lag = np.lib.stride_tricks.sliding_window_view(y, order + 1)
        A = np.ascontiguousarray(lag[:, :order][:, ::-1])
        b = lag[:, order]
        AtA = A.T @ A
        AtA[np.diag_indices(order)] += 1e-9 * float(np.trace(AtA)) / order + 1e-12
        a = np.linalg.solve(AtA, A.T @ b)
        resid = float(np.mean((b - A @ a) ** 2))
        q[j] = max(resid, 1e-12)
        coeffs[j] = a
    return ArKfModel(coeffs=coeffs, mean=mean, q=q, dt_s=dt_s)


def start(model: ArKfModel, t_s: FloatArray, values: FloatArray, noise_var: FloatArray) -> ArKfState:
    """A filter whose newest grid value is the one at or after ``t_s[-1]``, its state the last p bin
    means of the observations (variance the bins' noise), so it is usable at once."""
    dt, p = model.dt_s, model.order
    _, means, counts = _bins(t_s, values, dt)
    newest = int(np.ceil(t_s[-1] / dt - 1e-9))
    take = means[:, ::-1][:, :p] - model.mean[:, None]  # newest bin first
    x = np.zeros((_N_AXES, p))
    x[:, : take.shape[1]] = take
    n_per_bin = max(float(np.mean(counts[counts > 0])), 1.0)
    P = np.stack([np.eye(p) * (float(noise_var[j]) / n_per_bin + 1e-12) for j in range(_N_AXES)])
    P[:, 0, 0] += model.q
    return ArKfState(newest=newest, x=x, P=P)


def _advance(state: ArKfState, model: ArKfModel, steps: int) -> ArKfState:
    x, P = state.x.copy(), state.P.copy()
    for j in range(_N_AXES):
        F = model.transition(j)
        for _ in range(steps):
            x[j] = F @ x[j]
            P[j] = F @ P[j] @ F.T
            P[j, 0, 0] += model.q[j]
    return ArKfState(newest=state.newest + steps, x=x, P=P)


def update(
    state: ArKfState, model: ArKfModel, t_s: float, values: FloatArray, noise_var: FloatArray
) -> ArKfState:
    """Take one observation (3,) at ``t_s`` with variances ``noise_var`` (3,)."""
    dt = model.dt_s
    need = math.ceil(t_s / dt - 1e-9)
    if need > state.newest:
        state = _advance(state, model, min(need - state.newest, 10 * model.order))
        if need > state.newest:  # a long gap: restart the grid where the observation is
            state = ArKfState(newest=need, x=state.x, P=state.P)
    u = t_s / dt - (state.newest - 1)  # position between s_{newest-1} (0) and s_newest (1)
    u = min(max(u, 0.0), 1.0)
    x, P = state.x.copy(), state.P.copy()
    for j in range(_N_AXES):
        h0, h1 = u, 1.0 - u  # weights of x[0] = s_newest and x[1] = s_{newest-1}
        innov = float(values[j] - model.mean[j] - (h0 * x[j, 0] + h1 * x[j, 1]))
        Ph = h0 * P[j, :, 0] + h1 * P[j, :, 1]
        s = h0 * Ph[0] + h1 * Ph[1] + float(noise_var[j])
        K = Ph / s
        x[j] = x[j] + K * innov
        Pj = P[j] - np.outer(K, Ph)
        P[j] = 0.5 * (Pj + Pj.T)
    return ArKfState(newest=state.newest, x=x, P=P)


def rebase(state: ArKfState, old: ArKfModel, new: ArKfModel) -> ArKfState:
    """The state under a re-identified model: the same signal values about the new mean."""
    if old.order != new.order:
        raise ValueError("re-identification changed the AR order")
    return ArKfState(newest=state.newest, x=state.x + (old.mean - new.mean)[:, None], P=state.P)


def forecast(state: ArKfState, model: ArKfModel, t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean (3, n) and standard deviation (3, n) of the signal at ``t_s`` (linear interpolation of
    the grid forecast; times before the state's window are clamped to its oldest value)."""
    dt, p = model.dt_s, model.order
    t = np.asarray(t_s, dtype=np.float64)
    last = int(np.ceil(float(np.max(t)) / dt)) if t.size else state.newest
    steps = max(last - state.newest, 0)
    n = p + steps
    mean = np.empty((_N_AXES, n))  # grid indices newest - p + 1 .. newest + steps, oldest first
    var = np.empty((_N_AXES, n))
    for j in range(_N_AXES):
        F = model.transition(j)
        x, P = state.x[j].copy(), state.P[j].copy()
        mean[j, :p] = x[::-1]
        var[j, :p] = np.diag(P)[::-1]
        for s in range(steps):
            x = F @ x
            P = F @ P @ F.T
            P[0, 0] += model.q[j]
            mean[j, p + s] = x[0]
            var[j, p + s] = P[0, 0]
    k_first = state.newest - p + 1
    pos = np.clip(t / dt - k_first, 0.0, n - 1.0)
    i = np.minimum(pos.astype(np.intp), n - 2)
    w = pos - i
    out_m = mean[:, i] * (1.0 - w) + mean[:, i + 1] * w + model.mean[:, None]
    # Interpolated variance (a bound: the two neighbours' correlation is close to 1 on this grid).
    out_s = np.sqrt(np.maximum(var[:, i] * (1.0 - w) + var[:, i + 1] * w, 0.0))
    return np.asarray(out_m, dtype=np.float64), np.asarray(out_s, dtype=np.float64)
