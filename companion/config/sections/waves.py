"""[waves]: deck-motion identification, Kalman observer and prediction (paper sec. III-A)."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["WavesConfig"]


@dataclass(frozen=True, kw_only=True)
class WavesConfig:
    fft_interval_s: float = param(
        5.0, unit="s", min=0.5, max=120.0, description="Period between mode identifications (dT_FFT)"
    )
    amplitude_gate: float = param(
        0.02,
        unit="-",
        min=0.0,
        max=1.0,
        description="Modes below this fraction of the largest mode are discarded (A_gate, eq. 2)",
    )
    kalman_r: float = param(
        0.05, unit="rad", min=1e-6, max=10.0, description="Kalman observation noise R (eq. 10)"
    )
    kalman_q: float = param(
        0.01, unit="-", min=0.0, max=10.0, description="Process-noise gain lambda of Q_I (eq. 9)"
    )
    kalman_p0: float = param(
        10.0, unit="-", min=1e-6, max=1e6, description="Initial covariance of a newly identified mode"
    )
