"""The camera model a process flies with: [camera] or its camera_info file, never a silent default."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from companion.config.errors import ConfigFileError
from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import VisionConfig
from companion.core.vision.camera_model import DistortionModel, apply_camera_info, intrinsics_from_config
from companion.core.vision.detect import TagDetector
from companion.core.vision.geometry import pad_pose_in_camera
from companion.core.vision.pipeline import TrackState, make_context, process_frame
from companion.core.vision.pose import PoseEstimate
from companion.io.calibration import camera_model_from_config, read_camera_info, write_camera_info
from sitl_sim.render import PadRenderer

LENS = CameraConfig(distortion=(-0.12, 0.03, 0.0, 0.0, 0.0))  # the real camera (renders the frames)
NOMINAL = CameraConfig()  # the config's [camera]: the lens's distortion is not in it


def test_without_a_file_the_config_is_the_model() -> None:
    intr = camera_model_from_config(NOMINAL)
    np.testing.assert_array_equal(intr.k, intrinsics_from_config(NOMINAL).k)


def test_calibration_file_changes_the_measured_pad_pose(tmp_path: Path) -> None:
    """Frames through a distorting lens: [camera] without the distortion puts the pad centimetres
    off; the same config pointing at the lens's camera_info file measures it to millimetres."""
    vision = VisionConfig()
    r, t = pad_pose_in_camera(
        (0.9, -0.6, -3.1), (0.02, -0.03, 0.1), (0.0, 0.0, 0.0), (0.05, -0.04, 0.0), LENS
    )
    image = PadRenderer(LENS, vision).render(r, t)
    calib = tmp_path / "down.yaml"
    write_camera_info(calib, intrinsics_from_config(LENS))
    errors_m = {}
    for name, cam in (
        ("nominal", NOMINAL),
        ("file", dataclasses.replace(NOMINAL, camera_info_yaml=str(calib))),
    ):
        ctx = make_context(cam, vision, camera_model_from_config(cam))
        step = process_frame(image, 1.0, TrackState(), ctx, TagDetector(ctx.detector_settings))
        assert isinstance(step.outcome, PoseEstimate), (name, step.outcome)
        errors_m[name] = float(np.linalg.norm(np.asarray(step.outcome.pose.t_cam_pad_m) - t))
    assert errors_m["file"] < 0.01, errors_m
    assert errors_m["nominal"] > 3 * errors_m["file"], errors_m


def test_written_file_reads_back(tmp_path: Path) -> None:
    path = tmp_path / "cam.yaml"
    intr = intrinsics_from_config(LENS)
    write_camera_info(path, intr)
    back = read_camera_info(path)
    assert back.model is DistortionModel.PLUMB_BOB
    assert apply_camera_info(NOMINAL, back) == LENS


def test_missing_file_is_a_config_error_naming_key_and_file(tmp_path: Path) -> None:
    cam = dataclasses.replace(NOMINAL, camera_info_yaml=str(tmp_path / "nope.yaml"))
    with pytest.raises(ConfigFileError, match=r"camera\.camera_info_yaml = '.*nope\.yaml': cannot read"):
        camera_model_from_config(cam)


@pytest.mark.parametrize(
    ("content", "why"),
    [
        (b"\xff\xfe\x00garbage", "not UTF-8"),
        (b"image_width: 640\n", "camera_matrix"),
        (
            (
                b"image_width: 64\nimage_height: 64\n"
                b"camera_matrix:\n  data: [50, 0, 32, 0, 50, 32, 0, 0, 1]\n"
                b"distortion_model: rational_polynomial\n"
                b"distortion_coefficients:\n  data: [0, 0, 0, 0, 0, 0, 0, 0]\n"
            ),
            "'rational_polynomial' is not supported",
        ),
    ],
)
def test_bad_file_is_a_config_error_naming_the_file(tmp_path: Path, content: bytes, why: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ConfigFileError, match=r"bad\.yaml") as info:
        read_camera_info(path)
    assert why in str(info.value)


def test_a_directory_is_not_a_calibration(tmp_path: Path) -> None:
    with pytest.raises(ConfigFileError, match="cannot read"):
        read_camera_info(tmp_path)
