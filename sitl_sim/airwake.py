"""Ship air-wake over the pad: the flow behind a superstructure (hangar or wheelhouse) forward of it.

What the model keeps from the published ship air-wake literature (the Simple Frigate Shape studies:
wind-tunnel and CFD work such as Polsky, "A computational study of unsteady ship airwake", AIAA
2002-1022, and Forrest & Owen, "An investigation of ship airwakes using Detached-Eddy Simulation",
Computers & Fluids 39, 2010): with the wind over the bow the flow separates at the superstructure's aft
roof edge; a shear layer leaves that edge, spreads and comes down to the deck of the order of a
superstructure height aft; below it sits a recirculation region of much slower (partly reversed) air,
with the flow rising along the superstructure's aft face and a downdraft where the shear layer
reattaches; the shear layer is where the turbulence is strongest. The wake follows the relative wind: it
weakens as the wind swings off the bow (nothing of it reaches a pad upwind of the superstructure) and is
carried sideways with the wind's cross component.

The model (parametric, smooth, every coefficient in ``[sim]``, none fitted to a particular ship),
in ship axes with x aft of the superstructure's aft face, y to starboard, z up from the deck, H the
superstructure height above the deck, L_r = ``airwake_reattach_heights`` x H, U the mean wind,
s = max(0, cos beta) for the wind beta off the bow:

* shear-layer height z_s(x) = H (1 - x / L_r) down to the deck at L_r, thickness d(x) = 0.1 H + 0.15 x;
* below it (weight b = (1 - tanh((z - z_s) / d)) / 2) and within the superstructure's width (its
  centre carried y_c = x tan(beta) sideways), the along-wind speed loses D U s b (D =
  ``airwake_deficit``) up to L_r, decaying over one L_r beyond;
* a vertical flow: an updraft of ``airwake_updraft`` U s near the aft face (Gaussian in x of width
  0.3 L_r) and a downdraft of ``airwake_downdraft`` U s about the reattachment (width 0.5 L_r), up to
  half a height above the shear layer;
* turbulence in the shear layer: a first-order Gauss-Markov process of std ``airwake_turbulence``
  U s sech^2((z - z_s) / d) per axis, correlation time H / U.

It adds to :class:`sitl_sim.wind.WindField`'s free-stream wind at the drone's position; with
``airwake`` off nothing is computed and no random number is drawn.

Default parameters (``[sim] airwake_*``; ``configs/airwake.toml`` switches the wake on): a wheelhouse
H = 2.5 m high and 6 m wide whose aft face is 4 m forward of the pad (a small patrol vessel's),
reattachment at 1.5 H (so the pad sits just aft of it, in the downdraft, with the shear layer at deck
level), deficit D = 0.6, updraft 0.10, downdraft 0.15 and shear-layer turbulence 0.15 of the wind.
The magnitudes are set by judgement to the orders those studies describe (slow, partly reversed
air under the shear layer; vertical flow and turbulence of the order of a tenth or two of the
free stream); they are not fitted to any measured ship, so figures flown with the wake show how the
controller copes with a burble of this shape, not how it would fare behind a particular hull.
"""

from __future__ import annotations

import math

import numpy as np

from companion.config.sections.sim import SimConfig
from companion.core.frames import Vec3

__all__ = ["AirWake"]

_BATCH = 1024


class AirWake:
    """The superstructure's wake: :meth:`step` gives the wind it adds at a point (NED, m/s)."""

    def __init__(self, cfg: SimConfig, *, seed: int) -> None:
        self._cfg = cfg
        self._rng = np.random.default_rng([seed, 0xA1E])
        self._normals: list[list[float]] = []
        self._k = _BATCH
        self._turb = [0.0, 0.0, 0.0]

    def _draw(self) -> list[float]:
        if self._k >= _BATCH:
            self._normals = self._rng.standard_normal((_BATCH, 3)).tolist()
            self._k = 0
        self._k += 1
        return self._normals[self._k - 1]

    def mean_field(
        self, pos_ned_m: Vec3, pad_ned_m: Vec3, boat_yaw_rad: float, wind_ned_m_s: Vec3
    ) -> tuple[Vec3, float]:
        """(the wake's mean wind added at ``pos_ned_m`` (NED, m/s), the shear-layer turbulence std
        there, m/s) for the mean wind ``wind_ned_m_s`` and the pad centre and boat heading given."""
        c = self._cfg
        un, ue = wind_ned_m_s[0], wind_ned_m_s[1]
        speed = math.hypot(un, ue)
        if speed < 1e-6:
            return (0.0, 0.0, 0.0), 0.0
        ch, sh = math.cos(boat_yaw_rad), math.sin(boat_yaw_rad)
        # the wind comes from -(un, ue); beta = its bearing off the bow
        from_fwd = -(un * ch + ue * sh) / speed
        from_stbd = -(-un * sh + ue * ch) / speed
        s = max(0.0, from_fwd)
        if s <= 0.0:
            return (0.0, 0.0, 0.0), 0.0
        h = c.airwake_height_m
        l_r = c.airwake_reattach_heights * h
        dn, de = pos_ned_m[0] - pad_ned_m[0], pos_ned_m[1] - pad_ned_m[1]
        fwd = dn * ch + de * sh
        x = c.airwake_distance_m - fwd  # aft of the superstructure's face
        if x <= 0.0:
            return (0.0, 0.0, 0.0), 0.0
        y = -dn * sh + de * ch
        z = pad_ned_m[2] - pos_ned_m[2]  # height above the deck
        y_c = -x * from_stbd / s  # carried downwind: a wind from starboard moves it to port
        half_w = 0.5 * c.airwake_width_m
        lateral = 0.5 * (1.0 - math.tanh((abs(y - y_c) - half_w) / (0.2 * half_w)))
        z_s = h * max(0.0, 1.0 - x / l_r)
        thick = 0.1 * h + 0.15 * x
        q = (z - z_s) / thick
        below = 0.5 * (1.0 - math.tanh(q))
        decay = 1.0 if x <= l_r else math.exp(-(x - l_r) / l_r)
        deficit = c.airwake_deficit * s * below * decay * lateral
        up = c.airwake_updraft * math.exp(-((x / (0.3 * l_r)) ** 2))
        down = c.airwake_downdraft * math.exp(-(((x - l_r) / (0.5 * l_r)) ** 2))
        vertical = 0.5 * (1.0 - math.tanh((z - z_s - 0.5 * h) / thick))
        w_down = speed * s * lateral * vertical * (down - up)
        sech = 1.0 / math.cosh(max(-20.0, min(20.0, q)))
        sigma = c.airwake_turbulence * speed * s * sech * sech * lateral
        return (-deficit * un, -deficit * ue, w_down), sigma

    def step(
        self, dt_s: float, pos_ned_m: Vec3, pad_ned_m: Vec3, boat_yaw_rad: float, wind_ned_m_s: Vec3
    ) -> Vec3:
        """Advance the shear-layer turbulence by ``dt_s`` and return the wake's wind at ``pos_ned_m``."""
        (mn, me, md), sigma = self.mean_field(pos_ned_m, pad_ned_m, boat_yaw_rad, wind_ned_m_s)
        speed = max(math.hypot(wind_ned_m_s[0], wind_ned_m_s[1]), 1.0)
        a = math.exp(-dt_s * speed / self._cfg.airwake_height_m)
        k = math.sqrt(1.0 - a * a)
        n = self._draw()
        t = self._turb
        for i in range(3):  # unit-variance processes, scaled by the local intensity
            t[i] = a * t[i] + k * n[i]
        return (mn + sigma * t[0], me + sigma * t[1], md + sigma * t[2])
