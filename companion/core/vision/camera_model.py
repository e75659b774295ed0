"""Camera intrinsics from the config or from an OpenCV/ROS ``camera_info`` YAML text.

Both YAML dialects are accepted: OpenCV's calibration output (``%YAML:1.0``, ``!!opencv-matrix``)
and ROS ``sensor_msgs/CameraInfo`` files (``camera_matrix: {rows, cols, data}``,
``distortion_coefficients``, ``image_width``, ``image_height``). Parsing is pure (text in);
reading the file is the shell's job (:mod:`companion.io.camera`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from companion.config.sections.camera import CameraConfig
from companion.core.vision.errors import CalibrationError

__all__ = ["Intrinsics", "apply_camera_info", "intrinsics_from_config", "parse_camera_info"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class Intrinsics:
    """K (3, 3) px, plumb-bob distortion (5,) and the image size the calibration is for."""

    width_px: int
    height_px: int
    k: FloatArray
    dist: FloatArray


def intrinsics_from_config(cam: CameraConfig) -> Intrinsics:
    """The intrinsics stated in ``[camera]``."""
    k = np.array([[cam.fx_px, 0.0, cam.cx_px], [0.0, cam.fy_px, cam.cy_px], [0.0, 0.0, 1.0]])
    return Intrinsics(
        width_px=cam.width_px, height_px=cam.height_px, k=k, dist=np.asarray(cam.distortion, dtype=np.float64)
    )


def _numbers(fs: cv2.FileStorage, key: str) -> FloatArray | None:
    node = fs.getNode(key)
    if node.empty():
        return None
    if node.isMap():
        data = node.getNode("data")
        if data.empty() or not data.isSeq():
            mat = node.mat()
            if mat is None:
                raise CalibrationError(f"camera_info: {key!r} has no 'data' list")
            return np.asarray(mat, dtype=np.float64).ravel()
        return np.array([data.at(i).real() for i in range(data.size())], dtype=np.float64)
    if node.isSeq():
        return np.array([node.at(i).real() for i in range(node.size())], dtype=np.float64)
    return np.array([node.real()], dtype=np.float64)


def parse_camera_info(text: str) -> Intrinsics:
    """Intrinsics from a camera_info YAML text; :class:`CalibrationError` names what is wrong."""
    flags = cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY | cv2.FILE_STORAGE_FORMAT_YAML
    try:
        fs = cv2.FileStorage(text, flags)
    except (cv2.error, SystemError) as err:
        raise CalibrationError(f"camera_info is not valid YAML: {err}") from err
    try:
        if not fs.isOpened() or not fs.root().isMap():
            raise CalibrationError("camera_info must be a YAML mapping of camera_matrix, image_width, ...")
        k = _numbers(fs, "camera_matrix")
        dist = _numbers(fs, "distortion_coefficients")
        w = _numbers(fs, "image_width")
        h = _numbers(fs, "image_height")
    except (cv2.error, SystemError) as err:
        raise CalibrationError(f"camera_info has an unexpected structure: {err}") from err
    finally:
        fs.release()
    if k is None or k.size != 9:
        raise CalibrationError(
            f"camera_info: camera_matrix must have 9 numbers, got {None if k is None else k.size}"
        )
    if w is None or h is None:
        raise CalibrationError("camera_info: image_width and image_height are required")
    if not (
        w.size == 1 and h.size == 1 and np.isfinite(w[0]) and np.isfinite(h[0]) and w[0] >= 1 and h[0] >= 1
    ):
        raise CalibrationError(f"camera_info: image size must be positive, got {w.tolist()} x {h.tolist()}")
    dist = np.zeros(5) if dist is None else dist
    if dist.size not in (4, 5, 8):
        raise CalibrationError(f"camera_info: distortion needs 4, 5 or 8 coefficients, got {dist.size}")
    if dist.size == 4:
        dist = np.append(dist, 0.0)
    km = k.reshape(3, 3)
    if not (np.all(np.isfinite(km)) and np.all(np.isfinite(dist))) or km[0, 0] <= 0 or km[1, 1] <= 0:
        raise CalibrationError(
            f"camera_info: camera_matrix must be finite with fx, fy > 0, got {km.tolist()}"
        )
    return Intrinsics(width_px=int(w[0]), height_px=int(h[0]), k=km, dist=dist)


def apply_camera_info(cam: CameraConfig, info: Intrinsics) -> CameraConfig:
    """``cam`` with its intrinsics replaced by a parsed camera_info (5-coefficient models only)."""
    if info.dist.size != 5:
        raise CalibrationError(f"[camera] holds 5 distortion coefficients, camera_info has {info.dist.size}")
    return dataclasses.replace(
        cam,
        width_px=info.width_px,
        height_px=info.height_px,
        fx_px=float(info.k[0, 0]),
        fy_px=float(info.k[1, 1]),
        cx_px=float(info.k[0, 2]),
        cy_px=float(info.k[1, 2]),
        distortion=tuple(float(v) for v in info.dist),
    )
