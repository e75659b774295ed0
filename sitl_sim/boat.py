"""The boat: station keeping with a slow drift, the deck's 6-DOF motion from a sea scenario.

The pad centre's world position is the station-keeping point plus a slow horizontal drift plus the
scenario's heave; its attitude is the scenario's roll and pitch (Z-Y-X Euler angles relative to NED)
at the heading ``boat_yaw_rad`` plus a slow wander. Drift and wander are each a sum of three seeded
sinusoids with periods between ``boat_drift_tau_s`` and 4x that, scaled to the configured standard
deviation: smooth, with an exact velocity (a random walk would give the pad a jittery velocity that
the contact model would read as sliding), and a function of time only, so ``pose(t)`` is exact at any t.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from companion.config.sections.sim import SimConfig
from companion.core.frames import Vec3

__all__ = ["Boat", "DeckMotionLike", "PadPose"]


class DeckMotionLike(Protocol):
    """What the boat needs of a deck-motion scenario (``sitl_sim.seas.DeckMotion`` is one)."""

    def sample(
        self, t_s: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...


@dataclass(frozen=True, kw_only=True, slots=True)
class PadPose:
    """The landing pad's true world pose and velocity at ``t_s`` (pad frame: x bow, y starboard, z down)."""

    t_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float

    @property
    def tilt_rad(self) -> float:
        """Angle between the pad normal and the vertical."""
        c = math.cos(self.roll_rad) * math.cos(self.pitch_rad)
        return math.acos(max(-1.0, min(1.0, c)))


class Boat:
    """The boat: ``pose(t_s)`` is the pad at any ``t_s`` >= 0.

    The deck motion is evaluated in blocks on a ``GRID_S`` grid (one vectorised call per block) and
    interpolated linearly: the error is A w^2 GRID_S^2 / 8, below 1e-5 rad for the scenarios' 0.5 rad,
    0.35 Hz worst case, and a pose costs microseconds instead of a numpy call per physics step.
    """

    GRID_S = 0.005
    _BLOCK = 2048

    def __init__(self, cfg: SimConfig, deck: DeckMotionLike, *, seed: int) -> None:
        self._cfg = cfg
        self.deck = deck
        rng = np.random.default_rng([seed, 0xB0A7])
        lo, hi = 1.0 / (4.0 * cfg.boat_drift_tau_s), 1.0 / cfg.boat_drift_tau_s
        amp = math.sqrt(2.0 / 3.0)  # three unit-variance-sharing sinusoids: total std 1
        self._drift: list[list[tuple[float, float, float]]] = []
        for std in (cfg.boat_drift_std_m, cfg.boat_drift_std_m, cfg.boat_yaw_drift_std_rad):
            w = 2.0 * math.pi * rng.uniform(lo, hi, 3)
            ph = rng.uniform(0.0, 2.0 * math.pi, 3)
            self._drift.append([(std * amp, float(wi), float(p)) for wi, p in zip(w, ph, strict=True)])
        self._block_i0 = -1
        self._roll: list[float] = []
        self._pitch: list[float] = []
        self._z: list[float] = []
        self._block_z_min = 0.0
        self._block_slope_max = 0.0

    def _drift_at(self, axis: int, t_s: float) -> tuple[float, float]:
        x = v = 0.0
        for a, w, p in self._drift[axis]:
            x += a * math.sin(w * t_s + p)
            v += a * w * math.cos(w * t_s + p)
        return x, v

    def _load_block(self, i: int) -> None:
        i0 = (i // (self._BLOCK - 1)) * (self._BLOCK - 1)
        t = (i0 + np.arange(self._BLOCK, dtype=np.float64)) * self.GRID_S
        roll, pitch, z = self.deck.sample(t)
        self._roll = [float(v) for v in roll]
        self._pitch = [float(v) for v in pitch]
        self._z = [float(v) for v in z]
        self._block_i0 = i0
        self._block_z_min = float(np.min(z))
        self._block_slope_max = float(np.max(np.hypot(np.tan(roll), np.tan(pitch))))

    def deck_at(self, t_s: float) -> tuple[float, float, float, float]:
        """(roll_rad, pitch_rad, z_ned_m, z_rate_ned_m_s) of the scenario at ``t_s`` >= 0 (interpolated)."""
        x = max(t_s, 0.0) / self.GRID_S
        i = int(x)
        j = i - self._block_i0
        if self._block_i0 < 0 or j < 0 or j >= self._BLOCK - 1:
            self._load_block(i)
            j = i - self._block_i0
        f = x - i
        r, p, z = self._roll, self._pitch, self._z
        dz = z[j + 1] - z[j]
        return (
            r[j] + f * (r[j + 1] - r[j]),
            p[j] + f * (p[j + 1] - p[j]),
            z[j] + f * dz,
            dz / self.GRID_S,
        )

    def deck_top_bound_ned_m(self, t_s: float, radius_m: float) -> float:
        """A lower bound of the deck's z (NED, so its highest point) within ``radius_m`` of the pad
        centre's station-keeping point, valid over the grid block around ``t_s``."""
        self.deck_at(t_s)  # makes sure the block around t_s is loaded
        return self._cfg.boat_pos_ned_m[2] + self._block_z_min - radius_m * self._block_slope_max

    def pose(self, t_s: float) -> PadPose:
        """The pad pose at ``t_s``."""
        c = self._cfg
        roll, pitch, z, vd = self.deck_at(t_s)
        dn, vn = self._drift_at(0, t_s)
        de, ve = self._drift_at(1, t_s)
        dyaw, _ = self._drift_at(2, t_s)
        base = c.boat_pos_ned_m
        return PadPose(
            t_s=t_s,
            pos_ned_m=(base[0] + dn, base[1] + de, base[2] + z),
            vel_ned_m_s=(vn, ve, vd),
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=c.boat_yaw_rad + dyaw,
        )
