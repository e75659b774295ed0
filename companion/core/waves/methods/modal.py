"""The Kalman observer over identified modes that ``lsq-kf`` and ``paper-fft-kf`` share (eq. 3-10).

:class:`ModeObserver` is the numerical part, fixed per method: the axes it measures, its noise
model and how it matches re-identified modes. :class:`ModalState` is the state both methods keep.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from companion.core.waves import kalman
from companion.core.waves.errors import UnknownMethodError
from companion.core.waves.kalman import ModeFilter, NoiseModel
from companion.core.waves.methods.ar import ArConfig, ar_forecast, gain_of
from companion.core.waves.protocol import FloatArray, Noise
from companion.core.waves.records import IdentifiedModes
from companion.core.waves.samples import SampleLog

__all__ = ["ModalState", "ModeObserver"]

IntArray = npt.NDArray[np.intp]


@dataclass(frozen=True, kw_only=True)
class ModalState:
    """The mode filter (None before the first identification with observations), the last
    identification and the forecast gains of its residual AR and its AR of the observations."""

    filt: ModeFilter | None = None
    modes: IdentifiedModes | None = None
    gains: tuple[FloatArray | None, FloatArray | None] = (None, None)


@dataclass(frozen=True, kw_only=True)
class ModeObserver:
    """Kalman observer of ``axes`` (0 roll, 1 pitch, 2 heave; an axis not measured is held at its
    last observation) with ``noise``; ``r_var(noise)`` the measurement variances (k,) for the
    sensor's 1-sigma noise; a re-identified mode within ``match_hz(modes)`` of a tracked one keeps
    its state; a survivor within ``cluster_hz(modes)`` of a new or vanished mode is re-initialised.
    ``ar``: the residual AR's grid (:class:`ArConfig`)."""

    axes: tuple[int, ...]
    noise: NoiseModel
    r_var: Callable[[Noise], FloatArray]
    match_hz: Callable[[IdentifiedModes], float]
    cluster_hz: Callable[[IdentifiedModes], float]
    ar: ArConfig

    @cached_property
    def index(self) -> IntArray:
        """``axes`` as a read-only index array (k,)."""
        idx = np.array(self.axes, dtype=np.intp)
        idx.flags.writeable = False
        return idx

    def observe(self, state: ModalState, t_s: float, values: FloatArray, noise: Noise) -> ModalState:
        """Propagate the filter to ``t_s`` and update it with the measured axes of ``values``."""
        if state.filt is None:
            return state
        filt = kalman.propagate(state.filt, t_s, self.noise)
        filt, _ = kalman.update(filt, values[self.index], self.index, self.r_var(noise))
        return ModalState(filt=filt, modes=state.modes, gains=state.gains)

    def apply(self, state: ModalState, modes: IdentifiedModes, log: SampleLog, n_obs: int) -> ModalState:
        """New modes start, vanished modes are dropped, surviving modes keep their state and
        covariance (sec. III-A-2); the filter starts at the first identification with observations."""
        gains = (gain_of(modes.ar_coeffs, self.ar), gain_of(modes.raw_ar_coeffs, self.ar))
        if n_obs == 0:
            return ModalState(filt=state.filt, modes=modes, gains=gains)
        filt = state.filt
        if filt is None:
            offsets = np.array([ax.offset for ax in modes.axes], dtype=np.float64)
            filt = kalman.empty_filter(modes.t_ref_s, offsets, self.noise.p0)
            filt = kalman.propagate(filt, log.last_t_s, self.noise)
        filt = kalman.apply_modes(
            filt,
            modes,
            self.noise,
            match_tolerance_hz=self.match_hz(modes),
            filtered_axes=self.axes,
            cluster_hz=self.cluster_hz(modes),
        )
        return ModalState(filt=filt, modes=modes, gains=gains)

    def ready(self, state: ModalState) -> bool:
        return state.filt is not None and state.filt.n_modes > 0

    def values(self, state: ModalState, log: SampleLog, t_s: FloatArray) -> FloatArray:
        """The modes' forecast (3, n) plus the residual AR where one was kept."""
        if state.filt is None:
            raise UnknownMethodError("filter missing on a ready state")
        out = kalman.values_at(state.filt, t_s)
        modes = state.modes
        if modes is not None and modes.ar_coeffs is not None and np.any(modes.ar_coeffs):
            out = out + ar_forecast(
                log, t_s, modes.ar_coeffs, np.zeros(3), self.ar.dt_s, state.filt, state.gains[0]
            )
        if 2 not in self.axes:
            out[2] = log.last_values()[2]
        return out

    def raw_ar(self, state: ModalState, log: SampleLog, t_s: FloatArray) -> FloatArray | None:
        """The AR of the observations the identification gave (None when it gave none)."""
        modes = state.modes
        if modes is None or modes.raw_ar_coeffs is None or modes.raw_ar_mean is None:
            return None
        return ar_forecast(
            log, t_s, modes.raw_ar_coeffs, modes.raw_ar_mean, self.ar.dt_s, None, state.gains[1]
        )

    def modes_per_axis(self, state: ModalState) -> tuple[int, int, int]:
        return state.filt.modes_per_axis() if state.filt is not None else (0, 0, 0)
