"""camera_info YAML (ROS and OpenCV dialects) into intrinsics; malformed files are named errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import VisionConfig
from companion.core.vision.camera_model import (
    DistortionModel,
    apply_camera_info,
    format_camera_info,
    intrinsics_from_config,
    parse_camera_info,
    pinhole_view,
    project_px,
    undistort_px,
)
from companion.core.vision.detect import TagDetection
from companion.core.vision.errors import CalibrationError
from companion.core.vision.pose import PoseEstimate, layout_from_config, solve_pad_pose

ROS = """image_width: 1280
image_height: 720
camera_name: down
camera_matrix:
  rows: 3
  cols: 3
  data: [910.5, 0, 641.2, 0, 911.0, 362.7, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.21, 0.05, 0.001, -0.002, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
"""

OPENCV = """%YAML:1.0
---
image_width: 1920
image_height: 1080
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1402.0, 0., 955.0, 0., 1398.0, 545.0, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.01, -0.02, 0., 0., 0.003 ]
"""


def test_ros_camera_info_is_read() -> None:
    intr = parse_camera_info(ROS)
    assert (intr.width_px, intr.height_px) == (1280, 720)
    np.testing.assert_allclose(intr.k, [[910.5, 0, 641.2], [0, 911.0, 362.7], [0, 0, 1]])
    np.testing.assert_allclose(intr.dist, [-0.21, 0.05, 0.001, -0.002, 0.0])


def test_opencv_calibration_yaml_is_read_and_replaces_config() -> None:
    cam = apply_camera_info(CameraConfig(), parse_camera_info(OPENCV))
    assert (cam.fx_px, cam.fy_px, cam.cx_px, cam.cy_px) == (1402.0, 1398.0, 955.0, 545.0)
    assert cam.distortion == (0.01, -0.02, 0.0, 0.0, 0.003)
    np.testing.assert_allclose(intrinsics_from_config(cam).k[0, 0], 1402.0)


@pytest.mark.parametrize(
    "text",
    [
        "image_width: [1, 2",  # not YAML
        "image_width: 640\nimage_height: 480\n",  # no camera matrix
        "image_width: 640\nimage_height: 480\ncamera_matrix:\n  data: [1, 0, 0, 0, 1]\n",  # 5 numbers
        "camera_matrix:\n  data: [900, 0, 320, 0, 900, 240, 0, 0, 1]\n",  # no size
        "image_width: 640\nimage_height: 480\ncamera_matrix:\n  data: [-900, 0, 320, 0, 900, 240, 0, 0, 1]\n",
    ],
)
def test_malformed_camera_info_raises_calibration_error(text: str) -> None:
    with pytest.raises(CalibrationError):
        parse_camera_info(text)


@settings(max_examples=80, deadline=None)
@given(st.text(max_size=200))
def test_arbitrary_text_never_crashes_the_parser(text: str) -> None:
    try:
        intr = parse_camera_info(text)
    except CalibrationError:
        return
    assert intr.k.shape == (3, 3)


FISHEYE = ROS.replace("plumb_bob", "equidistant").replace(
    "cols: 5\n  data: [-0.21, 0.05, 0.001, -0.002, 0.0]", "cols: 4\n  data: [0.08, -0.02, 0.004, -0.001]"
)


def test_equidistant_camera_info_is_read_as_fisheye() -> None:
    intr = parse_camera_info(FISHEYE)
    assert intr.model is DistortionModel.EQUIDISTANT
    np.testing.assert_allclose(intr.dist, [0.08, -0.02, 0.004, -0.001])


@pytest.mark.parametrize("model", ["rational_polynomial", "fisheye", "equidistant_typo", ""])
def test_unsupported_distortion_model_is_refused_naming_it(model: str) -> None:
    with pytest.raises(CalibrationError, match=repr(model)):
        parse_camera_info(ROS.replace("plumb_bob", f'"{model}"'))


def test_coefficient_count_must_match_the_model() -> None:
    with pytest.raises(CalibrationError, match="'equidistant' takes 4 coefficients, got 5"):
        parse_camera_info(ROS.replace("plumb_bob", "equidistant"))


@pytest.mark.parametrize("text", [ROS, FISHEYE, OPENCV])
def test_formatted_camera_info_reads_back_to_the_same_intrinsics(text: str) -> None:
    intr = parse_camera_info(text)
    back = parse_camera_info(format_camera_info(intr))
    assert (back.width_px, back.height_px, back.model) == (intr.width_px, intr.height_px, intr.model)
    np.testing.assert_allclose(back.k, intr.k, rtol=1e-9)
    np.testing.assert_allclose(back.dist, intr.dist, rtol=1e-9)


@pytest.mark.parametrize("text", [ROS, FISHEYE])
def test_undistort_inverts_projection(text: str) -> None:
    intr = parse_camera_info(text)
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-1.0, 1.0, (40, 2)), rng.uniform(2.0, 4.0, 40)])
    seen = project_px(intr, pts, np.zeros(3), np.zeros(3))
    ideal = project_px(pinhole_view(intr), pts, np.zeros(3), np.zeros(3))
    assert np.abs(seen - ideal).max() > 5.0  # the lens moves points by pixels
    np.testing.assert_allclose(undistort_px(intr, seen), ideal, atol=1e-3)


def test_fisheye_camera_info_fixes_the_pad_pose_the_plumb_bob_reading_gets_wrong() -> None:
    """Corners seen through an equidistant lens: read as fisheye the pose is exact; the same
    coefficients read as plumb_bob (a calibration misread) put the pad centimetres away."""
    fisheye = parse_camera_info(FISHEYE)
    vision = VisionConfig()
    layout = layout_from_config(vision)
    rvec_true = np.array([0.12, -0.2, 0.05])
    t_true = np.array([0.6, -0.4, 3.0])
    dets = [
        TagDetection(tag_id=i, corners_px=project_px(fisheye, c, rvec_true, t_true))
        for i, c in layout.corners_pad_m.items()
    ]
    misread = dataclasses.replace(fisheye, model=DistortionModel.PLUMB_BOB, dist=np.append(fisheye.dist, 0.0))
    errors_m = {}
    for name, intr in (("fisheye", fisheye), ("misread", misread)):
        est = solve_pad_pose(dets, layout, intr, t_s=0.0, max_reproj_px=1e3)
        assert isinstance(est, PoseEstimate), est
        errors_m[name] = float(np.linalg.norm(np.asarray(est.pose.t_cam_pad_m) - t_true))
    assert errors_m["fisheye"] < 1e-4, errors_m
    assert errors_m["misread"] > 0.02, errors_m
