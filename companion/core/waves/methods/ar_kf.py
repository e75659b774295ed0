"""``ar-kf``: an AR model of the noise-free signal observed through a Kalman filter on the real
timestamps (the model and filter are :mod:`companion.core.waves.ar_kf`); its forecast carries a
standard deviation. Made for continuous-spectrum seas; ``lsq-kf`` composes it as its fallback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.config.schema import param
from companion.config.sections.waves import WavesConfig
from companion.core.waves import ar_kf as signal
from companion.core.waves.errors import UnknownMethodError
from companion.core.waves.protocol import Choice, EstimatorEntry, FloatArray, Noise, Seen, SingleForecast
from companion.core.waves.records import AxisModes, IdentifiedModes, ObservationWindow
from companion.core.waves.samples import SampleLog

__all__ = ["ENTRY", "ArKf", "ArKfConfig", "ArKfTrack"]


@dataclass(frozen=True, kw_only=True)
class ArKfConfig:
    """[waves.ar-kf]: the signal model (also ``lsq-kf``'s fallback when its ``fallback`` is ``ar-kf``)."""

    order: int = param(64, unit="-", min=2, max=200, description="Autoregression order p of the signal model")
    dt_s: float = param(
        0.25, unit="s", min=0.02, max=1.0, description="Grid step of the signal model (memory = order x step)"
    )
    forward_backward: bool = param(
        True,
        unit="-",
        description="Fit the AR on the forward and the time-reversed equations together (twice the "
        "equations for a stationary deck, a lower coefficient variance); false = forward only",
    )
    drift_gain_per_s2: float = param(
        0.0,
        unit="1/s^2",
        min=0.0,
        max=10.0,
        description="The forecast's variance grows by this x (order / equations) x the window's variance "
        "x lead^2 beyond the filter's own: the fitted model's frequency error drifts the phase with the lead "
        "(widens the std at longer leads); 0 = the filter's variance x (1 + order / equations) only. Off: "
        "it moved one sea's coverage into the 88-92 % band and another's out of it",
    )
    heave_lags: int = param(
        -1,
        unit="-",
        min=-1,
        max=16,
        description="Roll and pitch read heave: each angle's AR adds heave's grid values h_k .. h_{k-L} "
        "(this L), the three driving noises correlate, and one filter takes all three axes (state 3 x "
        "order); -1 = the axes apart. Off: on rough it predicted hardly better than the axes apart, at "
        "several times the CPU per observation",
    )
    filter_q_scale: float = param(
        1.0,
        unit="-",
        min=0.1,
        max=10.0,
        description="The filter assumes this x the fitted driving noise (a larger gain: it follows a sea "
        "whose spectrum drifts); the forecast's std still grows with the fitted noise. 1 = as fitted. "
        "Left at 1: larger values barely lowered the error on rough and widened the 90 % interval past "
        "its band",
    )


@dataclass(frozen=True, kw_only=True)
class ArKfTrack:
    """The signal model of the last identification and its filter (None until the first)."""

    model: signal.ArKfModel | None = None
    filt: signal.ArKfState | None = None


def _noise_var(noise: Noise) -> FloatArray:
    return np.maximum(np.asarray(noise, dtype=np.float64), 1e-4) ** 2


@dataclass(frozen=True, kw_only=True)
class ArKf(SingleForecast[ArKfTrack]):
    """The signal model, fitted every ``fft_interval_s``, tracked sample by sample; its forecast
    carries a standard deviation."""

    cfg: WavesConfig
    table: ArKfConfig
    name: str = "ar-kf"
    identifies: bool = True

    def init(self) -> ArKfTrack:
        return ArKfTrack()

    def observe(self, state: ArKfTrack, t_s: float, values: FloatArray, noise: Noise) -> ArKfTrack:
        if state.filt is None or state.model is None:
            return state
        return ArKfTrack(
            model=state.model, filt=signal.update(state.filt, state.model, t_s, values, _noise_var(noise))
        )

    def identify(self, window: ObservationWindow) -> IdentifiedModes:
        """The signal model's fit (:func:`signal.fit`), carried as ``signal_model`` with the driving
        noise's std per grid step in ``residual_rms``."""
        model = signal.fit(
            window.t_s,
            window.values,
            _noise_var(window.noise),
            self.table.order,
            self.table.dt_s,
            forward_backward=self.table.forward_backward,
            drift_gain_per_s2=self.table.drift_gain_per_s2,
            heave_lags=self.table.heave_lags,
            filter_q_scale=self.table.filter_q_scale,
        )
        q = np.sqrt(model.q)
        return IdentifiedModes(
            method="ar-kf",
            t_ref_s=float(window.t_s[-1]),
            window_s=window.duration_s,
            fft_accuracy_hz=1.0 / max(window.duration_s, 1e-9),
            axes=(AxisModes.empty(), AxisModes.empty(), AxisModes.empty()),
            residual_rms=(float(q[0]), float(q[1]), float(q[2])),
            signal_model=model,
        )

    def apply(self, state: ArKfTrack, modes: IdentifiedModes, seen: Seen) -> ArKfTrack:
        if modes.signal_model is None:
            raise UnknownMethodError("ar-kf identification without its signal model")
        if not seen.n_obs:
            return state
        return self.with_model(state, modes.signal_model, seen)

    def with_model(self, state: ArKfTrack, model: signal.ArKfModel, seen: Seen) -> ArKfTrack:
        """Start the filter on the log's recent samples, or carry it over to the re-identified model."""
        noise = _noise_var(seen.noise)
        if (
            state.filt is None
            or state.model is None
            or state.model.order != model.order
            or state.model.coupled != model.coupled
        ):
            t, v = seen.log.window(seen.log.last_t_s - 2.0 * model.order * model.dt_s)
            filt = signal.start(model, t, v, noise)
        else:
            filt = signal.rebase(state.filt, state.model, model)
        return ArKfTrack(model=model, filt=filt)

    def ready(self, state: ArKfTrack) -> bool:
        return state.filt is not None

    def candidate(self, state: ArKfTrack, log: SampleLog, t_s: FloatArray, k: int) -> FloatArray:
        if state.filt is None or state.model is None:
            raise UnknownMethodError("ar-kf filter missing on a ready state")
        return signal.forecast_mean(state.filt, state.model, t_s)

    def forecast(
        self, state: ArKfTrack, log: SampleLog, t_s: FloatArray, choice: Choice
    ) -> tuple[FloatArray, FloatArray | None]:
        if state.filt is None or state.model is None:
            raise UnknownMethodError("ar-kf filter missing on a ready state")
        return signal.forecast(state.filt, state.model, t_s)


def _build(cfg: WavesConfig) -> ArKf:
    return ArKf(cfg=cfg, table=cfg.methods.get(ArKfConfig))


ENTRY = EstimatorEntry(
    build=_build, config=ArKfConfig, summary="AR model of the signal in a Kalman filter; predicts its std"
)
