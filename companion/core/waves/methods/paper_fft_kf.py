"""``paper-fft-kf``: the paper's FFT identification and Kalman observer with its tuning (r = 0.05,
q = 0.01, P0 = 10) on roll and pitch; heave is held at its last observation (sec. III-A). The
faithful baseline; its confidence also needs the FFT accuracy the paper gates landing on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.config.schema import param
from companion.config.sections.waves import WavesConfig
from companion.core.waves.identify import identify_fft
from companion.core.waves.kalman import NoiseModel
from companion.core.waves.methods.ar import ArConfig
from companion.core.waves.methods.modal import ModalState, ModeObserver
from companion.core.waves.protocol import Choice, EstimatorEntry, FloatArray, Noise, Seen
from companion.core.waves.records import IdentifiedModes, ObservationWindow
from companion.core.waves.samples import SampleLog

__all__ = ["ENTRY", "PaperFftKf", "PaperFftKfConfig"]


@dataclass(frozen=True, kw_only=True)
class PaperFftKfConfig:
    """[waves.paper-fft-kf]: the paper's Kalman tuning and its FFT-accuracy gate."""

    r: float = param(0.05, unit="rad", min=1e-6, max=10.0, description="Kalman observation noise R (eq. 10)")
    q: float = param(
        0.01, unit="-", min=0.0, max=10.0, description="Process-noise gain lambda of Q_I (eq. 9)"
    )
    p0: float = param(
        10.0, unit="-", min=1e-6, max=1e6, description="Initial covariance of a newly identified mode"
    )
    fft_accuracy_threshold_hz: float = param(
        0.01,
        unit="Hz",
        min=1e-4,
        max=1.0,
        description="FFT accuracy (frequency resolution 1/window) the paper gates landing on; "
        "required for confidence",
    )


@dataclass(frozen=True, kw_only=True)
class PaperFftKf:
    """The paper's FFT modes tracked on roll and pitch by :class:`ModeObserver`."""

    cfg: WavesConfig
    observer: ModeObserver
    fft_accuracy_gate_hz: float
    name: str = "paper-fft-kf"
    identifies: bool = True

    def init(self) -> ModalState:
        return ModalState()

    def observe(self, state: ModalState, t_s: float, values: FloatArray, noise: Noise) -> ModalState:
        return self.observer.observe(state, t_s, values, noise)

    def identify(self, window: ObservationWindow) -> IdentifiedModes:
        return identify_fft(window, self.cfg)

    def apply(self, state: ModalState, modes: IdentifiedModes, seen: Seen) -> ModalState:
        return self.observer.apply(state, modes, seen.log, seen.n_obs)

    def ready(self, state: ModalState) -> bool:
        return self.observer.ready(state)

    def n_candidates(self, state: ModalState) -> int:
        return 1

    def candidate(self, state: ModalState, log: SampleLog, t_s: FloatArray, k: int) -> FloatArray:
        return self.observer.values(state, log, t_s)

    def forecast(
        self, state: ModalState, log: SampleLog, t_s: FloatArray, choice: Choice
    ) -> tuple[FloatArray, FloatArray | None]:
        return self.candidate(state, log, t_s, 0), None

    def modes_per_axis(self, state: ModalState) -> tuple[int, int, int]:
        return self.observer.modes_per_axis(state)


def _build(cfg: WavesConfig) -> PaperFftKf:
    t = cfg.methods.get(PaperFftKfConfig)
    q = (t.q, t.q, t.q)
    observer = ModeObserver(
        axes=(0, 1),
        noise=NoiseModel(paper=True, q_mode=q, q_offset=q, p0=t.p0),
        r_var=lambda _noise: np.full(2, t.r),
        match_hz=lambda modes: modes.fft_accuracy_hz * 1.01,
        cluster_hz=lambda _modes: 0.0,
        ar=cfg.methods.get(ArConfig),
    )
    return PaperFftKf(cfg=cfg, observer=observer, fft_accuracy_gate_hz=t.fft_accuracy_threshold_hz)


ENTRY = EstimatorEntry(
    build=_build, config=PaperFftKfConfig, summary="the paper's FFT + Kalman baseline (roll, pitch)"
)
