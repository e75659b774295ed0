"""camera_info YAML (ROS and OpenCV dialects) into intrinsics; malformed files are named errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.sections.camera import CameraConfig
from companion.core.vision.camera_model import apply_camera_info, intrinsics_from_config, parse_camera_info
from companion.core.vision.errors import CalibrationError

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
