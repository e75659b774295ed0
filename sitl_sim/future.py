"""The deck's true future, as the oracle and the numerical fidelity are given it, sampled once.

The truth is a pure function of time (:meth:`DeckMotionLike.sample`), but a continuous-spectrum sea
(``rough``: 1040 components per axis) costs ~3 M sines for every 60 s look-ahead the oracle asks for
at 20 Hz. :class:`TrueFuture` samples the deck once on a fixed grid of ``grid_s`` (the greatest
common step of the control period and the prediction step, 0.01 s by default) in blocks as time
advances, and answers every request on that grid by slicing. A request whose start or step is not
on the grid (to within ``1e-6`` of a grid step) is sampled directly: the answer is always the deck
at the requested times, to round-off (grid times differ from ``t0 + k dt`` by ~1e-12 s).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from companion.core.records import DeckPrediction
from sitl_sim.boat import DeckMotionLike

__all__ = ["TrueFuture"]

FloatArray = npt.NDArray[np.float64]

_ON_GRID_TOL = 1e-6  # of a grid step


class TrueFuture:
    """The deck's true roll, pitch and pad z (NED, m: the scenario's heave plus ``base_z_ned_m``)
    on ``k * grid_s``, k >= 0, computed ``block_s`` at a time and kept (a landing of 240 s holds
    24 000 samples per axis). Mutable cache, owned by one episode; not thread-safe."""

    def __init__(
        self, deck: DeckMotionLike, base_z_ned_m: float, *, grid_s: float = 0.01, block_s: float = 30.0
    ) -> None:
        if not (math.isfinite(grid_s) and grid_s > 0.0 and math.isfinite(block_s) and block_s >= grid_s):
            raise ValueError(
                f"TrueFuture needs grid_s > 0 and block_s >= grid_s, got {grid_s!r}, {block_s!r}"
            )
        self._deck = deck
        self._base_z = float(base_z_ned_m)
        self._grid_s = float(grid_s)
        self._block_n = round(block_s / grid_s)
        self._rows = np.zeros((3, 0), dtype=np.float64)  # roll, pitch, z on k * grid_s, k < n

    @property
    def cached_samples(self) -> int:
        """How many grid samples are held."""
        return int(self._rows.shape[1])

    def _sample(self, times: FloatArray) -> FloatArray:
        roll, pitch, z = self._deck.sample(times)
        return np.stack([roll, pitch, z + self._base_z])

    def _extend_to(self, k_end: int) -> None:
        n = self._rows.shape[1]
        if k_end <= n:
            return
        k_new = n + self._block_n * math.ceil((k_end - n) / self._block_n)
        times = self._grid_s * np.arange(n, k_new, dtype=np.float64)
        self._rows = np.concatenate([self._rows, self._sample(times)], axis=1)

    def prediction(self, t0_s: float, dt_s: float, n: int) -> DeckPrediction:
        """The true deck at ``t0_s + k dt_s``, k < ``n``, as an exact :class:`DeckPrediction`."""
        if n < 1 or not (math.isfinite(t0_s) and math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"TrueFuture.prediction needs n >= 1 and a finite grid, got {t0_s}, {dt_s}, {n}")
        g = self._grid_s
        i0 = round(t0_s / g)
        stride = round(dt_s / g)
        on_grid = (
            i0 >= 0
            and stride >= 1
            and abs(t0_s - i0 * g) <= _ON_GRID_TOL * g
            and abs(dt_s - stride * g) <= _ON_GRID_TOL * g
        )
        if on_grid:
            self._extend_to(i0 + stride * (n - 1) + 1)
            rows = self._rows[:, i0 : i0 + stride * (n - 1) + 1 : stride]
        else:
            rows = self._sample(t0_s + dt_s * np.arange(n, dtype=np.float64))
        return DeckPrediction(t0_s=t0_s, dt_s=dt_s, roll_rad=rows[0], pitch_rad=rows[1], z_ned_m=rows[2])
