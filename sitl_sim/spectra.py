"""Ocean wave spectra, the boat's encounter frequency and simple response amplitude operators.

What the ``rough`` and ``swell`` scenarios of :mod:`sitl_sim.seas` are built from. A sea is a
directional wave-elevation spectrum ``S(omega) D(theta)`` discretised into components
``a_i = sqrt(2 S(omega_i) D(theta_i) d_omega d_theta)`` at random (stratified) frequencies, so the
record never repeats. Each component is met by the boat, which sails at ``speed_m_s`` with the wave
direction at the relative angle ``mu`` (0 = following seas, pi = head seas), at the encounter
frequency ``omega_e = omega - k U cos(mu)`` with the deep-water wave number ``k = omega^2 / g``.

Response amplitude operators (a strip-free, closed-form model of a box-shaped hull in the spirit of
Jensen, Mansour & Olsen, "Estimation of ship motions using closed-form expressions", Ocean
Engineering 31 (2004) 61-85, and the 1-DOF mass-spring-damper responses of Fossen, "Handbook of
Marine Craft Hydrodynamics and Motion Control", Wiley 2011, ch. 4), per metre of wave amplitude:

* heave ``kappa sinc(k L |cos mu| / 2) sinc(k B |sin mu| / 2) H(omega_e; omega_z, zeta_z)`` [m/m]
* pitch ``kappa k |cos mu| G(k L |cos mu| / 2) H(omega_e; omega_theta, zeta_theta)`` [rad/m]
* roll ``kappa k |sin mu| sinc(k B |sin mu| / 2) H(omega_e; omega_phi, zeta_phi)`` [rad/m]

with the Smith correction ``kappa = exp(-k T)`` (draught ``T``), ``sinc(x) = sin x / x`` (the
wave averaged over the hull's length or beam), ``G(x) = 3 (sin x - x cos x) / x^3`` (the slope
averaged over the length with the lever arm), and the second-order response
``H = 1 / (1 - r^2 + 2 i zeta r)``, ``r = omega_e / omega_n``. Roll and pitch follow the wave slope
(a quarter period ahead of the elevation); heave at the pad adds the pitch and roll lever arms
``z_pad = z - x_pad theta + y_pad phi``. The model ignores coupling, radiation memory and
nonlinear roll damping: it is a generator of deck motion with the right spectral shape (continuous,
peaked at the encounter peak, shaped by resonances), not a seakeeping code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "BoatResponse",
    "SeaComponents",
    "WaveSystem",
    "cos2s_spreading",
    "deck_components",
    "jonswap_spectrum",
    "wave_components",
]

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

GRAVITY_M_S2 = 9.81
_TWO_PI = 2.0 * math.pi


def jonswap_spectrum(omega_rad_s: FloatArray, hs_m: float, tp_s: float, gamma: float = 3.3) -> FloatArray:
    """JONSWAP wave-elevation spectrum S(omega) in m^2 s/rad (DNV-RP-C205 form; gamma = 1 is
    Pierson-Moskowitz).

    ``S = A_g * 5/16 Hs^2 wp^4 w^-5 exp(-5/4 (w/wp)^-4) gamma^exp(-(w-wp)^2 / (2 s^2 wp^2))``,
    with ``s = 0.07`` below the peak, ``0.09`` above and ``A_g = 1 - 0.287 ln(gamma)``.
    """
    w = np.asarray(omega_rad_s, dtype=np.float64)
    wp = _TWO_PI / tp_s
    sigma = np.where(w <= wp, 0.07, 0.09)
    pm = 5.0 / 16.0 * hs_m**2 * wp**4 * w**-5.0 * np.exp(-1.25 * (w / wp) ** -4.0)
    peak = gamma ** np.exp(-((w - wp) ** 2) / (2.0 * sigma**2 * wp**2))
    return np.asarray((1.0 - 0.287 * math.log(gamma)) * pm * peak, dtype=np.float64)


def cos2s_spreading(theta_rad: FloatArray, s: float) -> FloatArray:
    """Directional spreading ``D(theta) = C cos^(2s)(theta / 2)`` about the mean direction, 1/rad,
    normalised over (-pi, pi] (Longuet-Higgins' cos-2s form)."""
    th = np.asarray(theta_rad, dtype=np.float64)
    c = math.gamma(s + 1.0) / (2.0 * math.sqrt(math.pi) * math.gamma(s + 0.5))
    return np.asarray(c * np.cos(0.5 * th) ** (2.0 * s), dtype=np.float64)


@dataclass(frozen=True, kw_only=True)
class WaveSystem:
    """One wave system: significant height, peak period, peak enhancement, spreading, direction."""

    hs_m: float
    tp_s: float
    gamma: float
    spreading_s: float
    direction_rad: float  # the mean direction the waves travel to, in the boat's frame of reference


@dataclass(frozen=True, kw_only=True)
class SeaComponents:
    """Discretised wave components: frequency (rad/s), travel direction (rad), amplitude (m), phase."""

    omega_rad_s: FloatArray
    direction_rad: FloatArray
    amplitude_m: FloatArray
    phase_rad: FloatArray


def wave_components(
    systems: tuple[WaveSystem, ...],
    rng: np.random.Generator,
    *,
    n_freq: int = 80,
    n_dir: int = 13,
) -> SeaComponents:
    """Components of the sum of ``systems``: per system ``n_freq`` stratified random frequencies in
    [0.5, 3] x its peak frequency times ``n_dir`` directions over +-pi/2 about its mean direction."""
    omegas: list[FloatArray] = []
    dirs: list[FloatArray] = []
    amps: list[FloatArray] = []
    for sys_ in systems:
        wp = _TWO_PI / sys_.tp_s
        edges = np.linspace(0.5 * wp, 3.0 * wp, n_freq + 1)
        d_edges = np.linspace(-0.5 * math.pi, 0.5 * math.pi, n_dir + 1)
        dth = float(d_edges[1] - d_edges[0])
        th = 0.5 * (d_edges[1:] + d_edges[:-1])
        spread = cos2s_spreading(th, sys_.spreading_s)
        spread = spread / float(np.sum(spread) * dth)  # the truncated circle keeps all the energy
        for k in range(n_dir):
            w = edges[:-1] + rng.uniform(0.0, 1.0, n_freq) * np.diff(edges)
            s = jonswap_spectrum(w, sys_.hs_m, sys_.tp_s, sys_.gamma)
            omegas.append(w)
            dirs.append(np.full(n_freq, sys_.direction_rad + th[k]))
            amps.append(np.sqrt(2.0 * s * np.diff(edges) * spread[k] * dth))
    omega = np.concatenate(omegas)
    return SeaComponents(
        omega_rad_s=omega,
        direction_rad=np.concatenate(dirs),
        amplitude_m=np.concatenate(amps),
        phase_rad=rng.uniform(0.0, _TWO_PI, omega.size),
    )


@dataclass(frozen=True, kw_only=True)
class BoatResponse:
    """The hull and its course: the RAO model's parameters (see the module docstring)."""

    length_m: float
    beam_m: float
    draught_m: float
    speed_m_s: float
    heading_rad: float  # the boat's course in the frame the wave directions are given in
    roll_period_s: float
    roll_damping: float
    pitch_period_s: float
    pitch_damping: float
    heave_period_s: float
    heave_damping: float
    pad_x_m: float  # pad position from the centre of motion, forward (+) / aft (-)
    pad_y_m: float = 0.0


def _sinc(x: FloatArray) -> FloatArray:
    return np.asarray(np.sinc(x / math.pi), dtype=np.float64)


def _length_lever(x: FloatArray) -> FloatArray:
    """``3 (sin x - x cos x) / x^3``, 1 at x = 0 (series below 1e-3)."""
    xs = np.where(np.abs(x) < 1e-3, 1.0, x)
    g = 3.0 * (np.sin(xs) - xs * np.cos(xs)) / xs**3
    return np.asarray(np.where(np.abs(x) < 1e-3, 1.0 - x**2 / 10.0, g), dtype=np.float64)


def _second_order(omega: FloatArray, period_s: float, zeta: float) -> ComplexArray:
    r = omega * period_s / _TWO_PI
    return np.asarray(1.0 / (1.0 - r**2 + 2j * zeta * r), dtype=np.complex128)


def deck_components(
    sea: SeaComponents, boat: BoatResponse
) -> tuple[FloatArray, tuple[FloatArray, FloatArray, FloatArray], tuple[FloatArray, FloatArray, FloatArray]]:
    """Encounter frequencies (Hz, >= 0) and, for roll (rad), pitch (rad) and heave (z up, m), the
    amplitudes and phases of each component: ``x(t) = sum_i A_i sin(2 pi f_i t + phi_i)``."""
    w = sea.omega_rad_s
    k = w**2 / GRAVITY_M_S2
    mu = sea.direction_rad - boat.heading_rad  # 0 = following seas
    cmu, smu = np.abs(np.cos(mu)), np.abs(np.sin(mu))
    w_e = w - k * boat.speed_m_s * np.cos(mu)
    # A negative encounter frequency is the same component run backwards: sin(-x + p) = sin(x - p + pi).
    sign = np.where(w_e < 0.0, -1.0, 1.0)
    we = np.abs(w_e)
    kappa = np.exp(-k * boat.draught_m)
    a = sea.amplitude_m
    heave_h = (
        kappa
        * _sinc(0.5 * k * boat.length_m * cmu)
        * _sinc(0.5 * k * boat.beam_m * smu)
        * _second_order(we, boat.heave_period_s, boat.heave_damping)
    )
    # Slope along the course: the sign of cos(mu) decides whether the bow rises before the stern.
    pitch_h = (
        kappa
        * k
        * np.cos(mu)
        * _length_lever(0.5 * k * boat.length_m * cmu)
        * _second_order(we, boat.pitch_period_s, boat.pitch_damping)
    )
    roll_h = (
        kappa
        * k
        * np.sin(mu)
        * _sinc(0.5 * k * boat.beam_m * smu)
        * _second_order(we, boat.roll_period_s, boat.roll_damping)
    )
    # Elevation a sin(w_e t + p); slopes a quarter period ahead: a k cos(...) = a k sin(... + pi/2).
    base = sea.phase_rad

    def to_sines(h: ComplexArray, lead: float) -> tuple[FloatArray, FloatArray]:
        ph = base + lead + np.angle(h)
        ph = np.where(sign < 0.0, -ph + math.pi, ph)
        return np.asarray(a * np.abs(h), dtype=np.float64), np.asarray(np.mod(ph, _TWO_PI), dtype=np.float64)

    roll = to_sines(roll_h.astype(np.complex128), 0.5 * math.pi)
    pitch = to_sines(pitch_h.astype(np.complex128), 0.5 * math.pi)
    # Heave at the pad: the hull's heave minus x_pad * pitch (bow-up pitch lowers an aft pad) plus
    # y_pad * roll, summed as complex phasors per component.
    hz = to_sines(heave_h.astype(np.complex128), 0.0)
    phasor = (
        hz[0] * np.exp(1j * hz[1]) - boat.pad_x_m * pitch[0] * np.exp(1j * pitch[1])
    ) + boat.pad_y_m * roll[0] * np.exp(1j * roll[1])
    heave = (np.asarray(np.abs(phasor), dtype=np.float64), np.asarray(np.mod(np.angle(phasor), _TWO_PI)))
    return we / _TWO_PI, (roll[0], pitch[0], heave[0]), (roll[1], pitch[1], heave[1])
