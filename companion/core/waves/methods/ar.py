"""``ar``: an AR(p) least-squares model of each axis on a uniformly resampled grid.

Its model (:class:`ArConfig`: order and grid step) is also what ``lsq-kf`` uses for its residual AR
and for its AR fallback of the observations; :func:`ar_forecast` runs either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config.schema import param
from companion.config.sections.waves import WavesConfig
from companion.core.waves import kalman
from companion.core.waves.errors import UnknownMethodError
from companion.core.waves.identify import ar_extend, ar_gain, identify_ar
from companion.core.waves.kalman import ModeFilter
from companion.core.waves.protocol import EstimatorEntry, FloatArray, Seen, SingleForecast
from companion.core.waves.records import IdentifiedModes, ObservationWindow
from companion.core.waves.samples import SampleLog

__all__ = ["ENTRY", "Ar", "ArConfig", "ArState", "ar_forecast", "gain_of"]

GAIN_HORIZON_S = 2.0  # forecasts up to this far ahead are one matrix product (see identify.ar_gain)


@dataclass(frozen=True, kw_only=True)
class ArConfig:
    """[waves.ar]: the AR(p) model of ``ar``, and of ``lsq-kf``'s residual and fallback AR."""

    order: int = param(
        48,
        unit="-",
        min=1,
        max=200,
        description="ar and lsq-kf's AR parts: autoregression order p (best of 12/24/48 measured)",
    )
    dt_s: float = param(
        0.1, unit="s", min=0.005, max=1.0, description="ar and lsq-kf's AR parts: step of the resampled grid"
    )


def gain_of(coeffs: FloatArray | None, ar: ArConfig) -> FloatArray | None:
    """The forecast gain of ``coeffs`` over :data:`GAIN_HORIZON_S` (None for no coefficients)."""
    if coeffs is None:
        return None
    return ar_gain(coeffs, math.ceil(GAIN_HORIZON_S / ar.dt_s))


def ar_forecast(
    log: SampleLog,
    t_s: FloatArray,
    coeffs: FloatArray,
    mean: FloatArray,
    dt_s: float,
    filt: ModeFilter | None,
    gain: FloatArray | None,
) -> FloatArray:
    """AR(p) forecast (3, n) at ``t_s`` of the observations, or, with ``filt``, of the
    observations' residual about the filter's modes. ``gain`` (see identify.ar_gain) makes it
    one matrix product when the horizon fits; otherwise the AR recursion runs step by step."""
    p = coeffs.shape[1]
    dt = dt_s
    t_last = log.last_t_s
    t_hist, v_hist = log.window(t_last - (p + 1) * dt)
    grid = np.asarray(t_last - dt * np.arange(p)[::-1], dtype=np.float64)  # oldest .. newest
    hist = np.array([np.interp(grid, t_hist, v_hist[j]) for j in range(3)]) - mean[:, None]
    hist = np.asarray(hist, dtype=np.float64)
    if filt is not None:
        hist = hist - kalman.values_at(filt, grid)
    n_steps = max(math.ceil((float(np.max(t_s)) - t_last) / dt), 0)
    if gain is not None and n_steps <= gain.shape[1]:
        fut = np.einsum("jsp,jp->js", gain[:, :n_steps], hist)
        series = np.concatenate([hist, fut], axis=1)
    else:
        series = ar_extend(coeffs, hist, n_steps)
    t_grid = t_last + dt * (np.arange(p + n_steps) - (p - 1))
    out = np.array([np.interp(t_s, t_grid, series[j]) for j in range(3)]) + mean[:, None]
    return np.asarray(out, dtype=np.float64)


@dataclass(frozen=True, kw_only=True)
class ArState:
    """The last identification's AR model and its forecast gain."""

    modes: IdentifiedModes | None = None
    gain: FloatArray | None = None


@dataclass(frozen=True, kw_only=True)
class Ar(SingleForecast[ArState]):
    """AR(p) per axis, identified every ``fft_interval_s`` on the window resampled to ``dt_s``."""

    cfg: WavesConfig
    ar: ArConfig
    name: str = "ar"
    identifies: bool = True

    def init(self) -> ArState:
        return ArState()

    def identify(self, window: ObservationWindow) -> IdentifiedModes:
        return identify_ar(window, self.cfg, order=self.ar.order, dt_s=self.ar.dt_s)

    def apply(self, state: ArState, modes: IdentifiedModes, seen: Seen) -> ArState:
        return ArState(modes=modes, gain=gain_of(modes.ar_coeffs, self.ar))

    def ready(self, state: ArState) -> bool:
        return state.modes is not None and state.modes.ar_coeffs is not None

    def candidate(self, state: ArState, log: SampleLog, t_s: FloatArray, k: int) -> FloatArray:
        modes = state.modes
        if modes is None or modes.ar_coeffs is None or modes.ar_mean is None:
            raise UnknownMethodError("AR coefficients missing on a ready state")
        return ar_forecast(log, t_s, modes.ar_coeffs, modes.ar_mean, self.ar.dt_s, None, state.gain)


def _build(cfg: WavesConfig) -> Ar:
    return Ar(cfg=cfg, ar=cfg.methods.get(ArConfig))


ENTRY = EstimatorEntry(build=_build, config=ArConfig, summary="AR(p) least squares on a resampled grid")
