"""Frame conventions and the named boundaries between frames.

The one world frame is PX4's local NED: x north, y east, z down, metres; heading (yaw) is the
rotation about down, positive clockwise seen from above, radians. Body frame is FRD. Euler angles
are Z-Y-X (yaw, pitch, roll). ROS logs use ENU/FLU; convert only at the log boundary, here.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = [
    "Vec3",
    "enu_from_ned",
    "ned_from_enu",
    "rotation_ned_from_body",
    "wrap_angle_rad",
]

Vec3 = tuple[float, float, float]


def ned_from_enu(v_enu: Vec3) -> Vec3:
    """ENU (east, north, up) -> NED (north, east, down)."""
    return (v_enu[1], v_enu[0], -v_enu[2])


def enu_from_ned(v_ned: Vec3) -> Vec3:
    """NED (north, east, down) -> ENU (east, north, up)."""
    return (v_ned[1], v_ned[0], -v_ned[2])


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def rotation_ned_from_body(roll_rad: float, pitch_rad: float, yaw_rad: float) -> npt.NDArray[np.float64]:
    """R (3, 3) taking FRD body vectors into NED: R = Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
