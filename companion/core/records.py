"""Immutable records passed between the pipeline's stages.

Units and frames are in the field names. The world frame is PX4's local NED (see
:mod:`companion.core.frames`). Records refuse non-finite values at construction, so a NaN cannot
travel from a measurement to the autopilot: the stage that would have produced one must decide
what to do instead (reject the sample, hold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.frames import Vec3

__all__ = [
    "DeckObservation",
    "DeckPrediction",
    "PadPoseInCamera",
    "RecordError",
    "UavState",
    "VelocitySetpoint",
]

FloatArray = npt.NDArray[np.float64]


class RecordError(ValueError):
    """A record was built with a non-finite or malformed value."""


def _check_finite(record: object, names: tuple[str, ...]) -> None:
    """Raise :class:`RecordError` naming the first non-finite field of ``names`` (scalars or tuples).

    Records call it only when the sum of their fields is not finite: a sum of floats is finite only
    if every term is (NaN and infinities propagate), so one ``math.isfinite`` of the sum checks all
    fields at construction, and this scan runs to name the culprit (or finds none when the sum of
    finite fields merely overflowed).
    """
    for name in names:
        value = getattr(record, name)
        values = value if isinstance(value, tuple) else (value,)
        if not all(math.isfinite(v) for v in values):
            raise RecordError(f"{type(record).__name__}.{name} must be finite, got {value!r}")


_DECK_OBSERVATION_FIELDS = (
    "t_s",
    "pos_ned_m",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "tilt_noise_rad",
    "pos_noise_m",
)
_PAD_POSE_FIELDS = ("t_s", "t_cam_pad_m", "rvec_cam_pad", "reproj_err_px")
_UAV_STATE_FIELDS = (
    "t_s",
    "pos_ned_m",
    "vel_ned_m_s",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "yaw_rate_rad_s",
    "acc_ned_m_s2",
)
_SETPOINT_FIELDS = ("t_s", "vel_ned_m_s", "yaw_rate_rad_s")


@dataclass(frozen=True, kw_only=True, slots=True)
class DeckObservation:
    """One measurement of the deck (landing-pad) pose in the world frame, at the frame's capture time.

    ``roll_rad``/``pitch_rad``/``yaw_rad`` are the pad's Z-Y-X Euler angles relative to NED.
    ``tilt_noise_rad`` and ``pos_noise_m`` are 1-sigma noise estimates of the angles and the position.
    """

    t_s: float
    pos_ned_m: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    tilt_noise_rad: float
    pos_noise_m: float

    def __post_init__(self) -> None:
        total = self.t_s + sum(self.pos_ned_m) + self.roll_rad + self.pitch_rad + self.yaw_rad
        if not math.isfinite(total + self.tilt_noise_rad + self.pos_noise_m):
            _check_finite(self, _DECK_OBSERVATION_FIELDS)
        if self.tilt_noise_rad < 0.0 or self.pos_noise_m < 0.0:
            raise RecordError(
                f"noise figures must be >= 0, got tilt {self.tilt_noise_rad!r} rad, "
                f"pos {self.pos_noise_m!r} m"
            )


@dataclass(frozen=True, kw_only=True, slots=True)
class PadPoseInCamera:
    """The landing pad's pose in the camera frame (OpenCV: x right, y down, z optical axis).

    ``t_cam_pad_m`` is the pad origin in the camera frame; ``rvec_cam_pad`` the Rodrigues vector of
    R_cam_pad (pad axes into camera axes), as ``cv2.solvePnP`` returns them. ``t_s`` is the frame's
    capture time. ``n_tags`` tags contributed; ``reproj_err_px`` is the RMS reprojection error.
    """

    t_s: float
    t_cam_pad_m: Vec3
    rvec_cam_pad: Vec3
    n_tags: int
    reproj_err_px: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.t_s + sum(self.t_cam_pad_m) + sum(self.rvec_cam_pad) + self.reproj_err_px):
            _check_finite(self, _PAD_POSE_FIELDS)
        if self.n_tags < 1:
            raise RecordError(f"PadPoseInCamera needs at least one tag, got n_tags={self.n_tags}")


@dataclass(frozen=True, kw_only=True, slots=True)
class UavState:
    """The drone's state in the world frame (NED), as the autopilot reports it at ``t_s``."""

    t_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    yaw_rate_rad_s: float = 0.0
    acc_ned_m_s2: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        total = self.t_s + sum(self.pos_ned_m) + sum(self.vel_ned_m_s) + sum(self.acc_ned_m_s2)
        if not math.isfinite(total + self.roll_rad + self.pitch_rad + self.yaw_rad + self.yaw_rate_rad_s):
            _check_finite(self, _UAV_STATE_FIELDS)


@dataclass(frozen=True, kw_only=True, slots=True)
class VelocitySetpoint:
    """What the companion asks of the autopilot: world-frame (NED) velocity and heading rate.

    Sent as SET_POSITION_TARGET_LOCAL_NED, MAV_FRAME_LOCAL_NED, type_mask 1479.
    ``hold`` marks a safe fallback (zero velocity, zero yaw rate) rather than a controller output.
    """

    t_s: float
    vel_ned_m_s: Vec3
    yaw_rate_rad_s: float
    hold: bool = False

    def __post_init__(self) -> None:
        if not math.isfinite(self.t_s + sum(self.vel_ned_m_s) + self.yaw_rate_rad_s):
            _check_finite(self, _SETPOINT_FIELDS)

    @classmethod
    def hold_at(cls, t_s: float) -> VelocitySetpoint:
        """The safe fallback: stay where you are, do not turn."""
        return cls(t_s=t_s, vel_ned_m_s=(0.0, 0.0, 0.0), yaw_rate_rad_s=0.0, hold=True)


@dataclass(frozen=True, kw_only=True)
class DeckPrediction:
    """Predicted deck motion on a uniform grid ``t0_s + k * dt_s``, k = 0 .. n-1.

    Arrays have shape (n,) and are made read-only. ``z_ned_m`` is the pad's down coordinate
    (heave; negative is up). ``*_std_*``: the estimator's 1-sigma uncertainty of each sample, when
    it has one (None otherwise: the prediction is taken as exact).
    """

    t0_s: float
    dt_s: float
    roll_rad: FloatArray
    pitch_rad: FloatArray
    z_ned_m: FloatArray
    roll_std_rad: FloatArray | None = None
    pitch_std_rad: FloatArray | None = None
    z_std_m: FloatArray | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.t0_s) and math.isfinite(self.dt_s) and self.dt_s > 0.0):
            raise RecordError(
                f"DeckPrediction needs finite t0_s and dt_s > 0, got {self.t0_s!r}, {self.dt_s!r}"
            )
        arrays = {}
        names = ("roll_rad", "pitch_rad", "z_ned_m", "roll_std_rad", "pitch_std_rad", "z_std_m")
        for name in names:
            if getattr(self, name) is None:
                continue
            arr = np.array(getattr(self, name), dtype=np.float64)
            if arr.ndim != 1 or arr.size == 0:
                raise RecordError(
                    f"DeckPrediction.{name} must be a non-empty 1-D array, got shape {arr.shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise RecordError(f"DeckPrediction.{name} contains non-finite values")
            arr.flags.writeable = False
            arrays[name] = arr
        sizes = {a.size for a in arrays.values()}
        if len(sizes) != 1:
            raise RecordError(f"DeckPrediction arrays differ in length: {sorted(sizes)}")
        for name, arr in arrays.items():
            object.__setattr__(self, name, arr)

    @property
    def n(self) -> int:
        """Number of samples on the grid."""
        return int(self.roll_rad.size)

    @property
    def t_end_s(self) -> float:
        """Time of the last sample."""
        return self.t0_s + (self.n - 1) * self.dt_s

    @property
    def has_std(self) -> bool:
        """True when every axis carries its standard deviation."""
        return self.roll_std_rad is not None and self.pitch_std_rad is not None and self.z_std_m is not None

    def std_at(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """Roll, pitch and z standard deviations interpolated at ``t_s``; None without them."""
        if self.roll_std_rad is None or self.pitch_std_rad is None or self.z_std_m is None:
            return None
        grid = self.times_s()
        return (
            np.asarray(np.interp(t_s, grid, self.roll_std_rad), dtype=np.float64),
            np.asarray(np.interp(t_s, grid, self.pitch_std_rad), dtype=np.float64),
            np.asarray(np.interp(t_s, grid, self.z_std_m), dtype=np.float64),
        )

    def times_s(self) -> FloatArray:
        """The grid times, shape (n,)."""
        return self.t0_s + self.dt_s * np.arange(self.n, dtype=np.float64)

    def sample(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Roll, pitch and z linearly interpolated at ``t_s`` (held at the ends), each shaped like t_s."""
        grid = self.times_s()
        return (
            np.asarray(np.interp(t_s, grid, self.roll_rad), dtype=np.float64),
            np.asarray(np.interp(t_s, grid, self.pitch_rad), dtype=np.float64),
            np.asarray(np.interp(t_s, grid, self.z_ned_m), dtype=np.float64),
        )
