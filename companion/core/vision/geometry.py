"""Camera model and the chain of frames between world (NED), body (FRD), camera and pad.

Frames:

* world: PX4 local NED (:mod:`companion.core.frames`).
* body: FRD; ``R_ned_body = Rz(yaw) Ry(pitch) Rx(roll)``.
* camera: OpenCV (x right, y down in the image, z along the optical axis). Nominal mounting looks
  straight down with the image top towards the nose: x_cam = y_body, y_cam = -x_body,
  z_cam = z_body. ``CameraConfig.mount_rpy_rad`` is a further Z-Y-X rotation in body axes:
  ``R_body_cam = Rzyx(mount_rpy) @ R_BODY_CAM_NOMINAL``.
* pad: origin at the pad centre, x forward (bow), y starboard, z down into the deck; the deck's
  roll/pitch/yaw are the Z-Y-X angles of ``R_ned_pad``.

A rotation ``R_a_b`` takes vectors in frame b into frame a; ``t_a_b`` is b's origin in frame a.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from companion.config.sections.camera import CameraConfig
from companion.core.frames import Vec3, rotation_ned_from_body

__all__ = [
    "R_BODY_CAM_NOMINAL",
    "camera_matrix",
    "camera_pose_in_world",
    "distortion_coeffs",
    "pad_pose_in_camera",
    "pad_pose_in_world",
    "rotation_body_from_camera",
    "rpy_from_rotation",
]

FloatArray = npt.NDArray[np.float64]

# Columns: the camera's x, y, z axes in body FRD coordinates.
R_BODY_CAM_NOMINAL: FloatArray = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
R_BODY_CAM_NOMINAL.flags.writeable = False


def camera_matrix(cam: CameraConfig) -> FloatArray:
    """K (3, 3) in pixels: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]."""
    return np.array([[cam.fx_px, 0.0, cam.cx_px], [0.0, cam.fy_px, cam.cy_px], [0.0, 0.0, 1.0]])


def distortion_coeffs(cam: CameraConfig) -> FloatArray:
    """OpenCV plumb-bob coefficients (5,): k1, k2, p1, p2, k3."""
    return np.asarray(cam.distortion, dtype=np.float64)


def rotation_body_from_camera(cam: CameraConfig) -> FloatArray:
    """R_body_cam (3, 3) = Rzyx(mount_rpy_rad) @ R_BODY_CAM_NOMINAL."""
    r, p, y = cam.mount_rpy_rad
    return rotation_ned_from_body(r, p, y) @ R_BODY_CAM_NOMINAL


def rpy_from_rotation(r_a_b: FloatArray) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll, pitch, yaw) in rad of R_a_b = Rz(yaw) Ry(pitch) Rx(roll).

    The inverse of :func:`companion.core.frames.rotation_ned_from_body`; pitch in [-pi/2, pi/2].
    """
    pitch = math.asin(max(-1.0, min(1.0, -float(r_a_b[2, 0]))))
    roll = math.atan2(float(r_a_b[2, 1]), float(r_a_b[2, 2]))
    yaw = math.atan2(float(r_a_b[1, 0]), float(r_a_b[0, 0]))
    return roll, pitch, yaw


def camera_pose_in_world(
    uav_pos_ned_m: Vec3, uav_rpy_rad: Vec3, cam: CameraConfig
) -> tuple[FloatArray, FloatArray]:
    """(R_ned_cam (3, 3), camera optical centre in NED (3,), m) for a drone at the given pose."""
    r_ned_body = rotation_ned_from_body(*uav_rpy_rad)
    p_cam = np.asarray(uav_pos_ned_m, dtype=np.float64) + r_ned_body @ np.asarray(cam.mount_pos_body_frd_m)
    return r_ned_body @ rotation_body_from_camera(cam), p_cam


def pad_pose_in_camera(
    uav_pos_ned_m: Vec3,
    uav_rpy_rad: Vec3,
    pad_pos_ned_m: Vec3,
    pad_rpy_rad: Vec3,
    cam: CameraConfig,
) -> tuple[FloatArray, FloatArray]:
    """The true (R_cam_pad (3, 3), t_cam_pad_m (3,)) from the drone's and the pad's world poses.

    X_cam = R_cam_pad @ X_pad + t_cam_pad_m, the convention of ``cv2.solvePnP`` and of
    :class:`companion.core.records.PadPoseInCamera`. The SITL renders frames from this.
    """
    r_ned_cam, p_cam = camera_pose_in_world(uav_pos_ned_m, uav_rpy_rad, cam)
    r_ned_pad = rotation_ned_from_body(*pad_rpy_rad)
    r_cam_pad = r_ned_cam.T @ r_ned_pad
    t_cam_pad = r_ned_cam.T @ (np.asarray(pad_pos_ned_m, dtype=np.float64) - p_cam)
    return r_cam_pad, t_cam_pad


def pad_pose_in_world(
    r_cam_pad: FloatArray,
    t_cam_pad_m: FloatArray,
    uav_pos_ned_m: Vec3,
    uav_rpy_rad: Vec3,
    cam: CameraConfig,
) -> tuple[FloatArray, FloatArray]:
    """Inverse of :func:`pad_pose_in_camera`: (pad origin in NED (3,), m; R_ned_pad (3, 3))."""
    r_ned_cam, p_cam = camera_pose_in_world(uav_pos_ned_m, uav_rpy_rad, cam)
    return p_cam + r_ned_cam @ np.asarray(t_cam_pad_m, dtype=np.float64), r_ned_cam @ r_cam_pad
