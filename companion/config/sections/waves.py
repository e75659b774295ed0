"""[waves]: deck-motion identification, Kalman observer and prediction (paper sec. III-A)."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["WAVE_METHODS", "WavesConfig"]

WAVE_METHODS: tuple[str, ...] = ("lsq-kf", "paper-fft-kf", "ar", "hold", "ar-kf")


@dataclass(frozen=True, kw_only=True)
class WavesConfig:
    method: str = param(
        "lsq-kf",
        unit="-",
        choices=WAVE_METHODS,
        description="Deck-motion estimator: lsq-kf (least squares on real timestamps + Kalman), "
        "paper-fft-kf (the paper's FFT + Kalman baseline), ar (AR(p) least squares), hold (last value), "
        "ar-kf (AR model of the signal in a Kalman filter, for continuous spectra; predicts its std)",
    )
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
    window_s: float = param(
        120.0,
        unit="s",
        min=5.0,
        max=600.0,
        description="Longest window of observations an identification uses (FFT accuracy = 1/window)",
    )
    min_window_s: float = param(
        10.0, unit="s", min=1.0, max=600.0, description="Observations needed before the first identification"
    )
    max_modes_per_axis: int = param(8, unit="-", min=1, max=20, description="Most modes identified per axis")
    min_freq_hz: float = param(
        0.005, unit="Hz", min=0.0, max=1.0, description="Lowest mode frequency considered"
    )
    max_freq_hz: float = param(
        1.0, unit="Hz", min=0.05, max=10.0, description="Highest mode frequency considered"
    )
    fft_accuracy_threshold_hz: float = param(
        0.01,
        unit="Hz",
        min=1e-4,
        max=1.0,
        description="FFT accuracy (frequency resolution 1/window) the paper gates landing on; "
        "required for confidence by paper-fft-kf only",
    )
    lsq_process_noise: float = param(
        1e-5,
        unit="rad^2/s",
        min=0.0,
        max=1.0,
        description="lsq-kf: continuous process noise of each mode's displacement (velocity gets omega^2 x)",
    )
    lsq_offset_noise: float = param(
        1e-5, unit="rad^2/s", min=0.0, max=1.0, description="lsq-kf: random-walk noise of the per-axis offset"
    )
    lsq_heave_noise_scale: float = param(
        4.0,
        unit="m^2/rad^2",
        min=0.0,
        max=1e4,
        description="lsq-kf: heave process noise = this x the angle process noise",
    )
    lsq_p0_scale: float = param(
        1.0,
        unit="-",
        min=1e-3,
        max=1e6,
        description="lsq-kf: a new mode's initial covariance = this x its least-squares variance",
    )
    lsq_match_tolerance_hz: float = param(
        0.004,
        unit="Hz",
        min=1e-5,
        max=0.1,
        description="lsq-kf: a re-identified mode within this of an existing one keeps its state",
    )
    lsq_cluster_factor: float = param(
        1.5,
        unit="-",
        min=0.0,
        max=10.0,
        description="lsq-kf: a surviving mode within this x (1/window) of a new or vanished mode is "
        "re-initialised from the identification (0 = never)",
    )
    lsq_decimate_hz: float = param(
        5.0,
        unit="Hz",
        min=2.0,
        max=200.0,
        description="lsq-kf: identification thins the window to about this rate (bin means, real times)",
    )
    ar_order: int = param(
        48,
        unit="-",
        min=1,
        max=200,
        description="ar and lsq-kf's AR parts: autoregression order p (best of 12/24/48 measured)",
    )
    ar_dt_s: float = param(
        0.1, unit="s", min=0.005, max=1.0, description="ar: sample time of the resampled AR grid"
    )
    lsq_fallback: str = param(
        "ar-kf",
        unit="-",
        choices=("ar-kf", "ar"),
        description="lsq-kf: the forecast an axis switches to when its modes predict worse (online "
        "skill): ar-kf (the signal model in a Kalman filter) or ar (AR of the raw observations)",
    )
    ar_kf_order: int = param(
        64, unit="-", min=2, max=200, description="ar-kf: autoregression order p of the signal model"
    )
    ar_kf_forward_backward: bool = param(
        True,
        unit="-",
        description="ar-kf: fit the AR on the forward and the time-reversed equations together (twice "
        "the equations for a stationary deck, half the coefficients' variance); false = forward only",
    )
    ar_kf_dt_s: float = param(
        0.25,
        unit="s",
        min=0.02,
        max=1.0,
        description="ar-kf: grid step of the signal model (memory = order x step)",
    )
    skill_interval_s: float = param(
        0.1,
        unit="s",
        min=0.01,
        max=5.0,
        description="How often the estimator records its own 0.5 s and 1.0 s predictions for skill",
    )
    skill_window_s: float = param(
        20.0, unit="s", min=1.0, max=600.0, description="Online skill: RMS over checks in this recent window"
    )
    skill_match_s: float = param(
        0.05,
        unit="s",
        min=0.001,
        max=1.0,
        description="A prediction is checked against an observation within this of its target time",
    )
    min_skill_samples: int = param(
        30, unit="-", min=1, max=10000, description="Checks per horizon needed before confidence"
    )
    confident_skill_0p5_rad: float = param(
        0.04,
        unit="rad",
        min=0.0,
        max=1.0,
        description="Confident only if the online RMS error at 0.5 s (vs noisy observations) is below",
    )
    confident_skill_1p0_rad: float = param(
        0.06,
        unit="rad",
        min=0.0,
        max=1.0,
        description="Confident only if the online RMS error at 1.0 s (vs noisy observations) is below",
    )
    stale_after_s: float = param(
        1.0, unit="s", min=0.05, max=60.0, description="No observation for this long: not confident"
    )
