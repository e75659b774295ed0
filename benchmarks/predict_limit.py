"""The prediction limit: the best linear predictor of the deck given its true process and the noise.

For a deck that is a sum of sinusoids ``x_a(t) = sum_i A_ai sin(w_i t + phi_ai)`` with independent
uniformly random phases (every generated scenario of :mod:`sitl_sim.seas`: a few lines for ``harsh``,
hundreds of components of a continuous spectrum for ``rough``), the process is stationary with the
cross-covariance ``C_ab(tau) = sum_i 1/2 A_ai A_bi cos(w_i tau + phi_ai - phi_bi)`` (roll and pitch
are correlated when they share components). The minimum-variance linear predictor of
``x(t0 + h)`` from noisy observations ``y_k = x(t_k) + e_k`` is the Wiener / Gaussian-process
conditional mean ``k^T (K + R)^-1 y`` with ``K = C(t_j - t_k)`` and ``k = C(t0 + h - t_k)``; its
error variance is ``C(0) - k^T (K + R)^-1 k``. It uses the real (uneven) timestamps, the same
observations and the observation model's true noise variance. For sums of a few sines it is the
"known model" predictor (phases and amplitudes learned from the window); for spectra, the Wiener
predictor from the true autocovariance.

Heave is observed too, and on a spectral sea it is driven by the same wave components as roll and
pitch (and measured with a far better signal-to-noise ratio: 0.02 m of noise on about 1.4 m of
heave), so a method that reads heave can predict roll and pitch better than any predictor of roll
and pitch alone. The limit therefore conditions on heave as well when it is given (``heave``):
on ``rough`` (seeds 100-101) that lowers it from 0.0181 / 0.0331 to 0.0165 / 0.0295 rad at
0.5 / 1.0 s; without it a multichannel estimator could beat the "limit".

The observations used are those of the last ``window_s`` at full rate for the last ``dense_s`` and
thinned to ``thin_hz`` before: a finite-memory predictor, so the figure is an upper bound of the
infinite-memory limit (``bench predict --limit-window`` shows how much a longer memory would give).

What it knows that an estimator does not: the deck's true autocovariance, i.e. its spectrum (an
estimator must learn it from the minute or two it has observed), and the noise's true variance.
It sees the same observations, heave included, and no future. It is the best *linear* predictor
with that knowledge; it is not a bound for a predictor that adapts to the record in hand.
``bench predict --limit-roll-pitch`` adds ``limit-rp``, the same without heave: the ceiling of a
predictor that reads roll and pitch alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import cho_factor, cho_solve

from sitl_sim.seas import SineModes

__all__ = ["LimitPredictor"]

FloatArray = npt.NDArray[np.float64]
_TABLE_DT_S = 0.002


def _cross_table(a: SineModes, b: SineModes, taus: FloatArray, same: bool) -> FloatArray:
    """``C_ab`` on ``taus`` (zero across axes whose components are independent)."""
    if not same:
        return np.zeros_like(taus)
    w = 2.0 * math.pi * a.freq_hz
    c = 0.5 * a.amplitude * b.amplitude
    d = a.phase_rad - b.phase_rad
    out = np.zeros_like(taus)
    chunk = max(1, 4_000_000 // max(w.size, 1))
    for s in range(0, taus.size, chunk):
        arg = np.outer(taus[s : s + chunk], w) + d[None, :]
        out[s : s + chunk] = np.cos(arg) @ c
    return out


@dataclass(frozen=True, kw_only=True)
class LimitPredictor:
    """The Wiener predictor of roll and pitch for one deck from its roll, pitch and (when ``heave``
    is given) heave observations, jointly; see the module docstring."""

    roll: SineModes
    pitch: SineModes
    noise_var_rad2: float
    heave: SineModes | None = None
    heave_noise_var_m2: float = 0.0
    window_s: float = 30.0
    dense_s: float = 6.0
    thin_hz: float = 6.0
    max_horizon_s: float = 2.0

    def __post_init__(self) -> None:
        span = self.window_s + self.max_horizon_s + 1.0
        n = math.ceil(span / _TABLE_DT_S)
        taus = _TABLE_DT_S * np.arange(-n, n + 1, dtype=np.float64)
        axes = self._axes
        tables: dict[tuple[int, int], FloatArray] = {}
        for a in range(len(axes)):
            for b in range(a, len(axes)):
                # Components are shared exactly when the axes list the same frequencies.
                same = a == b or (
                    axes[a].n == axes[b].n and bool(np.array_equal(axes[a].freq_hz, axes[b].freq_hz))
                )
                tables[(a, b)] = _cross_table(axes[a], axes[b], taus, same)
        object.__setattr__(self, "_taus0", float(taus[0]))
        object.__setattr__(self, "_tables", tables)

    @property
    def _axes(self) -> tuple[SineModes, ...]:
        """The observed axes: roll, pitch and, when given, heave."""
        return (self.roll, self.pitch) if self.heave is None else (self.roll, self.pitch, self.heave)

    def _cov(self, a: int, b: int, tau: FloatArray) -> FloatArray:
        tables: dict[tuple[int, int], FloatArray] = object.__getattribute__(self, "_tables")
        t0: float = object.__getattribute__(self, "_taus0")
        if a > b:  # C_ba(tau) = C_ab(-tau)
            return self._cov(b, a, -tau)
        table = tables[(a, b)]
        u = (tau - t0) / _TABLE_DT_S
        i = np.clip(u.astype(np.intp), 0, table.size - 2)
        f = u - i
        return np.asarray(table[i] * (1.0 - f) + table[i + 1] * f, dtype=np.float64)

    def select(self, t_obs_s: FloatArray, t0_s: float) -> npt.NDArray[np.intp]:
        """Indices of the observations the predictor at ``t0_s`` uses."""
        recent = np.flatnonzero((t_obs_s <= t0_s) & (t_obs_s > t0_s - self.window_s))
        if recent.size == 0:
            return recent
        old = recent[t_obs_s[recent] <= t0_s - self.dense_s]
        dense = recent[t_obs_s[recent] > t0_s - self.dense_s]
        if old.size:
            bins = np.floor((t_obs_s[old] - t0_s) * self.thin_hz)
            _, first = np.unique(bins, return_index=True)
            old = old[first]
        return np.concatenate([old, dense])

    def predict(
        self, t_obs_s: FloatArray, y_rad: FloatArray, t0_s: float, horizons_s: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Mean (2, H) and standard deviation (2, H) of roll and pitch at ``t0_s + horizons_s``
        given the observations ``y_rad`` at ``t_obs_s`` (n,) up to ``t0_s``: roll and pitch (2, n),
        and heave (3, n) when the predictor has ``heave``."""
        m = len(self._axes)
        if y_rad.shape[0] != m:
            raise ValueError(f"the limit needs {m} observed axes, got shape {y_rad.shape}")
        idx = self.select(t_obs_s, t0_s)
        t = t_obs_s[idx]
        y = np.concatenate([y_rad[a, idx] for a in range(m)])
        dt = t[:, None] - t[None, :]
        n = t.size
        K = np.empty((m * n, m * n))
        for a in range(m):
            for b in range(a, m):
                block = self._cov(a, b, dt)
                K[a * n : (a + 1) * n, b * n : (b + 1) * n] = block
                K[b * n : (b + 1) * n, a * n : (a + 1) * n] = block.T
        noise = (self.noise_var_rad2, self.noise_var_rad2, self.heave_noise_var_m2)[:m]
        K[np.diag_indices(m * n)] += np.repeat(np.asarray(noise, dtype=np.float64), n)
        fac = cho_factor(K, lower=True, check_finite=False)
        alpha = cho_solve(fac, y, check_finite=False)
        h = np.asarray(horizons_s, dtype=np.float64)
        tau = (t0_s + h)[:, None] - t[None, :]  # (H, n)
        mean = np.empty((2, h.size))
        std = np.empty((2, h.size))
        for a in (0, 1):
            k = np.concatenate([self._cov(a, b, tau) for b in range(m)], axis=1)  # (H, m n)
            mean[a] = k @ alpha
            v = cho_solve(fac, k.T, check_finite=False)
            prior = float(self._cov(a, a, np.zeros(1))[0])
            std[a] = np.sqrt(np.maximum(prior - np.sum(k.T * v, axis=0), 0.0))
        return mean, std
