"""Camera intrinsics from the config or from an OpenCV/ROS ``camera_info`` YAML text.

Both YAML dialects are accepted: OpenCV's calibration output (``%YAML:1.0``, ``!!opencv-matrix``)
and ROS ``sensor_msgs/CameraInfo`` files (``camera_matrix: {rows, cols, data}``,
``distortion_model``, ``distortion_coefficients``, ``image_width``, ``image_height``).

Two distortion models are supported, with ROS's names:

* ``plumb_bob``: OpenCV's standard model, k1, k2, p1, p2, k3 (``cv2.projectPoints``);
* ``equidistant``: OpenCV's fisheye model, k1..k4 (``cv2.fisheye``). PnP is solved on corners
  moved into the image of the same K without distortion (:func:`undistort_px`), so the PnP and
  reprojection code is the plumb-bob code with zero distortion; reprojection errors of a fisheye
  camera are therefore measured in that undistorted image.

Any other ``distortion_model`` (``rational_polynomial``, ...) is refused with
:class:`CalibrationError`: flying on a model the pose code would misread is worse than not flying.
Parsing and formatting are pure (text in, text out); reading and writing files is the shell's job
(:mod:`companion.io.calibration`).
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from companion.config.sections.camera import CameraConfig
from companion.core.vision.errors import CalibrationError

__all__ = [
    "DistortionModel",
    "Intrinsics",
    "apply_camera_info",
    "format_camera_info",
    "intrinsics_from_config",
    "parse_camera_info",
    "pinhole_view",
    "project_px",
    "undistort_px",
]

FloatArray = npt.NDArray[np.float64]


class DistortionModel(enum.StrEnum):
    """ROS ``distortion_model`` names of the lens models the pose code handles."""

    PLUMB_BOB = "plumb_bob"
    EQUIDISTANT = "equidistant"


_N_COEFFS = {DistortionModel.PLUMB_BOB: 5, DistortionModel.EQUIDISTANT: 4}


@dataclass(frozen=True, kw_only=True)
class Intrinsics:
    """K (3, 3) px, distortion ``dist`` ((5,) plumb_bob, (4,) equidistant), the image size."""

    width_px: int
    height_px: int
    k: FloatArray
    dist: FloatArray
    model: DistortionModel = DistortionModel.PLUMB_BOB


def intrinsics_from_config(cam: CameraConfig) -> Intrinsics:
    """The intrinsics stated in ``[camera]`` (plumb_bob)."""
    k = np.array([[cam.fx_px, 0.0, cam.cx_px], [0.0, cam.fy_px, cam.cy_px], [0.0, 0.0, 1.0]])
    return Intrinsics(
        width_px=cam.width_px, height_px=cam.height_px, k=k, dist=np.asarray(cam.distortion, dtype=np.float64)
    )


def pinhole_view(intr: Intrinsics) -> Intrinsics:
    """The same K and size with no distortion: the camera :func:`undistort_px` maps points into."""
    return Intrinsics(width_px=intr.width_px, height_px=intr.height_px, k=intr.k, dist=np.zeros(5))


def undistort_px(intr: Intrinsics, uv_px: npt.ArrayLike) -> FloatArray:
    """Image points (n, 2) moved into the image of :func:`pinhole_view` (same K, no distortion)."""
    pts = np.asarray(uv_px, dtype=np.float64).reshape(-1, 1, 2)
    if intr.model is DistortionModel.EQUIDISTANT:
        out = cv2.fisheye.undistortPoints(pts, intr.k, intr.dist, P=intr.k)
    else:
        out = cv2.undistortPoints(pts, intr.k, intr.dist, P=intr.k)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def project_px(
    intr: Intrinsics, pts_m: npt.ArrayLike, rvec: npt.ArrayLike, tvec: npt.ArrayLike
) -> FloatArray:
    """Pixels (n, 2) of points ``pts_m`` (n, 3) under the pose X_cam = R(rvec) X + tvec."""
    obj = np.asarray(pts_m, dtype=np.float64).reshape(-1, 1, 3)
    rv = np.asarray(rvec, dtype=np.float64).reshape(3, 1)
    tv = np.asarray(tvec, dtype=np.float64).reshape(3, 1)
    if intr.model is DistortionModel.EQUIDISTANT:
        uv, _ = cv2.fisheye.projectPoints(obj, rv, tv, intr.k, intr.dist)
    else:
        uv, _ = cv2.projectPoints(obj, rv, tv, intr.k, intr.dist)
    return np.asarray(uv, dtype=np.float64).reshape(-1, 2)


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


def _model_name(fs: cv2.FileStorage) -> str | None:
    node = fs.getNode("distortion_model")
    if node.empty():
        return None
    if not node.isString():
        raise CalibrationError("camera_info: distortion_model must be a string such as 'plumb_bob'")
    return str(node.string()).strip()


def _model(name: str | None, n_coeffs: int) -> DistortionModel:
    if name is None:  # OpenCV's own calibration files carry no model name
        return DistortionModel.PLUMB_BOB
    try:
        return DistortionModel(name)
    except ValueError:
        raise CalibrationError(
            f"camera_info: distortion_model {name!r} is not supported; use "
            f"{' or '.join(repr(m.value) for m in DistortionModel)} ({n_coeffs} coefficients given)"
        ) from None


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
        name = _model_name(fs)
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
    model = _model(name, 0 if dist is None else dist.size)
    need = _N_COEFFS[model]
    dist = np.zeros(need) if dist is None or dist.size == 0 else dist
    if model is DistortionModel.PLUMB_BOB and dist.size == 4:
        dist = np.append(dist, 0.0)  # k1, k2, p1, p2 with k3 = 0
    if dist.size != need:
        raise CalibrationError(
            f"camera_info: distortion_model {model.value!r} takes {need} coefficients, got {dist.size}"
        )
    km = k.reshape(3, 3)
    if not (np.all(np.isfinite(km)) and np.all(np.isfinite(dist))) or km[0, 0] <= 0 or km[1, 1] <= 0:
        raise CalibrationError(
            f"camera_info: camera_matrix must be finite with fx, fy > 0, got {km.tolist()}"
        )
    return Intrinsics(width_px=int(w[0]), height_px=int(h[0]), k=km, dist=dist, model=model)


def _matrix_yaml(name: str, values: FloatArray, rows: int, cols: int) -> str:
    data = ", ".join(f"{float(v):.10g}" for v in np.asarray(values, dtype=np.float64).ravel())
    return f"{name}:\n  rows: {rows}\n  cols: {cols}\n  data: [{data}]\n"


def format_camera_info(intr: Intrinsics, *, camera_name: str = "zerotilt_down") -> str:
    """A ROS camera_info YAML text (monocular: identity rectification, P = [K | 0]) that
    :func:`parse_camera_info` reads back to the same intrinsics."""
    p = np.hstack([intr.k, np.zeros((3, 1))])
    return (
        f"image_width: {intr.width_px}\n"
        f"image_height: {intr.height_px}\n"
        f"camera_name: {camera_name}\n"
        + _matrix_yaml("camera_matrix", intr.k, 3, 3)
        + f"distortion_model: {intr.model.value}\n"
        + _matrix_yaml("distortion_coefficients", intr.dist, 1, intr.dist.size)
        + _matrix_yaml("rectification_matrix", np.eye(3), 3, 3)
        + _matrix_yaml("projection_matrix", p, 3, 4)
    )


def apply_camera_info(cam: CameraConfig, info: Intrinsics) -> CameraConfig:
    """``cam`` with its intrinsics replaced by a parsed plumb_bob camera_info ([camera] has no
    fisheye coefficients)."""
    if info.model is not DistortionModel.PLUMB_BOB:
        raise CalibrationError(f"[camera] holds plumb_bob coefficients, camera_info is {info.model.value}")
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
