"""Observation models of the deck: what the companion's estimator receives.

``vision``: the AprilTag pose stream, nominal 30 Hz with capture-time jitter (Gaussian, 3 ms,
clipped to +-10 ms), ~5 % dropped frames, tag-angle noise uniform +-0.02 rad (the authors' Gazebo
noise) and Gaussian heave noise of 0.02 m. ``imu``: a deck-mounted IMU-like stream, 100 Hz, 0.5 ms
jitter, no drops, Gaussian angle noise 0.002 rad and heave noise 0.005 m.

Timestamps are the true capture times (the jitter is in *when* frames are taken, not in their
stamps), so the estimator sees uneven but correct sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.records import DeckObservation
from sitl_sim.seas import AnyDeck, SeaError

__all__ = [
    "OBSERVATION_MODELS",
    "ObservationModel",
    "ObservationStream",
    "make_observation_model",
    "observe",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class ObservationModel:
    """Sampling and noise of one deck-pose sensor."""

    name: str
    rate_hz: float
    jitter_s: float
    jitter_clip_s: float
    drop_fraction: float
    angle_noise_rad: float  # half-width for "uniform", sigma for "gauss"
    angle_noise_kind: str  # "uniform" | "gauss"
    heave_noise_m: float  # sigma

    @property
    def angle_sigma_rad(self) -> float:
        """1-sigma of the angle noise."""
        if self.angle_noise_kind == "uniform":
            return self.angle_noise_rad / math.sqrt(3.0)
        return self.angle_noise_rad


OBSERVATION_MODELS: dict[str, ObservationModel] = {
    "vision": ObservationModel(
        name="vision",
        rate_hz=30.0,
        jitter_s=0.003,
        jitter_clip_s=0.010,
        drop_fraction=0.05,
        angle_noise_rad=0.02,
        angle_noise_kind="uniform",
        heave_noise_m=0.02,
    ),
    "imu": ObservationModel(
        name="imu",
        rate_hz=100.0,
        jitter_s=0.0005,
        jitter_clip_s=0.002,
        drop_fraction=0.0,
        angle_noise_rad=0.002,
        angle_noise_kind="gauss",
        heave_noise_m=0.005,
    ),
}


def make_observation_model(name: str) -> ObservationModel:
    """The named observation model ("vision" or "imu"); :class:`SeaError` for anything else."""
    model = OBSERVATION_MODELS.get(name)
    if model is None:
        raise SeaError(f"unknown observation model {name!r}; choose one of {', '.join(OBSERVATION_MODELS)}")
    return model


@dataclass(frozen=True, kw_only=True)
class ObservationStream:
    """Observed samples as arrays of shape (n,), strictly increasing ``t_s``, plus the truth."""

    t_s: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    z_ned_m: FloatArray
    tilt_noise_rad: float
    pos_noise_m: float

    def records(self) -> tuple[DeckObservation, ...]:
        """The stream as :class:`DeckObservation` records (pad at the NED origin horizontally)."""
        return tuple(
            DeckObservation(
                t_s=float(t),
                pos_ned_m=(0.0, 0.0, float(z)),
                roll_rad=float(r),
                pitch_rad=float(p),
                yaw_rad=0.0,
                tilt_noise_rad=self.tilt_noise_rad,
                pos_noise_m=self.pos_noise_m,
            )
            for t, r, p, z in zip(self.t_s, self.roll_rad, self.pitch_rad, self.z_ned_m, strict=True)
        )


def observe(
    motion: AnyDeck,
    model: ObservationModel,
    *,
    t_start_s: float,
    duration_s: float,
    seed: int,
) -> ObservationStream:
    """Sample ``motion`` through ``model`` over ``[t_start_s, t_start_s + duration_s)``, seeded."""
    if not (math.isfinite(t_start_s) and math.isfinite(duration_s) and duration_s > 0.0):
        raise SeaError(f"observe needs finite t_start_s and duration_s > 0, got {t_start_s}, {duration_s}")
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, int(model.rate_hz), 7919])
    n = int(duration_s * model.rate_hz)
    nominal = t_start_s + np.arange(n, dtype=np.float64) / model.rate_hz
    jitter = np.clip(rng.normal(0.0, model.jitter_s, n), -model.jitter_clip_s, model.jitter_clip_s)
    keep = rng.uniform(size=n) >= model.drop_fraction
    t = (nominal + jitter)[keep]
    roll, pitch, z = motion.sample(t)
    if model.angle_noise_kind == "uniform":
        noise = rng.uniform(-model.angle_noise_rad, model.angle_noise_rad, (2, t.size))
    else:
        noise = rng.normal(0.0, model.angle_noise_rad, (2, t.size))
    return ObservationStream(
        t_s=t,
        roll_rad=roll + noise[0],
        pitch_rad=pitch + noise[1],
        z_ned_m=z + rng.normal(0.0, model.heave_noise_m, t.size),
        tilt_noise_rad=model.angle_sigma_rad,
        pos_noise_m=model.heave_noise_m,
    )
