"""Records of the deck-motion estimator: windows, identified modes, readiness and health."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from companion.core.waves.ar_kf import ArKfModel

__all__ = [
    "AXES",
    "AxisModes",
    "IdentifiedModes",
    "NotReady",
    "ObservationWindow",
    "RejectCounts",
    "WaveHealth",
]

FloatArray = npt.NDArray[np.float64]

#: Axis order everywhere in this package: roll (rad), pitch (rad), heave z_ned (m).
AXES: tuple[str, str, str] = ("roll_rad", "pitch_rad", "z_ned_m")


def _frozen(values: npt.ArrayLike, ndim: int = 1) -> FloatArray:
    arr = np.array(values, dtype=np.float64)
    if arr.ndim != ndim:
        raise ValueError(f"expected a {ndim}-D array, got shape {arr.shape}")
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, kw_only=True)
class ObservationWindow:
    """A copy of recent observations for an identification (safe to hand to another thread).

    ``t_s`` has shape (n,), strictly increasing; ``values`` has shape (3, n) in :data:`AXES` order.
    ``prior`` is the previous identification (a warm start), if any.
    """

    t_s: FloatArray
    values: FloatArray
    noise: tuple[float, float, float]
    prior: IdentifiedModes | None = None

    def __post_init__(self) -> None:
        t = _frozen(self.t_s)
        v = _frozen(self.values, 2)
        if v.shape != (3, t.size):
            raise ValueError(f"window values must have shape (3, {t.size}), got {v.shape}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "values", v)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample (0 when fewer than two)."""
        return float(self.t_s[-1] - self.t_s[0]) if self.n >= 2 else 0.0


@dataclass(frozen=True, kw_only=True)
class AxisModes:
    """Modes of one axis: ``offset + sum_i A_i sin(2 pi f_i (t - t_ref) + Phi_i)`` (eq. 1), shapes (m,).

    ``var_amplitude`` is the least-squares variance of each mode's sin/cos coefficients (units^2),
    used to initialise a new mode's covariance; zeros when the method does not estimate it.
    """

    freq_hz: FloatArray
    amplitude: FloatArray
    phase_rad: FloatArray
    offset: float = 0.0
    var_amplitude: FloatArray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        f = _frozen(self.freq_hz)
        a = _frozen(self.amplitude)
        p = _frozen(self.phase_rad)
        var = _frozen(self.var_amplitude) if np.size(self.var_amplitude) else np.zeros(f.size)
        if not (f.size == a.size == p.size == var.size):
            raise ValueError(f"AxisModes arrays differ in length: {f.size}, {a.size}, {p.size}, {var.size}")
        for name, arr in (("freq_hz", f), ("amplitude", a), ("phase_rad", p), ("var_amplitude", var)):
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def n(self) -> int:
        """Number of modes."""
        return int(self.freq_hz.size)

    @classmethod
    def empty(cls) -> AxisModes:
        """No modes."""
        return cls(freq_hz=np.zeros(0), amplitude=np.zeros(0), phase_rad=np.zeros(0))


@dataclass(frozen=True, kw_only=True)
class IdentifiedModes:
    """The output of one identification (pure, possibly computed in another thread).

    ``axes`` in :data:`AXES` order, phases referenced to ``t_ref_s`` (the window's last sample).
    ``fft_accuracy_hz`` is the paper's FFT accuracy figure: the frequency resolution 1/window.
    ``ar_coeffs`` (shape (3, p)) and ``ar_mean`` (3,): the AR model of the observations (``ar``) or
    of the modes' residual (``lsq-kf``); ``raw_ar_*``: ``lsq-kf``'s fallback AR of the observations;
    ``signal_model``: the ``ar-kf`` model of the signal (``ar-kf``, and ``lsq-kf``'s fallback when
    ``[waves.lsq-kf] fallback`` is ``ar-kf``).
    """

    method: str
    t_ref_s: float
    window_s: float
    fft_accuracy_hz: float
    axes: tuple[AxisModes, AxisModes, AxisModes]
    residual_rms: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ar_coeffs: FloatArray | None = None
    ar_mean: FloatArray | None = None
    raw_ar_coeffs: FloatArray | None = None
    raw_ar_mean: FloatArray | None = None
    signal_model: ArKfModel | None = None


@dataclass(frozen=True, kw_only=True)
class NotReady:
    """``predict`` could not produce a prediction yet; ``reason`` says why (no fake numbers)."""

    t_s: float
    reason: str


@dataclass(frozen=True, kw_only=True)
class RejectCounts:
    """Observations refused by ``observe``, by cause."""

    out_of_order: int = 0
    duplicate: int = 0
    non_finite: int = 0
    out_of_range: int = 0

    @property
    def total(self) -> int:
        """All rejected observations."""
        return self.out_of_order + self.duplicate + self.non_finite + self.out_of_range


@dataclass(frozen=True, kw_only=True)
class WaveHealth:
    """How good the estimator says it is at ``t_s``; the mission gates landing on ``confident``.

    ``skill_0p5_rad``/``skill_1p0_rad``: RMS error (roll and pitch pooled) of the estimator's own
    predictions made 0.5 s / 1.0 s before an observation, against that observation, over the last
    ``waves.skill_window_s``; ``inf`` when there are no checks yet. ``fft_accuracy_hz``: the paper's
    FFT accuracy (frequency resolution of the last identification window; ``inf`` before one).
    """

    t_s: float
    method: str
    ready: bool
    confident: bool
    reason: str
    skill_0p5_rad: float
    skill_1p0_rad: float
    n_skill_0p5: int
    n_skill_1p0: int
    fft_accuracy_hz: float
    n_modes: tuple[int, int, int]
    last_obs_age_s: float
    n_observations: int
    n_identifications: int
    rejected: RejectCounts
