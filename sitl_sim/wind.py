"""Wind: a mean wind, Dryden-like turbulence and discrete 1-cosine gusts, in the NED world frame.

Turbulence follows the MIL-F-8785C low-altitude Dryden model's intensities and scale lengths
(h in feet inside the formulas): sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2. Each component is a first-order Gauss-Markov process
(the Dryden longitudinal shaping filter's form) with time constant L / V, discretised exactly:
x' = a x + sigma sqrt(1 - a^2) n, a = exp(-dt V / L), so its stationary std is sigma for any dt.
The turbulence components are along the mean wind (u), across it (v) and vertical (w).
"""

from __future__ import annotations

import math

import numpy as np

from companion.config.sections.sim import SimConfig
from companion.core.frames import Vec3

__all__ = ["WindField", "dryden_intensities"]

_FT_PER_M = 3.28084
_NORMALS_BATCH = 4096


def dryden_intensities(mean_m_s: float, alt_m: float) -> tuple[float, float, float, float, float]:
    """(sigma_u, sigma_w [m/s], L_u, L_w [m], h_used [m]) of MIL-F-8785C low-altitude turbulence.

    ``mean_m_s`` stands for W20, the wind at 20 ft; the altitude is clamped to [3, 300] m.
    """
    h_m = min(max(alt_m, 3.0), 300.0)
    h_ft = h_m * _FT_PER_M
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * mean_m_s
    sigma_u = sigma_w / base**0.4
    l_u_m = (h_ft / base**1.2) / _FT_PER_M
    l_w_m = h_m
    return sigma_u, sigma_w, l_u_m, l_w_m, h_m


class WindField:
    """Stateful wind generator: ``step(t_s, dt_s, alt_m)`` advances it, ``wind_ned_m_s`` is the value.

    Seeded by ``seed``; the same seed and the same calls give the same wind.
    """

    def __init__(self, cfg: SimConfig, *, seed: int) -> None:
        self._cfg = cfg
        self._rng = np.random.default_rng(seed)
        self._normals = self._rng.standard_normal((_NORMALS_BATCH, 3))
        self._k = 0
        self._turb_uvw = [0.0, 0.0, 0.0]
        blow_to = cfg.wind_from_rad + math.pi
        self._dir_n, self._dir_e = math.cos(blow_to), math.sin(blow_to)
        self._mean = cfg.wind_mean_m_s
        self._gust_start_s = math.inf
        self._gust_amp_m_s = 0.0
        self._next_gust_s = self._draw_gust_gap()
        # initialise turbulence from its stationary distribution at a nominal 10 m
        su, sw, *_ = dryden_intensities(self._mean, 10.0)
        s = cfg.turbulence_scale
        n = self._normals[0]
        self._turb_uvw = [s * su * float(n[0]), s * su * float(n[1]), s * sw * float(n[2])]
        self._k = 1
        self._coef_key: tuple[float, int] | None = None
        self._coef = (0.0, 0.0, 0.0, 0.0)
        self.wind_ned_m_s: Vec3 = self._compose(0.0)

    def _draw_gust_gap(self) -> float:
        rate = self._cfg.gust_rate_hz
        if rate <= 0.0 or self._mean <= 0.0:
            return math.inf
        return float(self._rng.exponential(1.0 / rate))

    def _gust_m_s(self, t_s: float) -> float:
        dur = self._cfg.gust_duration_s
        age = t_s - self._gust_start_s
        if 0.0 <= age <= dur:
            return 0.5 * self._gust_amp_m_s * (1.0 - math.cos(2.0 * math.pi * age / dur))
        return 0.0

    def _compose(self, t_s: float) -> Vec3:
        u = self._mean + self._turb_uvw[0] + self._gust_m_s(t_s)
        v = self._turb_uvw[1]
        return (
            u * self._dir_n - v * self._dir_e,
            u * self._dir_e + v * self._dir_n,
            self._turb_uvw[2],
        )

    def _coefficients(self, dt_s: float, alt_m: float) -> tuple[float, float, float, float]:
        """(a_u, k_u, a_w, k_w) of the exact discretisation, cached per (dt, 0.25 m altitude band)."""
        key = (dt_s, round(alt_m * 4.0))
        if key == self._coef_key:
            return self._coef
        su, sw, lu, lw, _ = dryden_intensities(self._mean, alt_m)
        speed = max(self._mean, 1.0)
        scale = self._cfg.turbulence_scale
        a_u = math.exp(-dt_s * speed / lu)
        a_w = math.exp(-dt_s * speed / lw)
        self._coef = (
            a_u,
            scale * su * math.sqrt(1.0 - a_u * a_u),
            a_w,
            scale * sw * math.sqrt(1.0 - a_w * a_w),
        )
        self._coef_key = key
        return self._coef

    def step(self, t_s: float, dt_s: float, alt_m: float) -> Vec3:
        """Advance to ``t_s`` (the end of a step of ``dt_s``) at height ``alt_m`` above the sea."""
        if self._k >= _NORMALS_BATCH:
            self._normals = self._rng.standard_normal((_NORMALS_BATCH, 3))
            self._k = 0
        n = self._normals[self._k]
        self._k += 1
        scale = self._cfg.turbulence_scale
        if scale > 0.0 and self._mean > 0.0:
            su, sw, lu, lw, _ = dryden_intensities(self._mean, alt_m)
            speed = max(self._mean, 1.0)
            for i, (sigma, length) in enumerate(((su, lu), (su, lu), (sw, lw))):
                a = math.exp(-dt_s * speed / length)
                self._turb_uvw[i] = a * self._turb_uvw[i] + scale * sigma * math.sqrt(1.0 - a * a) * float(
                    n[i]
                )
        if t_s >= self._next_gust_s:
            self._gust_start_s = t_s
            self._gust_amp_m_s = float(self._rng.uniform(0.3, 1.0)) * self._cfg.gust_max_fraction * self._mean
            self._next_gust_s = t_s + self._cfg.gust_duration_s + self._draw_gust_gap()
        self.wind_ned_m_s = self._compose(t_s)
        return self.wind_ned_m_s
