"""Truth-side deck motion: roll, pitch and heave of the landing deck as functions of time.

Every generated scenario is a sum of sinusoidal components per axis (paper eq. 1 is the model the
companion assumes; ``irregular``, ``rough`` and ``swell`` break it on purpose with hundreds of
components drawn from a continuous spectrum). Scenarios are seeded and reproducible: the same
``(scenario, seed)`` gives the same motion on every machine.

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
``rough``
    Sea state 6 (:mod:`sitl_sim.spectra`): a directional JONSWAP sea (Hs 5-6 m, Tp 6-8 s,
    gamma 1-3.3, i.e. Pierson-Moskowitz to JONSWAP, cos-2s spreading with s 2-6), 1040 components,
    met by an 8-12 m boat at 1-4 m/s in bow-quartering seas (25-60 deg off head seas): encounter
    frequencies, roll/pitch/heave through the closed-form RAOs (roll resonance 5-8 s, pitch 4-6 s),
    the pad 0.3 L aft. A continuous spectrum, as rough as ``harsh``.
``swell``
    Two wave systems from different directions: a swell (Hs 3-4.5 m, Tp 10-13 s, gamma 5-7,
    narrow spreading) and a wind sea (Hs 3-4.5 m, Tp 5-6.5 s), through the same boat model: an
    encounter spectrum with two peaks (plain in heave, 37-58 % of it below 0.11 Hz; in roll and
    pitch, which follow the wave slope, the swell is the smaller peak).
``trace:FILE``
    A recorded deck (:mod:`sitl_sim.trace`): a CSV or a pose topic of an MCAP / ROS bag, resampled
    smoothly; see :func:`make_deck_motion`.

Tilt statistics (30 seeds x 600 s each, sampled every 0.2 s; tilt = arccos(cos roll cos pitch);
``tests/sitl_sim/test_seas.py`` checks ``harsh`` and ``rough``):

============  ========  =========  =========  =======  ========  ========  ===================
scenario      roll std  pitch std  heave std  <= 5 deg  <= 10 deg  <= 15 deg  <= 10 deg per seed
============  ========  =========  =========  =======  ========  ========  ===================
calm          0.029     0.017      0.04 m     100 %    100 %     100 %     100 %
paper-gazebo  0.278     0.200      0.12 m     6.0 %    21.1 %    41.4 %    13-27 %
harsh         0.283     0.283      0.40 m     3.8 %    14.6 %    30.8 %    11-18 %
irregular     0.094     0.050      0.50 m     55.5 %   90.7 %    98.7 %    78-99 %
rough         0.273     0.235      1.40 m     6.5 %    22.8 %    43.2 %    14-47 %
swell         0.185     0.169      1.32 m     13.7 %   42.4 %    67.5 %    19-73 %
============  ========  =========  =========  =======  ========  ========  ===================

Heave is ``z_ned_m`` (down positive), the deck's vertical displacement about ``z_mean_ned_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from companion.core.touchdown import deck_tilt_rad
from sitl_sim.spectra import BoatResponse, WaveSystem, deck_components, jonswap_spectrum, wave_components
from sitl_sim.trace import TraceDeck, TraceError, load_trace

__all__ = [
    "SCENARIOS",
    "TRACE_PREFIX",
    "AnyDeck",
    "DeckMotion",
    "SeaError",
    "SineModes",
    "make_deck_motion",
]

FloatArray = npt.NDArray[np.float64]

SCENARIOS: tuple[str, ...] = ("calm", "paper-gazebo", "harsh", "irregular", "rough", "swell")

TRACE_PREFIX = "trace:"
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
        return deck_tilt_rad(roll, pitch)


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


def _boat(rng: np.random.Generator, heading_rad: float) -> BoatResponse:
    """A small patrol or work boat (10-16 m) at 1-4 m/s; the pad aft of the centre of motion."""
    length = float(rng.uniform(8.0, 12.0))
    return BoatResponse(
        length_m=length,
        beam_m=length * float(rng.uniform(0.3, 0.36)),
        draught_m=float(rng.uniform(0.6, 1.0)),
        speed_m_s=float(rng.uniform(1.0, 4.0)),
        heading_rad=heading_rad,
        roll_period_s=float(rng.uniform(ROUGH_ROLL_PERIOD_S[0], ROUGH_ROLL_PERIOD_S[1])),
        roll_damping=float(rng.uniform(0.05, 0.1)),
        pitch_period_s=float(rng.uniform(4.0, 6.0)),
        pitch_damping=float(rng.uniform(0.08, 0.15)),
        heave_period_s=float(rng.uniform(3.0, 4.5)),
        heave_damping=float(rng.uniform(0.3, 0.5)),
        pad_x_m=-0.3 * length,
    )


def _spectral_deck(
    scenario: str, seed: int, systems: tuple[WaveSystem, ...], boat: BoatResponse, rng: np.random.Generator
) -> DeckMotion:
    sea = wave_components(systems, rng)
    freq_hz, amp, phase = deck_components(sea, boat)
    return DeckMotion(
        scenario=scenario,
        seed=seed,
        roll=SineModes(freq_hz=freq_hz, amplitude=amp[0], phase_rad=phase[0]),
        pitch=SineModes(freq_hz=freq_hz, amplitude=amp[1], phase_rad=phase[1]),
        # The RAO's heave is up-positive; NED z is down-positive: a half-period shift.
        heave=SineModes(freq_hz=freq_hz, amplitude=amp[2], phase_rad=np.mod(phase[2] + math.pi, _TWO_PI)),
    )


def _quartering(rng: np.random.Generator) -> float:
    """A course in bow-quartering seas (25-60 deg off head seas, either side): the course that
    excites roll and pitch together and raises the encounter frequency, the hard case for a landing."""
    off = float(rng.uniform(math.radians(25.0), math.radians(60.0)))
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    return side * (math.pi - off)


ROUGH_HS_M = (5.0, 6.0)
ROUGH_TP_S = (6.0, 8.0)
ROUGH_ROLL_PERIOD_S = (5.0, 8.0)


def _rough(seed: int) -> DeckMotion:
    rng = _rng("rough", seed)
    wind_sea = WaveSystem(
        hs_m=float(rng.uniform(*ROUGH_HS_M)),
        tp_s=float(rng.uniform(*ROUGH_TP_S)),
        gamma=float(rng.uniform(1.0, 3.3)),
        spreading_s=float(rng.uniform(2.0, 6.0)),
        direction_rad=0.0,
    )
    heading = _quartering(rng)
    return _spectral_deck("rough", seed, (wind_sea,), _boat(rng, heading), rng)


def _swell(seed: int) -> DeckMotion:
    rng = _rng("swell", seed)
    swell = WaveSystem(
        hs_m=float(rng.uniform(3.0, 4.5)),
        tp_s=float(rng.uniform(10.0, 13.0)),
        gamma=float(rng.uniform(5.0, 7.0)),
        spreading_s=float(rng.uniform(15.0, 30.0)),
        direction_rad=float(rng.uniform(-math.pi, math.pi)),
    )
    wind_sea = WaveSystem(
        hs_m=float(rng.uniform(3.0, 4.5)),
        tp_s=float(rng.uniform(5.0, 6.5)),
        gamma=float(rng.uniform(1.0, 3.3)),
        spreading_s=float(rng.uniform(2.0, 6.0)),
        direction_rad=0.0,
    )
    heading = _quartering(rng)
    return _spectral_deck("swell", seed, (swell, wind_sea), _boat(rng, heading), rng)


AnyDeck = DeckMotion | TraceDeck


def make_deck_motion(scenario: str, seed: int) -> AnyDeck:
    """The seeded deck motion of ``scenario``: one of :data:`SCENARIOS`, or ``trace:FILE`` (or
    ``trace:FILE@/topic``) for a recorded deck (:func:`sitl_sim.trace.load_trace`; the seed is
    only recorded).

    Raises :class:`SeaError` for an unknown scenario name or a recording that cannot be played.
    """
    if scenario.startswith(TRACE_PREFIX):
        try:
            return load_trace(scenario[len(TRACE_PREFIX) :], seed=int(seed))
        except TraceError as err:
            raise SeaError(str(err)) from err
    builders = {
        "calm": _calm,
        "paper-gazebo": _paper_gazebo,
        "harsh": _harsh,
        "irregular": _irregular,
        "rough": _rough,
        "swell": _swell,
    }
    builder = builders.get(scenario)
    if builder is None:
        raise SeaError(f"unknown sea scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    return builder(int(seed))
