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
standard deviation of every predicted sample (the calibrated uncertainty the landing uses). The
coefficients are estimated, and their error shows in the forecast more than the filter's covariance
says: a misplaced spectral peak drifts the forecast's phase linearly with the lead, so the error
variance it adds grows with the lead's square (:meth:`ArKfModel.drift_variance`, gain
``drift_gain_per_s2``), on top of the ``1 + p / n`` factor.

Identification (heavy, on a window): bin means on the grid, least-squares AR(p), and the driving
noise ``q`` = the fit's residual variance per degree of freedom. That residual also holds the
bins' own noise; removing it (``q - r_bin (1 + sum a_i^2)``) makes the filter overconfident: its
90 % interval covered about 45 % on ``rough`` against about 90 % with the plain residual.

The fit is *forward-backward* by default (``forward_backward``): a stationary scalar process has a
symmetric autocovariance, so the same coefficients predict ``s_k`` from its p successors as from
its p predecessors, and the window gives twice the equations for the same p unknowns. A deck is
observed for a minute or two before a landing, and the variance of the coefficients, not the
model's form, is what separates a fitted AR from the best predictor: fitted on 1000 s of the same
sea instead of the window, AR(48) predicts ``rough`` 20 % better at 1.0 s. The order is 64 on the
0.25 s grid (16 s of memory, two to three wave periods). Measured on tuning seeds 100-101 (120 s
streams, errors after 60 s), 1.0 s RMS, AR(32) forward-only / AR(64) forward-only / AR(64)
forward-backward: rough 0.0464 / 0.0413 / 0.0404 rad, swell 0.0448 / 0.0424 / 0.0410, irregular
0.0225 / 0.0205 / 0.0197. AR(80) gave 0.0391 / 0.0411 / 0.0193 at a quarter more CPU; AR(96)
was worse on rough (0.0418).

Heave (``heave_lags`` >= 0, off by default): roll, pitch and heave are driven by the same waves, and
heave is observed with a far better signal-to-noise ratio. The coupled model adds to each angle's AR
the heave values ``h_k .. h_{k-L}`` of the same grid (``s_k = sum_i a_i s_{k-i} + sum_l c_l h_{k-l}
+ w_k``, heave its own AR) and lets the three driving noises correlate (``noise_cov``, 3 x 3). The
three axes then share one filter (state 3p, covariance (3p, 3p)), so a heave observation corrects
roll and pitch too. ``c`` is fitted on the forward residuals of the angles' AR (two stages: the
angles' AR stays the forward-backward fit); ``noise_cov`` is the residuals' covariance. It is off:
on ``rough`` it predicts barely better than the axes apart, far from what heave is worth to the
prediction limit, which draws most of that from heave's last second given the true cross-spectrum; a
few lags fitted on a two-minute window do not learn it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["MIN_ORDER", "ArKfModel", "ArKfState", "fit", "forecast", "forecast_mean", "start", "update"]

FloatArray = npt.NDArray[np.float64]
_N_AXES = 3
MIN_ORDER = 4


@dataclass(frozen=True, kw_only=True)
class ArKfModel:
    """AR(p) of each axis' signal: ``coeffs`` (3, p) (a_1 .. a_p), ``mean`` (3,), ``q`` (3,) the
    driving noise variance per grid step, ``dt_s`` the grid step; ``n_equations`` the least-squares
    equations the coefficients were fitted on (0: known coefficients, no estimation variance);
    ``signal_var`` (3,) the window's variance about ``mean`` and ``drift_gain_per_s2`` the gain of
    the forecast variance that grows with the square of the lead time
    (:meth:`drift_variance`); ``filter_q_scale`` multiplies the driving noise the *filter* assumes
    (its gain: a fitted model of a drifting sea tracks it better with more process noise), not the
    forecast's own variance run."""

    coeffs: FloatArray
    mean: FloatArray
    q: FloatArray
    dt_s: float
    n_equations: int = 0
    signal_var: FloatArray | None = None
    drift_gain_per_s2: float = 0.0
    cross: FloatArray | None = None
    noise_cov: FloatArray | None = None
    filter_q_scale: float = 1.0

    @property
    def coupled(self) -> bool:
        """Whether roll and pitch read heave (``cross`` (2, L + 1): the weights of heave's grid
        values ``h_k .. h_{k-L}`` in roll's and pitch's ``s_k``; ``noise_cov`` (3, 3) the driving
        noises' covariance, ``q`` its diagonal); then :class:`ArKfState` ``P`` is (3p, 3p)."""
        return self.cross is not None and self.noise_cov is not None

    @property
    def estimation_factor(self) -> float:
        """``1 + p / n``: how much a forecast's error variance grows because the p coefficients are
        estimated from n equations (the classical first-order term of an estimated AR's forecast
        error; 1 with known coefficients)."""
        return 1.0 + self.order / self.n_equations if self.n_equations > 0 else 1.0

    def drift_variance(self, lead_s: FloatArray) -> FloatArray:
        """The variance (3, n) a forecast ``lead_s`` (n,) ahead gains from the fitted model's error
        beyond :attr:`estimation_factor`: ``c (p / n) var(s) lead^2``, c = ``drift_gain_per_s2``. A
        fitted AR misplaces the spectrum's peak by a frequency error whose variance falls as p / n,
        and a frequency error drifts the forecast's phase linearly with the lead, so its error
        variance grows with the lead's square, where the filter's own forecast variance grows about
        linearly. Zero without a gain, a signal variance or fitted coefficients."""
        lead = np.asarray(lead_s, dtype=np.float64)
        if self.drift_gain_per_s2 <= 0.0 or self.signal_var is None or self.n_equations <= 0:
            return np.zeros((_N_AXES, lead.size))
        scale = self.drift_gain_per_s2 * self.order / self.n_equations
        return np.asarray(scale * self.signal_var[:, None] * lead[None, :] ** 2, dtype=np.float64)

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
    ``k + 1 = newest``; ``P`` (3, p, p) their covariance per axis, or (3p, 3p) jointly (axis-major)
    under a :attr:`~ArKfModel.coupled` model."""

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


def fit(
    t_s: FloatArray,
    values: FloatArray,
    noise_var: FloatArray,
    order: int,
    dt_s: float,
    *,
    forward_backward: bool = True,
    drift_gain_per_s2: float = 0.0,
    heave_lags: int = -1,
    filter_q_scale: float = 1.0,
) -> ArKfModel:
    """Fit the model on a window (``t_s`` (n,), ``values`` (3, n)); ``noise_var`` (3,) the sensor's
    variances. A window shorter than ``3 order + 2`` grid steps gets the order it supports; ValueError
    when that is below :data:`MIN_ORDER`. ``forward_backward``: least squares over the forward and the
    time-reversed equations together (see the module docstring); ``q`` is then their pooled residual
    variance per degree of freedom. ``drift_gain_per_s2``: see :meth:`ArKfModel.drift_variance`.
    ``heave_lags`` L >= 0: the coupled model (module docstring) with heave's values ``h_k .. h_{k-L}``
    (L < order); negative: the three axes apart. ``filter_q_scale``: see :class:`ArKfModel`."""
    grid, means, _ = _bins(t_s, values, dt_s)
    m = grid.size
    order = min(order, (m - 2) // 3)
    if order < MIN_ORDER:
        raise ValueError(f"AR needs >= {3 * MIN_ORDER + 2} grid points of {dt_s} s, got {m}")
    mean = means.mean(axis=1)
    coeffs = np.zeros((_N_AXES, order))
    q = np.zeros(_N_AXES)
    for j in range(_N_AXES):
        y = means[j] - mean[j]
        lag = np.lib.stride_tricks.sliding_window_view(y, order + 1)
        A = np.ascontiguousarray(lag[:, :order][:, ::-1])  # row k: s_{k-1} .. s_{k-p}
        b = lag[:, order]
        if forward_backward:  # row k: s_{k+1} .. s_{k+p} predicting s_k
            A = np.concatenate([A, np.ascontiguousarray(lag[:, 1:])])
            b = np.concatenate([b, lag[:, 0]])
        AtA = A.T @ A
        AtA[np.diag_indices(order)] += 1e-9 * float(np.trace(AtA)) / order + 1e-12
        a = np.linalg.solve(AtA, A.T @ b)
        resid = float(np.sum((b - A @ a) ** 2)) / (b.size - order)  # unbiased: p parameters fitted
        q[j] = max(resid, 1e-12)
        coeffs[j] = a
    n_eq = (m - order) * (2 if forward_backward else 1)  # the rows of every axis' regression
    cross, noise_cov = None, None
    if 0 <= heave_lags < order:
        cross, noise_cov = _heave_terms(means - mean[:, None], coeffs, q, heave_lags)
        q = np.asarray(np.diag(noise_cov), dtype=np.float64)
    return ArKfModel(
        coeffs=coeffs,
        mean=mean,
        q=q,
        dt_s=dt_s,
        n_equations=n_eq,
        signal_var=np.asarray(means.var(axis=1), dtype=np.float64),
        drift_gain_per_s2=drift_gain_per_s2,
        cross=cross,
        noise_cov=noise_cov,
        filter_q_scale=filter_q_scale,
    )


def _heave_terms(
    dev: FloatArray, coeffs: FloatArray, q: FloatArray, lags: int
) -> tuple[FloatArray, FloatArray]:
    """The coupled model's heave weights ``c`` (2, L + 1) and noise covariance (3, 3) from the bin
    deviations ``dev`` (3, m) and the axes' own AR ``coeffs`` (3, p) and residual variances ``q``:
    least squares of each angle's forward residual ``r_k`` on ``h_k .. h_{k-L}``; then the driving
    noise of an angle's new grid value is ``r_k - c . h`` plus ``c_0`` times heave's own (heave's new
    value enters it in the same step): ``noise_cov = T S T^T`` with ``S`` the covariance of
    ``(r_roll - c h, r_pitch - c h, r_heave)`` (its diagonal scaled to the forward-backward ``q``,
    the angles' by how much ``c`` shrank their forward residual) and ``T = I + c_0 e_{0,1} e_2^T``."""
    p = coeffs.shape[1]
    m = dev.shape[1]
    rows = np.arange(p, m)
    lagged = np.stack([dev[:, rows - i] for i in range(1, p + 1)], axis=2)  # (3, n, p)
    resid = dev[:, rows] - np.einsum("jnp,jp->jn", lagged, coeffs)
    hx = np.stack([dev[2, rows - i] for i in range(lags + 1)], axis=1)  # (n, L + 1)
    hth = hx.T @ hx
    hth[np.diag_indices(lags + 1)] += 1e-9 * float(np.trace(hth)) / (lags + 1) + 1e-15
    cross = np.linalg.solve(hth, hx.T @ resid[:2].T).T  # (2, L + 1)
    r2 = resid.copy()
    r2[:2] -= cross @ hx.T
    dof = np.array([p + lags + 1, p + lags + 1, p], dtype=np.float64)
    S = (r2 @ r2.T) / np.sqrt(np.outer(rows.size - dof, rows.size - dof))
    own = np.sum(resid**2, axis=1) / (rows.size - p)  # the forward residual before c
    shrink = np.ones(3)
    shrink[:2] = np.diag(S)[:2] / np.maximum(own[:2], 1e-30)
    scale = np.sqrt(np.maximum(q * shrink, 1e-12) / np.maximum(np.diag(S), 1e-30))
    S = S * np.outer(scale, scale)
    T = np.eye(3)
    T[0, 2], T[1, 2] = cross[0, 0], cross[1, 0]
    cov = T @ S @ T.T
    return np.asarray(cross, dtype=np.float64), np.asarray(0.5 * (cov + cov.T), dtype=np.float64)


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
    P[:, 0, 0] += model.q * model.filter_q_scale
    if model.coupled:
        joint = np.zeros((_N_AXES * p, _N_AXES * p))
        for j in range(_N_AXES):
            joint[j * p : (j + 1) * p, j * p : (j + 1) * p] = P[j]
        return ArKfState(newest=newest, x=x, P=joint)
    return ArKfState(newest=newest, x=x, P=P)


def _heads(p: int) -> npt.NDArray[np.intp]:
    """The joint state's rows of each axis' newest value (0, p, 2p)."""
    return np.arange(_N_AXES, dtype=np.intp) * p


def _shift_source(p: int) -> npt.NDArray[np.intp]:
    """Row ``i`` of the joint state after a grid step is row ``src[i]`` before it (each axis' values
    move one place older; the heads are overwritten)."""
    src = np.arange(_N_AXES * p, dtype=np.intp) - 1
    src[_heads(p)] = _heads(p)
    return src


def _joint_rows(model: ArKfModel) -> FloatArray:
    """The joint transition's rows W (3, 3p) of the three newest values: each axis' own AR and, for
    roll and pitch, heave's new value (``c_0`` times heave's AR row) and its last L values."""
    p = model.order
    W = np.zeros((_N_AXES, _N_AXES * p))
    for j in range(_N_AXES):
        W[j, j * p : (j + 1) * p] = model.coeffs[j]
    if model.cross is not None:
        lags = model.cross.shape[1]
        for j in range(2):
            row = model.cross[j, 0] * model.coeffs[2]
            row[: lags - 1] += model.cross[j, 1:]
            W[j, 2 * p : 3 * p] += row
    return W


def _advance_joint(state: ArKfState, model: ArKfModel, steps: int) -> ArKfState:
    """``steps`` grid steps of the coupled filter, ``x' = F x``, ``P' = F P F^T + Q``, in O(n^2)
    each (n = 3p): F shifts every axis' values and writes the three heads (:func:`_joint_rows`);
    Q is ``noise_cov`` on the heads."""
    p = model.order
    heads, src = _heads(p), _shift_source(p)
    W = _joint_rows(model)
    Q = model.filter_q_scale * (model.noise_cov if model.noise_cov is not None else np.diag(model.q))
    x, P = state.x.reshape(-1), state.P
    for _ in range(steps):
        x_new = x[src]
        x_new[heads] = W @ x
        M = P[src]
        M[heads] = W @ P
        P_new = M[:, src]
        P_new[:, heads] = M @ W.T
        P_new[np.ix_(heads, heads)] += Q
        x, P = x_new, P_new
    return ArKfState(newest=state.newest + steps, x=x.reshape(_N_AXES, p), P=P)


def _step(x: FloatArray, P: FloatArray, a: FloatArray, q: float) -> tuple[FloatArray, FloatArray]:
    """One grid step of one axis, ``x' = F x``, ``P' = F P F^T + q e_0 e_0^T`` with F the companion
    matrix of ``a`` (:meth:`ArKfModel.transition`), in O(p^2): F shifts and adds one row."""
    aP = a @ P
    x_new = np.empty_like(x)
    x_new[0] = a @ x
    x_new[1:] = x[:-1]
    P_new = np.empty_like(P)
    P_new[0, 0] = aP @ a + q
    P_new[0, 1:] = aP[:-1]
    P_new[1:, 0] = aP[:-1]
    P_new[1:, 1:] = P[:-1, :-1]
    return x_new, P_new


def _advance(state: ArKfState, model: ArKfModel, steps: int) -> ArKfState:
    if model.coupled:
        return _advance_joint(state, model, steps)
    x, P = state.x.copy(), state.P.copy()
    for j in range(_N_AXES):
        a, q = model.coeffs[j], float(model.q[j]) * model.filter_q_scale
        for _ in range(steps):
            x[j], P[j] = _step(x[j], P[j], a, q)
    return ArKfState(newest=state.newest + steps, x=x, P=P)


def update(
    state: ArKfState, model: ArKfModel, t_s: float, values: FloatArray, noise_var: FloatArray
) -> ArKfState:
    """Take one observation (3,) at ``t_s`` with variances ``noise_var`` (3,). The three axes'
    filters are updated together: the correction is elementwise arithmetic only (no reductions), so
    it gives the same bits as one axis at a time."""
    dt = model.dt_s
    need = math.ceil(t_s / dt - 1e-9)
    if need > state.newest:
        state = _advance(state, model, min(need - state.newest, 10 * model.order))
        if need > state.newest:  # a long gap: restart the grid where the observation is
            state = ArKfState(newest=need, x=state.x, P=state.P)
    u = t_s / dt - (state.newest - 1)  # position between s_{newest-1} (0) and s_newest (1)
    h0 = min(max(u, 0.0), 1.0)  # weight of x[:, 0] = s_newest
    h1 = 1.0 - h0  # weight of x[:, 1] = s_{newest-1}
    if model.coupled:
        return _update_joint(state, model, h0, values, noise_var)
    x, P = state.x, state.P
    innov = np.asarray(values, dtype=np.float64) - model.mean - (h0 * x[:, 0] + h1 * x[:, 1])
    Ph = h0 * P[:, :, 0] + h1 * P[:, :, 1]  # (3, p)
    s = h0 * Ph[:, 0] + h1 * Ph[:, 1] + np.asarray(noise_var, dtype=np.float64)
    K = Ph / s[:, None]
    Pj = P - K[:, :, None] * Ph[:, None, :]
    return ArKfState(newest=state.newest, x=x + K * innov[:, None], P=0.5 * (Pj + Pj.transpose(0, 2, 1)))


def _update_joint(
    state: ArKfState, model: ArKfModel, h0: float, values: FloatArray, noise_var: FloatArray
) -> ArKfState:
    """:func:`update` of the coupled filter: the three observations together, ``H`` (3, 3p)
    interpolating each axis' two newest values, ``K = P H^T (H P H^T + R)^-1``."""
    p = model.order
    heads = _heads(p)
    h1 = 1.0 - h0
    x, P = state.x.reshape(-1), state.P
    PH = h0 * P[:, heads] + h1 * P[:, heads + 1]  # (3p, 3)
    S = h0 * PH[heads] + h1 * PH[heads + 1] + np.diag(np.asarray(noise_var, dtype=np.float64))
    innov = np.asarray(values, dtype=np.float64) - model.mean - (h0 * x[heads] + h1 * x[heads + 1])
    K = np.linalg.solve(S, PH.T).T  # S is symmetric
    Pj = P - K @ PH.T
    x_new = x + K @ innov
    return ArKfState(newest=state.newest, x=x_new.reshape(_N_AXES, p), P=0.5 * (Pj + Pj.T))


def _marginal(state: ArKfState, model: ArKfModel) -> FloatArray:
    """Each axis' own covariance block (3, p, p) of the state's."""
    if not model.coupled:
        return state.P
    p = model.order
    return np.stack([state.P[j * p : (j + 1) * p, j * p : (j + 1) * p] for j in range(_N_AXES)])


def rebase(state: ArKfState, old: ArKfModel, new: ArKfModel) -> ArKfState:
    """The state under a re-identified model: the same signal values about the new mean."""
    if old.order != new.order:
        raise ValueError("re-identification changed the AR order")
    return ArKfState(newest=state.newest, x=state.x + (old.mean - new.mean)[:, None], P=state.P)


def _mean_run(x: FloatArray, a: FloatArray, steps: int) -> FloatArray:
    """The noise-free run of one axis' state ``x`` (p,) for ``steps`` grid steps: the newest value
    after each step, (steps,). The values sit newest first in one buffer, so each step is one dot
    product of ``a`` with the p values before it (:func:`_step`'s ``a @ x``, the same bits)."""
    p = x.size
    buf = np.empty(steps + p)
    buf[steps:] = x
    for s in range(steps - 1, -1, -1):
        buf[s] = a @ buf[s + 1 : s + 1 + p]
    return np.asarray(buf[:steps][::-1], dtype=np.float64)


def _variance_run(model: ArKfModel, P: FloatArray, steps: int) -> FloatArray:
    """``P_s[0, 0]`` for s = 1 .. steps of every axis, (3, steps), for the state covariance ``P``
    (3, p, p) run forward without observations (:func:`_step`'s ``P``, in closed form):
    ``P_s = F^s P F^sT + q sum_{r<s} F^r e0 e0^T F^rT``, so with the rows ``g_s = e0^T F^s``
    (``g_s = g_{s-1} F``: one shift and one scaled add for a companion matrix)
    ``P_s[0, 0] = g_s P g_s^T + q sum_{r<s} g_r[0]^2``. O(p) per step and axis and one batched
    product, instead of an O(p^2) covariance update per step; equal to it up to rounding."""
    a = model.coeffs
    p = model.order
    G = np.empty((_N_AXES, steps + 1, p))
    g = np.zeros((_N_AXES, p))
    g[:, 0] = 1.0
    G[:, 0] = g
    for s in range(1, steps + 1):
        g_new = g[:, :1] * a
        g_new[:, :-1] += g[:, 1:]
        g = g_new
        G[:, s] = g
    Gs = G[:, 1:]
    quad = np.sum((Gs @ P) * Gs, axis=2)
    noise = np.cumsum(G[:, :-1, 0] ** 2, axis=1) * model.q[:, None]
    return np.asarray(quad + noise, dtype=np.float64)


def _grid_forecast(
    state: ArKfState, model: ArKfModel, t_s: FloatArray
) -> tuple[FloatArray, int, npt.NDArray[np.intp], FloatArray]:
    """The grid mean (3, p + steps) (grid indices newest - p + 1 .. newest + steps, oldest first)
    that covers ``t_s``, the steps run, and each time's left grid index and weight."""
    dt, p = model.dt_s, model.order
    t = np.asarray(t_s, dtype=np.float64)
    last = int(np.ceil(float(np.max(t)) / dt)) if t.size else state.newest
    steps = max(last - state.newest, 0)
    n = p + steps
    mean = np.empty((_N_AXES, n))
    mean[:, :p] = state.x[:, ::-1]
    if model.coupled:
        W, src, heads = _joint_rows(model), _shift_source(p), _heads(p)
        x = state.x.reshape(-1)
        for s in range(steps):
            head = W @ x
            x = x[src]
            x[heads] = head
            mean[:, p + s] = head
    else:
        for j in range(_N_AXES):
            mean[j, p:] = _mean_run(state.x[j], model.coeffs[j], steps)
    pos = np.clip(t / dt - (state.newest - p + 1), 0.0, n - 1.0)
    i = np.minimum(pos.astype(np.intp), n - 2)
    return mean, steps, i, pos - i


def _lerp(grid: FloatArray, i: npt.NDArray[np.intp], w: FloatArray) -> FloatArray:
    """``grid`` (3, n) interpolated between columns ``i`` and ``i + 1`` with weights ``w``."""
    return np.asarray(grid[:, i] * (1.0 - w) + grid[:, i + 1] * w, dtype=np.float64)


def forecast_mean(state: ArKfState, model: ArKfModel, t_s: FloatArray) -> FloatArray:
    """The mean of :func:`forecast` alone (3, n), the same bits, without the variance's cost."""
    mean, _, i, w = _grid_forecast(state, model, t_s)
    return np.asarray(_lerp(mean, i, w) + model.mean[:, None], dtype=np.float64)


def forecast(state: ArKfState, model: ArKfModel, t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean (3, n) and standard deviation (3, n) of the signal at ``t_s`` (linear interpolation of
    the grid forecast; times before the state's window are clamped to its oldest value). The
    variance a forecast adds to the filtered state's is scaled by the model's
    :attr:`~ArKfModel.estimation_factor`: on tuning seeds 100-101 (AR(64), 120 s streams) that moved
    the 90 % interval's coverage at 0.5 / 1.0 s from 0.894 / 0.892 to 0.909 / 0.903 on ``rough``,
    0.907 / 0.874 to 0.918 / 0.896 on ``swell`` and 0.924 / 0.859 to 0.931 / 0.872 on ``irregular``."""
    p = model.order
    mean, steps, i, w = _grid_forecast(state, model, t_s)
    out_m = _lerp(mean, i, w) + model.mean[:, None]
    var = np.empty(mean.shape)
    P = _marginal(state, model)  # coupled: each axis' own block (its heave terms left out)
    var[:, :p] = np.diagonal(P, axis1=1, axis2=2)[:, ::-1]
    v0 = P[:, 0, 0]
    if steps:
        run = _variance_run(model, P, steps)
        var[:, p:] = v0[:, None] + (run - v0[:, None]) * model.estimation_factor
        if model.signal_var is not None and model.drift_gain_per_s2 > 0.0:
            # Up to the signal's own variance: no forecast is worse than the mean.
            grown = var[:, p:] + model.drift_variance(model.dt_s * np.arange(1, steps + 1, dtype=np.float64))
            var[:, p:] = np.minimum(grown, np.maximum(var[:, p:], model.signal_var[:, None]))
    # Interpolated variance (a bound: the two neighbours' correlation is close to 1 on this grid).
    out_s = np.sqrt(np.maximum(_lerp(var, i, w), 0.0))
    return np.asarray(out_m, dtype=np.float64), np.asarray(out_s, dtype=np.float64)
