"""Kalman observer over identified modes (paper eq. 3-10), exact discretisation per sample.

All axes share one stacked state. Mode ``i`` (on axis ``axis[i]``) has the state
``v_i = [b_i, db_i/dt]`` (eq. 4) at indices ``2i, 2i+1``; the per-axis offsets ``v_off`` follow at
``2M + j``. The continuous dynamics are eq. 3/5; over a sample interval ``dt`` the transition is the
exact matrix exponential ``Psi = exp(B dt)`` (eq. 8) of each 2x2 block,
``[[cos w dt, sin(w dt)/w], [-w sin w dt, cos w dt]]``, with the *real* ``dt`` of each sample.
Process noise is eq. 9, ``Q = 1/2 (Psi Q_c Psi^T + Q_c) dt``, the update eq. 10 in Joseph form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.waves.records import AxisModes, IdentifiedModes

__all__ = ["ModeFilter", "NoiseModel", "apply_modes", "forecast_var", "propagate", "update", "values_at"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, kw_only=True)
class NoiseModel:
    """Continuous process noise ``Q_c`` per mode and offset, and the initial covariance of new modes.

    ``paper=True``: eq. 9 with ``Q_I = lambda I`` on every state (the paper's tuning).
    Otherwise mode ``i`` on axis ``j`` gets ``diag(q_j, q_j w_i^2)`` and offsets ``q_off_j``.
    ``p0`` is the paper's initial variance; ``p0_from_fit`` uses the identification's own variance
    times ``p0_scale`` when it has one.
    """

    paper: bool
    q_mode: tuple[float, float, float]
    q_offset: tuple[float, float, float]
    p0: float
    p0_scale: float = 1.0
    p0_from_fit: bool = False


@dataclass(frozen=True, kw_only=True)
class ModeFilter:
    """State of the stacked observer at ``t_s``: ``omega`` (M,) rad/s, ``axis`` (M,), ``x`` (2M+3,),
    ``P`` (2M+3, 2M+3). Arrays are never modified in place (functions return new filters)."""

    t_s: float
    omega: FloatArray
    axis: IntArray
    x: FloatArray
    P: FloatArray

    @property
    def n_modes(self) -> int:
        """M, the number of modes over all axes."""
        return int(self.omega.size)

    def modes_per_axis(self) -> tuple[int, int, int]:
        """Number of modes on roll, pitch, heave."""
        c = np.bincount(self.axis, minlength=3)
        return int(c[0]), int(c[1]), int(c[2])

    def observation_matrix(self, axes: IntArray) -> FloatArray:
        """H (len(axes), 2M+3): the sum of each axis' mode displacements plus its offset (eq. 6-7)."""
        m = self.n_modes
        H = np.zeros((axes.size, 2 * m + 3))
        rows, modes = np.nonzero(axes[:, None] == self.axis[None, :])
        H[rows, 2 * modes] = 1.0
        H[np.arange(axes.size), 2 * m + axes] = 1.0
        return H


def transition(omega: FloatArray, dt_s: float) -> FloatArray:
    """Psi = exp(B dt) (eq. 8), shape (2M+3, 2M+3), block diagonal; offsets are constant."""
    m = omega.size
    n = 2 * m + 3
    Psi = np.eye(n)
    wdt = omega * dt_s
    c, s = np.cos(wdt), np.sin(wdt)
    flat = Psi.reshape(-1)  # a view: element (2i, 2i) is at 2i (n + 1)
    k = (2 * (n + 1)) * np.arange(m)
    flat[k] = c
    flat[k + 1] = s / omega
    flat[k + n] = -omega * s
    flat[k + n + 1] = c
    return Psi


def _q_continuous(f: ModeFilter, noise: NoiseModel) -> FloatArray:
    m = f.n_modes
    if noise.paper:
        return np.full(2 * m + 3, noise.q_mode[0])
    q = np.empty(2 * m + 3)
    qa = np.asarray(noise.q_mode)[f.axis]
    q[0 : 2 * m : 2] = qa
    q[1 : 2 * m : 2] = qa * f.omega**2
    q[2 * m :] = noise.q_offset
    return q


def propagate(f: ModeFilter, t_s: float, noise: NoiseModel) -> ModeFilter:
    """Predict step of eq. 10 from ``f.t_s`` to ``t_s`` with the exact transition and eq. 9's Q."""
    dt = t_s - f.t_s
    if dt == 0.0:
        return f
    Psi = transition(f.omega, dt)
    qc = _q_continuous(f, noise)
    # Eq. 9 with a diagonal Q_c: 1/2 (Psi Q_c Psi^T + Q_c) |dt|.
    Q = 0.5 * ((Psi * qc) @ Psi.T + np.diag(qc)) * abs(dt)
    P = Psi @ f.P @ Psi.T + Q
    return ModeFilter(t_s=t_s, omega=f.omega, axis=f.axis, x=Psi @ f.x, P=0.5 * (P + P.T))


def update(f: ModeFilter, z: FloatArray, axes: IntArray, r_var: FloatArray) -> tuple[ModeFilter, FloatArray]:
    """Correction step of eq. 10 (Joseph form) with measurements ``z`` (k,) of ``axes`` (k,) and
    noise variances ``r_var`` (k,). Returns the filter and the innovation (k,)."""
    H = f.observation_matrix(axes)
    innov = z - H @ f.x
    PHt = f.P @ H.T
    S = H @ PHt + np.diag(r_var)
    K = np.linalg.solve(S, PHt.T).T
    IKH = np.eye(f.x.size) - K @ H
    P = IKH @ f.P @ IKH.T + (K * r_var) @ K.T
    return (
        ModeFilter(t_s=f.t_s, omega=f.omega, axis=f.axis, x=f.x + K @ innov, P=0.5 * (P + P.T)),
        innov,
    )


def amplitude_phase(f: ModeFilter) -> tuple[FloatArray, FloatArray]:
    """Eq. 11 with the DESIGN.md fixes: ``Phi = atan2(w b, db/dt)``, ``A = hypot(b, (db/dt)/w)``."""
    b = f.x[0 : 2 * f.n_modes : 2]
    v = f.x[1 : 2 * f.n_modes : 2]
    return np.hypot(b, v / f.omega), np.arctan2(f.omega * b, v)


def values_at(f: ModeFilter, t_s: FloatArray) -> FloatArray:
    """Eq. 12: ``b_j(t) = sum_i A_i sin(w_i (t - t_obs) + Phi_i) + v_off_j``, shape (3, n)."""
    tau = np.asarray(t_s, dtype=np.float64) - f.t_s
    amp, phase = amplitude_phase(f)
    out = np.repeat(f.x[2 * f.n_modes :, None], tau.size, axis=1)
    if f.n_modes:
        W = np.zeros((3, f.n_modes))
        W[f.axis, np.arange(f.n_modes)] = amp
        out = out + W @ np.sin(np.outer(f.omega, tau) + phase[:, None])
    return np.asarray(out, dtype=np.float64)


def forecast_var(f: ModeFilter, t_s: FloatArray, noise: NoiseModel) -> FloatArray:
    """The variance (3, n) of each axis' forecast (:func:`values_at`) at ``t_s`` (n,): the state
    covariance run forward without observations, ``h Psi(tau) P Psi(tau)^T h^T`` plus eq. 9's
    ``h Q(tau) h^T`` over the lead ``tau = t - t_obs``, with ``h`` the axis' row of
    :meth:`ModeFilter.observation_matrix`. What it leaves out: the error of the identified
    frequencies (the filter holds them fixed) and of the residual AR."""
    tau = np.asarray(t_s, dtype=np.float64) - f.t_s
    m = f.n_modes
    n_state = 2 * m + 3
    G = np.zeros((3, tau.size, n_state))  # h Psi(tau), per axis and lead
    if m:
        wt = np.outer(tau, f.omega)  # (n, M)
        G[f.axis, :, 2 * np.arange(m)] = np.cos(wt).T
        G[f.axis, :, 2 * np.arange(m) + 1] = (np.sin(wt) / f.omega).T
    G[np.arange(3), :, 2 * m + np.arange(3)] = 1.0
    quad = np.sum((G @ f.P) * G, axis=2)
    qc = _q_continuous(f, noise)
    h = f.observation_matrix(np.arange(3, dtype=np.intp))  # (3, n_state)
    q_term = 0.5 * np.abs(tau)[None, :] * ((G * G) @ qc + (h * h) @ qc[:, None])
    return np.asarray(np.maximum(quad + q_term, 0.0), dtype=np.float64)


def empty_filter(t_s: float, offsets: FloatArray, p0: float) -> ModeFilter:
    """A filter with no modes, offsets set."""
    return ModeFilter(
        t_s=t_s,
        omega=np.zeros(0),
        axis=np.zeros(0, dtype=np.intp),
        x=np.array(offsets, dtype=np.float64),
        P=np.eye(3) * p0,
    )


@dataclass(kw_only=True)
class _Source:
    """Where a slot of the new filter comes from: an old mode index, or (old = -1) mode ``new``
    of the identification's axis."""

    old: int
    new: int


def _reinit_changed_clusters(
    src: list[_Source],
    new_omega: list[float],
    new_axis: list[int],
    j: int,
    ax: AxisModes,
    old_f: FloatArray,
    old_axis: IntArray,
    cluster_hz: float,
) -> None:
    slots = [n for n, a in enumerate(new_axis) if a == j]
    matched_old = {src[n].old for n in slots if src[n].old >= 0}
    changed = [new_omega[n] / _TWO_PI for n in slots if src[n].old < 0]
    changed += [float(old_f[i]) for i in np.flatnonzero(old_axis == j) if int(i) not in matched_old]
    if not changed:
        return
    ch = np.array(changed)
    for n in slots:
        if src[n].old >= 0 and bool(np.any(np.abs(ch - new_omega[n] / _TWO_PI) <= cluster_hz)):
            src[n].old = -1


def apply_modes(
    f: ModeFilter,
    modes: IdentifiedModes,
    noise: NoiseModel,
    *,
    match_tolerance_hz: float,
    filtered_axes: tuple[int, ...],
    cluster_hz: float = 0.0,
) -> ModeFilter:
    """Re-identification (sec. III-A-2): modes within ``match_tolerance_hz`` of an existing mode of
    the same axis keep their state and covariance (their frequency takes the new value); new modes
    are initialised from the identification, propagated from ``modes.t_ref_s`` to ``f.t_s``;
    vanished modes are dropped. Offsets keep their state.

    ``cluster_hz > 0`` (not the paper): a surviving mode within ``cluster_hz`` of a new or a vanished
    mode of its axis is re-initialised from the identification too - its neighbourhood was re-split,
    so its old state no longer describes the same component (this avoids a transient in the sum)."""
    old_f = f.omega / _TWO_PI
    keep_old: list[int] = []
    new_omega: list[float] = []
    new_axis: list[int] = []
    src: list[_Source] = []
    for j in filtered_axes:
        ax: AxisModes = modes.axes[j]
        used: set[int] = set()
        for k in np.argsort(ax.amplitude)[::-1]:
            fk = float(ax.freq_hz[k])
            cands = [
                int(i)
                for i in np.flatnonzero(f.axis == j)
                if int(i) not in used and abs(old_f[i] - fk) <= match_tolerance_hz
            ]
            new_omega.append(_TWO_PI * fk)
            new_axis.append(j)
            if cands:
                i_old = min(cands, key=lambda i: abs(old_f[i] - fk))
                used.add(i_old)
                keep_old.append(i_old)
                src.append(_Source(old=i_old, new=int(k)))
            else:
                src.append(_Source(old=-1, new=int(k)))
        if cluster_hz > 0.0:
            _reinit_changed_clusters(src, new_omega, new_axis, j, ax, old_f, f.axis, cluster_hz)
    m = len(new_omega)
    omega = np.array(new_omega, dtype=np.float64)
    x = np.zeros(2 * m + 3)
    P = np.zeros((2 * m + 3, 2 * m + 3))
    m_old = f.n_modes
    # Index map from new state slots to old ones (-1 for a new slot).
    old_idx = np.full(2 * m + 3, -1, dtype=np.intp)
    dt = f.t_s - modes.t_ref_s
    for n_i, sr in enumerate(src):
        if sr.old >= 0:
            old_idx[2 * n_i] = 2 * sr.old
            old_idx[2 * n_i + 1] = 2 * sr.old + 1
        else:
            ax_new = modes.axes[new_axis[n_i]]
            amp = float(ax_new.amplitude[sr.new])
            phase = float(ax_new.phase_rad[sr.new])
            var = float(ax_new.var_amplitude[sr.new])
            w = omega[n_i]
            ph = phase + w * dt
            x[2 * n_i] = amp * math.sin(ph)
            x[2 * n_i + 1] = amp * w * math.cos(ph)
            p = var * noise.p0_scale if (noise.p0_from_fit and var > 0.0) else noise.p0
            P[2 * n_i, 2 * n_i] = p
            P[2 * n_i + 1, 2 * n_i + 1] = p * (w**2 if not noise.paper else 1.0)
    old_idx[2 * m :] = 2 * m_old + np.arange(3)
    kept = np.flatnonzero(old_idx >= 0)
    x[kept] = f.x[old_idx[kept]]
    P[np.ix_(kept, kept)] = f.P[np.ix_(old_idx[kept], old_idx[kept])]
    return ModeFilter(t_s=f.t_s, omega=omega, axis=np.array(new_axis, dtype=np.intp), x=x, P=0.5 * (P + P.T))
