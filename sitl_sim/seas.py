"""Truth-side deck motion: roll, pitch and heave of the landing deck as functions of time.

Every scenario is a sum of sinusoidal components per axis (paper eq. 1 is the model the companion
assumes; ``irregular`` breaks it on purpose with hundreds of components drawn from a continuous
spectrum). Scenarios are seeded and reproducible: the same ``(scenario, seed)`` gives the same
motion on every machine.

Scenarios
---------
``calm``
    One or two small modes per axis (a few degrees), seed sets phases and jitters frequencies.
``paper-gazebo``
    The authors' Gazebo wave generator modes (DESIGN.md): roll (0.1, 0.18), (0.13, 0.02),
    (0.011, 0.06), (0.05, 0.20), (0.03, 0.28); pitch (0.1, 0.18), (0.15, 0.03), (0.08, 0.08),
    (0.03, 0.20) in (Hz, rad). The seed sets the phases; a modest heave (0.15 m and 0.08 m) is added.
``harsh``
    4-5 modes per axis with periods 3-12 s and random phases, plus (with probability 0.35) a long
    swell of period 15-25 s. Amplitudes have one dominant mode and are scaled so that each axis has
    a standard deviation of ~0.30 rad with its amplitude sum clipped to [0.5, 0.8] rad. Calibration
    (measured over seeds 0..49, see ``tests/sitl_sim/test_seas.py``): the deck is within 10 deg of
    level ~15 % of the time and within 20 deg ~half the time.
``irregular``
    A JONSWAP wave spectrum (significant wave height 2.5-3.5 m, peak period 8-10 s, gamma 3.3)
    sampled with 240 components at random frequencies, filtered through a second-order roll, pitch
    and heave response of a small boat at a random heading. No finite set of a few sinusoids
    describes it.

Heave is ``z_ned_m`` (down positive), the deck's vertical displacement about ``z_mean_ned_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

__all__ = [
    "SCENARIOS",
    "DeckMotion",
    "SeaError",
    "SineModes",
    "make_deck_motion",
]

FloatArray = npt.NDArray[np.float64]

SCENARIOS: tuple[str, ...] = ("calm", "paper-gazebo", "harsh", "irregular")

_GRAVITY_M_S2 = 9.81
_TWO_PI = 2.0 * math.pi

# The authors' Gazebo generator (Hz, rad), DESIGN.md "Scenarios with published numbers".
PAPER_ROLL_MODES: tuple[tuple[float, float], ...] = (
    (0.1, 0.18),
    (0.13, 0.02),
    (0.011, 0.06),
    (0.05, 0.20),
    (0.03, 0.28),
)
PAPER_PITCH_MODES: tuple[tuple[float, float], ...] = (
    (0.1, 0.18),
    (0.15, 0.03),
    (0.08, 0.08),
    (0.03, 0.20),
)
PAPER_HEAVE_MODES_M: tuple[tuple[float, float], ...] = ((0.1, 0.15), (0.05, 0.08))


class SeaError(ValueError):
    """An unknown scenario or malformed sea-state parameter."""


def _readonly(values: npt.ArrayLike) -> FloatArray:
    arr = np.array(values, dtype=np.float64).reshape(-1)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, kw_only=True)
class SineModes:
    """A sum of sinusoids ``sum_i A_i sin(2 pi f_i t + phi_i)`` (paper eq. 1), arrays of shape (n,)."""

    freq_hz: FloatArray
    amplitude: FloatArray
    phase_rad: FloatArray

    def __post_init__(self) -> None:
        arrays = [_readonly(getattr(self, n)) for n in ("freq_hz", "amplitude", "phase_rad")]
        if len({a.size for a in arrays}) != 1:
            raise SeaError(f"SineModes arrays differ in length: {[a.size for a in arrays]}")
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise SeaError("SineModes contain non-finite values")
        if np.any(arrays[0] < 0.0) or np.any(arrays[1] < 0.0):
            raise SeaError("SineModes need non-negative frequencies and amplitudes")
        for name, arr in zip(("freq_hz", "amplitude", "phase_rad"), arrays, strict=True):
            object.__setattr__(self, name, arr)

    @classmethod
    def from_pairs(cls, pairs: tuple[tuple[float, float], ...], phase_rad: FloatArray) -> SineModes:
        """Modes from ``(freq_hz, amplitude)`` pairs and one phase per pair."""
        freq = np.array([p[0] for p in pairs], dtype=np.float64)
        amp = np.array([p[1] for p in pairs], dtype=np.float64)
        return cls(freq_hz=freq, amplitude=amp, phase_rad=np.asarray(phase_rad, dtype=np.float64))

    @property
    def n(self) -> int:
        """Number of components."""
        return int(self.freq_hz.size)

    def evaluate(self, t_s: FloatArray) -> FloatArray:
        """Value at ``t_s`` (any shape); vectorised over components, chunked to bound memory."""
        t = np.asarray(t_s, dtype=np.float64)
        flat = t.reshape(-1)
        out = np.zeros(flat.size, dtype=np.float64)
        if self.n == 0:
            return out.reshape(t.shape)
        omega = _TWO_PI * self.freq_hz
        chunk = max(1, 2_000_000 // self.n)
        for start in range(0, flat.size, chunk):
            seg = flat[start : start + chunk]
            out[start : start + chunk] = self.amplitude @ np.sin(
                np.outer(omega, seg) + self.phase_rad[:, None]
            )
        return out.reshape(t.shape)

    def derivative(self, t_s: FloatArray) -> FloatArray:
        """Time derivative at ``t_s`` (units per second)."""
        t = np.asarray(t_s, dtype=np.float64)
        flat = t.reshape(-1)
        if self.n == 0:
            return np.zeros(t.shape, dtype=np.float64)
        omega = _TWO_PI * self.freq_hz
        vals = (self.amplitude * omega) @ np.cos(np.outer(omega, flat) + self.phase_rad[:, None])
        return np.asarray(vals, dtype=np.float64).reshape(t.shape)


def _empty_modes() -> SineModes:
    return SineModes(freq_hz=np.zeros(0), amplitude=np.zeros(0), phase_rad=np.zeros(0))


@dataclass(frozen=True, kw_only=True)
class DeckMotion:
    """Truth deck motion of one seeded scenario: roll, pitch (rad) and heave z (NED, m, down positive).

    Roll and pitch are the deck's Z-Y-X Euler angles relative to NED (yaw is constant).
    """

    scenario: str
    seed: int
    roll: SineModes = field(default_factory=_empty_modes)
    pitch: SineModes = field(default_factory=_empty_modes)
    heave: SineModes = field(default_factory=_empty_modes)
    z_mean_ned_m: float = 0.0

    def sample(self, t_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(roll_rad, pitch_rad, z_ned_m)`` at ``t_s``, each shaped like ``t_s``."""
        t = np.asarray(t_s, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise SeaError("DeckMotion.sample needs finite times")
        return (
            self.roll.evaluate(t),
            self.pitch.evaluate(t),
            self.z_mean_ned_m + self.heave.evaluate(t),
        )

    def rates(self, t_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(roll_rate_rad_s, pitch_rate_rad_s, z_rate_ned_m_s)`` at ``t_s``, shaped like ``t_s``."""
        t = np.asarray(t_s, dtype=np.float64)
        return self.roll.derivative(t), self.pitch.derivative(t), self.heave.derivative(t)

    def tilt_rad(self, t_s: npt.ArrayLike) -> FloatArray:
        """Angle between the deck normal and the vertical, ``arccos(cos(roll) cos(pitch))``."""
        roll, pitch, _ = self.sample(t_s)
        return tilt_from_roll_pitch(roll, pitch)


def tilt_from_roll_pitch(roll_rad: FloatArray, pitch_rad: FloatArray) -> FloatArray:
    """Deck tilt ``arccos(cos(roll) cos(pitch))`` (Z-Y-X Euler), clipped for round-off."""
    c = np.clip(np.cos(roll_rad) * np.cos(pitch_rad), -1.0, 1.0)
    return np.asarray(np.arccos(c), dtype=np.float64)


def _rng(scenario: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, SCENARIOS.index(scenario)])


def _calm(seed: int) -> DeckMotion:
    rng = _rng("calm", seed)

    def axis(base: tuple[tuple[float, float], ...]) -> SineModes:
        freq = np.array([b[0] for b in base]) * rng.uniform(0.9, 1.1, len(base))
        amp = np.array([b[1] for b in base]) * rng.uniform(0.8, 1.2, len(base))
        return SineModes(freq_hz=freq, amplitude=amp, phase_rad=rng.uniform(0, _TWO_PI, len(base)))

    return DeckMotion(
        scenario="calm",
        seed=seed,
        roll=axis(((0.12, 0.04), (0.07, 0.015))),
        pitch=axis(((0.09, 0.025),)),
        heave=axis(((0.1, 0.05),)),
    )


def _paper_gazebo(seed: int) -> DeckMotion:
    rng = _rng("paper-gazebo", seed)
    return DeckMotion(
        scenario="paper-gazebo",
        seed=seed,
        roll=SineModes.from_pairs(PAPER_ROLL_MODES, rng.uniform(0, _TWO_PI, len(PAPER_ROLL_MODES))),
        pitch=SineModes.from_pairs(PAPER_PITCH_MODES, rng.uniform(0, _TWO_PI, len(PAPER_PITCH_MODES))),
        heave=SineModes.from_pairs(PAPER_HEAVE_MODES_M, rng.uniform(0, _TWO_PI, len(PAPER_HEAVE_MODES_M))),
    )


HARSH_AXIS_STD_RAD = 0.285
HARSH_AMPLITUDE_SUM_RAD = (0.5, 0.8)
HARSH_MIN_SEPARATION_HZ = 0.006


def _harsh_freqs(rng: np.random.Generator, n: int) -> FloatArray:
    """``n`` frequencies with periods in 3-12 s, at least HARSH_MIN_SEPARATION_HZ apart."""
    lo, hi = 1.0 / 12.0, 1.0 / 3.0
    freqs: list[float] = []
    while len(freqs) < n:
        f = float(rng.uniform(lo, hi))
        if all(abs(f - g) >= HARSH_MIN_SEPARATION_HZ for g in freqs):
            freqs.append(f)
    return np.array(freqs)


def _harsh_axis(rng: np.random.Generator) -> SineModes:
    n = int(rng.integers(4, 6))
    freq = _harsh_freqs(rng, n)
    # One dominant mode, the rest decaying: shape then scale to the target standard deviation.
    shape = np.sort(rng.uniform(0.15, 1.0, n))[::-1]
    shape[0] = 1.0
    scale = HARSH_AXIS_STD_RAD * math.sqrt(2.0) / float(np.sqrt(np.sum(shape**2)))
    amp = shape * scale
    lo, hi = HARSH_AMPLITUDE_SUM_RAD
    amp *= float(np.clip(amp.sum(), lo, hi)) / float(amp.sum())
    if rng.uniform() < 0.35:  # occasional long swell
        freq = np.append(freq, rng.uniform(1.0 / 25.0, 1.0 / 15.0))
        amp = np.append(amp, rng.uniform(0.03, 0.08))
    return SineModes(freq_hz=freq, amplitude=amp, phase_rad=rng.uniform(0, _TWO_PI, freq.size))


def _harsh(seed: int) -> DeckMotion:
    rng = _rng("harsh", seed)
    roll = _harsh_axis(rng)
    pitch = _harsh_axis(rng)
    n_heave = 3
    heave = SineModes(
        freq_hz=_harsh_freqs(rng, n_heave),
        amplitude=rng.uniform(0.15, 0.5, n_heave),
        phase_rad=rng.uniform(0, _TWO_PI, n_heave),
    )
    return DeckMotion(scenario="harsh", seed=seed, roll=roll, pitch=pitch, heave=heave)


def jonswap_spectrum(omega_rad_s: FloatArray, hs_m: float, tp_s: float, gamma: float = 3.3) -> FloatArray:
    """JONSWAP wave-elevation spectrum S(omega) in m^2 s/rad (DNV-RP-C205 form).

    ``S = A_g * 5/16 Hs^2 wp^4 w^-5 exp(-5/4 (w/wp)^-4) gamma^exp(-(w-wp)^2 / (2 s^2 wp^2))``,
    with ``s = 0.07`` below the peak, ``0.09`` above and ``A_g = 1 - 0.287 ln(gamma)``.
    """
    w = np.asarray(omega_rad_s, dtype=np.float64)
    wp = _TWO_PI / tp_s
    sigma = np.where(w <= wp, 0.07, 0.09)
    pm = 5.0 / 16.0 * hs_m**2 * wp**4 * w**-5.0 * np.exp(-1.25 * (w / wp) ** -4.0)
    peak = gamma ** np.exp(-((w - wp) ** 2) / (2.0 * sigma**2 * wp**2))
    return np.asarray((1.0 - 0.287 * math.log(gamma)) * pm * peak, dtype=np.float64)


def _second_order(omega: FloatArray, omega_n: float, zeta: float) -> npt.NDArray[np.complex128]:
    r = omega / omega_n
    return np.asarray(1.0 / (1.0 - r**2 + 2j * zeta * r), dtype=np.complex128)


IRREGULAR_COMPONENTS = 240


def _irregular(seed: int) -> DeckMotion:
    rng = _rng("irregular", seed)
    hs_m = float(rng.uniform(2.5, 3.5))
    tp_s = float(rng.uniform(8.0, 10.0))
    heading_rad = float(rng.uniform(math.radians(30.0), math.radians(60.0)))
    # Random frequencies (not a regular grid: the record never repeats), equal-energy bins.
    w = np.sort(rng.uniform(0.3, 2.5, IRREGULAR_COMPONENTS))
    edges = np.concatenate(([0.3], 0.5 * (w[1:] + w[:-1]), [2.5]))
    dw = np.diff(edges)
    eta_amp_m = np.sqrt(2.0 * jonswap_spectrum(w, hs_m, tp_s) * dw)
    slope = eta_amp_m * w**2 / _GRAVITY_M_S2  # wave slope amplitude k*a, deep water
    # Small-boat responses: roll resonance at 7 s, pitch at 5 s, heave at 4 s (lightly damped roll).
    h_roll = _second_order(w, _TWO_PI / 7.0, 0.12) * math.sin(heading_rad)
    h_pitch = _second_order(w, _TWO_PI / 5.0, 0.35) * math.cos(heading_rad) * 0.8
    h_heave = _second_order(w, _TWO_PI / 4.0, 0.5) * 0.6
    phase = rng.uniform(0, _TWO_PI, w.size)
    freq_hz = w / _TWO_PI

    def axis(gain: npt.NDArray[np.complex128], base: FloatArray) -> SineModes:
        return SineModes(freq_hz=freq_hz, amplitude=np.abs(gain) * base, phase_rad=phase + np.angle(gain))

    return DeckMotion(
        scenario="irregular",
        seed=seed,
        roll=axis(h_roll, slope),
        pitch=axis(h_pitch, slope),
        # Heave is up-positive in wave elevation; NED z is down-positive.
        heave=axis(-h_heave, eta_amp_m),
    )


def make_deck_motion(scenario: str, seed: int) -> DeckMotion:
    """The seeded deck motion of ``scenario`` (one of :data:`SCENARIOS`).

    Raises :class:`SeaError` for an unknown scenario name.
    """
    builders = {
        "calm": _calm,
        "paper-gazebo": _paper_gazebo,
        "harsh": _harsh,
        "irregular": _irregular,
    }
    builder = builders.get(scenario)
    if builder is None:
        raise SeaError(f"unknown sea scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    return builder(int(seed))
