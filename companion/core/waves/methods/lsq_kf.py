"""``lsq-kf``: least-squares identification on the real timestamps and a Kalman observer of roll,
pitch *and heave* with the sensor's own noise and a physically scaled process noise (the default,
chosen by ``zerotilt bench predict``).

Two candidate forecasts per axis, chosen by online skill: the modes plus the residual AR, and a
fallback for a sea no few sinusoids describe. The fallback is composed, not switched on a name:
``fallback = "ar-kf"`` makes it an :class:`~companion.core.waves.methods.ar_kf.ArKf` (its own table
``[waves.ar-kf]``), which itself falls back to the AR of the observations while it has no model;
``fallback = "ar"`` makes it the AR of the observations (``[waves.ar]``) alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from companion.config.schema import param
from companion.config.sections.waves import WavesConfig
from companion.core.waves import kalman
from companion.core.waves.identify import identify_lsq
from companion.core.waves.kalman import NoiseModel
from companion.core.waves.methods.ar import ArConfig
from companion.core.waves.methods.ar_kf import ArKf, ArKfConfig, ArKfTrack
from companion.core.waves.methods.modal import ModalState, ModeObserver
from companion.core.waves.protocol import Choice, EstimatorEntry, FloatArray, Noise, Seen
from companion.core.waves.records import IdentifiedModes, ObservationWindow
from companion.core.waves.samples import SampleLog

__all__ = ["ENTRY", "LsqKf", "LsqKfConfig", "LsqKfState"]


@dataclass(frozen=True, kw_only=True)
class LsqKfConfig:
    """[waves.lsq-kf]: the least-squares identification and its Kalman observer."""

    process_noise: float = param(
        1e-5,
        unit="rad^2/s",
        min=0.0,
        max=1.0,
        description="Continuous process noise of each mode's displacement (velocity gets omega^2 x)",
    )
    offset_noise: float = param(
        1e-5, unit="rad^2/s", min=0.0, max=1.0, description="Random-walk noise of the per-axis offset"
    )
    heave_noise_scale: float = param(
        4.0,
        unit="m^2/rad^2",
        min=0.0,
        max=1e4,
        description="Heave process noise = this x the angle process noise",
    )
    p0: float = param(
        10.0,
        unit="-",
        min=1e-6,
        max=1e6,
        description="Initial covariance of the offsets (and of a mode without a fit variance)",
    )
    p0_scale: float = param(
        1.0,
        unit="-",
        min=1e-3,
        max=1e6,
        description="A new mode's initial covariance = this x its least-squares variance",
    )
    match_tolerance_hz: float = param(
        0.004,
        unit="Hz",
        min=1e-5,
        max=0.1,
        description="A re-identified mode within this of an existing one keeps its state",
    )
    cluster_factor: float = param(
        1.5,
        unit="-",
        min=0.0,
        max=10.0,
        description="A surviving mode within this x (1/window) of a new or vanished mode is "
        "re-initialised from the identification (0 = never)",
    )
    decimate_hz: float = param(
        5.0,
        unit="Hz",
        min=2.0,
        max=200.0,
        description="Identification thins the window to about this rate (bin means, real times)",
    )
    fallback: str = param(
        "ar-kf",
        unit="-",
        choices=("ar-kf", "ar"),
        description="The forecast an axis switches to when its modes predict worse (online skill): "
        "ar-kf (the signal model in a Kalman filter, [waves.ar-kf]) or ar (AR of the raw observations, "
        "[waves.ar])",
    )
    modal_std_scale: float = param(
        0.0,
        unit="-",
        min=0.0,
        max=100.0,
        description="The modes' forecast carries a std: this x the mode filter's covariance run forward "
        "(it leaves out the identified frequencies' error); 0 = no std while an axis is on its modes. Off: "
        "on harsh that spread grows faster with the lead than the error does, so no one scale calibrates it",
    )


@dataclass(frozen=True, kw_only=True)
class LsqKfState:
    """The mode filter's state and, with the ``ar-kf`` fallback, the signal model's."""

    modal: ModalState = field(default_factory=ModalState)
    signal: ArKfTrack = field(default_factory=ArKfTrack)


@dataclass(frozen=True, kw_only=True)
class LsqKf:
    """Modes by least squares (``identify_lsq``), tracked by :class:`ModeObserver` on all three axes;
    ``signal`` the composed ``ar-kf`` fallback (None: the AR of the observations is the fallback)."""

    cfg: WavesConfig
    table: LsqKfConfig
    ar: ArConfig
    observer: ModeObserver
    signal: ArKf | None
    name: str = "lsq-kf"
    identifies: bool = True
    fft_accuracy_gate_hz: float = math.inf

    def init(self) -> LsqKfState:
        return LsqKfState()

    def observe(self, state: LsqKfState, t_s: float, values: FloatArray, noise: Noise) -> LsqKfState:
        modal = self.observer.observe(state.modal, t_s, values, noise)
        sig = (
            self.signal.observe(state.signal, t_s, values, noise) if self.signal is not None else state.signal
        )
        return LsqKfState(modal=modal, signal=sig)

    def identify(self, window: ObservationWindow) -> IdentifiedModes:
        t = self.table
        modes = identify_lsq(
            window, self.cfg, decimate_hz=t.decimate_hz, ar_order=self.ar.order, ar_dt_s=self.ar.dt_s
        )
        if self.signal is None:
            return modes
        try:
            sig = self.signal.identify(window).signal_model
        except ValueError:  # a window too short for the signal model: the modes alone
            sig = None
        return replace(modes, signal_model=sig)

    def apply(self, state: LsqKfState, modes: IdentifiedModes, seen: Seen) -> LsqKfState:
        sig = state.signal
        if self.signal is not None and modes.signal_model is not None and seen.n_obs:
            sig = self.signal.with_model(sig, modes.signal_model, seen)
        return LsqKfState(modal=self.observer.apply(state.modal, modes, seen.log, seen.n_obs), signal=sig)

    def ready(self, state: LsqKfState) -> bool:
        return self.observer.ready(state.modal)

    def _signal_ready(self, state: LsqKfState) -> bool:
        return self.signal is not None and self.signal.ready(state.signal)

    def n_candidates(self, state: LsqKfState) -> int:
        modes = state.modal.modes
        if modes is None:
            return 1
        if self._signal_ready(state):
            return 2
        return 2 if modes.raw_ar_coeffs is not None and modes.raw_ar_mean is not None else 1

    def candidate(self, state: LsqKfState, log: SampleLog, t_s: FloatArray, k: int) -> FloatArray:
        if k == 1 and self.signal is not None and self._signal_ready(state):
            return self.signal.candidate(state.signal, log, t_s, 0)
        raw = self.observer.raw_ar(state.modal, log, t_s) if k == 1 else None
        return raw if raw is not None else self.observer.values(state.modal, log, t_s)

    def forecast(
        self, state: LsqKfState, log: SampleLog, t_s: FloatArray, choice: Choice
    ) -> tuple[FloatArray, FloatArray | None]:
        if self.signal is not None and self._signal_ready(state) and choice == (1, 1, 1):
            return self.signal.forecast(state.signal, log, t_s, choice)  # every axis on the signal model
        n_cands = self.n_candidates(state)
        pick = [min(c, n_cands - 1) for c in choice]
        cands = {k: self.candidate(state, log, t_s, k) for k in sorted(set(pick))}
        mean = np.array([cands[pick[j]][j] for j in range(3)])
        return mean, self._std(state, log, t_s, pick, choice)

    def _std(
        self, state: LsqKfState, log: SampleLog, t_s: FloatArray, pick: list[int], choice: Choice
    ) -> FloatArray | None:
        """Each axis' std from the forecast it is on: the modes' (``modal_std_scale`` x the mode
        filter's), the signal model's; None when an axis is on a forecast without one (the AR of
        the observations) or the modes carry none."""
        scale = self.table.modal_std_scale
        filt = state.modal.filt
        if scale <= 0.0 or filt is None:
            return None
        on_signal = [p == 1 and self._signal_ready(state) for p in pick]
        modes = state.modal.modes
        raw = modes is not None and modes.raw_ar_coeffs is not None and modes.raw_ar_mean is not None
        if raw and any(p == 1 and not s for p, s in zip(pick, on_signal, strict=True)):
            return None  # that axis is on the AR of the observations, which gives no std
        std = scale * np.sqrt(kalman.forecast_var(filt, t_s, self.observer.noise))
        if any(on_signal) and self.signal is not None:
            sig_std = self.signal.forecast(state.signal, log, t_s, choice)[1]
            if sig_std is None:
                return None
            for j in range(3):
                if on_signal[j]:
                    std[j] = sig_std[j]
        return np.asarray(std, dtype=np.float64)

    def modes_per_axis(self, state: LsqKfState) -> tuple[int, int, int]:
        return self.observer.modes_per_axis(state.modal)


def _build(cfg: WavesConfig) -> LsqKf:
    t = cfg.methods.get(LsqKfConfig)
    ar = cfg.methods.get(ArConfig)
    qh = t.process_noise * t.heave_noise_scale
    noise = NoiseModel(
        paper=False,
        q_mode=(t.process_noise, t.process_noise, qh),
        q_offset=(t.offset_noise, t.offset_noise, t.offset_noise * t.heave_noise_scale),
        p0=t.p0,
        p0_scale=t.p0_scale,
        p0_from_fit=True,
    )
    observer = ModeObserver(
        axes=(0, 1, 2),
        noise=noise,
        r_var=_r_var,
        match_hz=lambda _modes: t.match_tolerance_hz,
        cluster_hz=lambda modes: modes.fft_accuracy_hz * t.cluster_factor,
        ar=ar,
    )
    signal = ArKf(cfg=cfg, table=cfg.methods.get(ArKfConfig)) if t.fallback == "ar-kf" else None
    return LsqKf(cfg=cfg, table=t, ar=ar, observer=observer, signal=signal)


def _r_var(noise: Noise) -> FloatArray:
    """Measurement variances (3,) of roll, pitch and heave for the sensor's 1-sigma ``noise``."""
    return np.asarray(np.maximum(np.asarray(noise, dtype=np.float64), 1e-4) ** 2, dtype=np.float64)


ENTRY = EstimatorEntry(
    build=_build,
    config=LsqKfConfig,
    summary="least squares on the real timestamps + Kalman, with an ar-kf or AR fallback",
)
