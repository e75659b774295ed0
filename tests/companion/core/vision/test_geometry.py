"""Frame chain world -> body -> camera -> pad, against closed-form cases and as a round trip."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.sections.camera import CameraConfig
from companion.core.frames import rotation_ned_from_body
from companion.core.vision.geometry import pad_pose_in_camera, pad_pose_in_world, rpy_from_rotation

CAM = CameraConfig()
angle = st.floats(-0.6, 0.6)
heading = st.floats(-3.1, 3.1)


def test_nominal_mount_sees_pad_forward_at_image_top() -> None:
    # drone level, heading north, 5 m above the pad (camera 0.1 m below the body)
    nominal = dataclasses.replace(CAM, mount_rpy_rad=(0.0, 0.0, 0.0))
    r, t = pad_pose_in_camera((0.0, 0.0, -5.1), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), nominal)
    np.testing.assert_allclose(t, [0.0, 0.0, 5.0], atol=1e-12)
    forward_in_cam = r @ np.array([1.0, 0.0, 0.0])
    starboard_in_cam = r @ np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(forward_in_cam, [0.0, -1.0, 0.0], atol=1e-12)  # up in the image
    np.testing.assert_allclose(starboard_in_cam, [1.0, 0.0, 0.0], atol=1e-12)  # right in the image


def test_default_mount_puts_the_long_image_side_fore_aft() -> None:
    # the default camera is turned -90 deg about body down: the nose is to the image's right, along
    # the 1920 px side, where a headwind's nose-down pitch swings the pad; camera axes = body axes,
    # so a level pad heading the drone's way has R_cam_pad = I (Rodrigues vector 0, not |r| = pi)
    r, _ = pad_pose_in_camera((0.0, 0.0, -5.1), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), CAM)
    assert CAM.width_px > CAM.height_px
    np.testing.assert_allclose(r, np.eye(3), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(angle, angle, heading, angle, angle, heading)
def test_world_pose_round_trips_through_the_camera(
    ur: float, up: float, uy: float, dr: float, dp: float, dy: float
) -> None:
    uav_pos, pad_pos = (1.0, -2.0, -6.0), (3.0, 0.5, 0.4)
    r, t = pad_pose_in_camera(uav_pos, (ur, up, uy), pad_pos, (dr, dp, dy), CAM)
    pos, r_ned_pad = pad_pose_in_world(r, t, uav_pos, (ur, up, uy), CAM)
    np.testing.assert_allclose(pos, pad_pos, atol=1e-9)
    np.testing.assert_allclose(rpy_from_rotation(r_ned_pad), (dr, dp, dy), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_rpy_from_rotation_inverts_zyx(roll: float, pitch: float, yaw: float) -> None:
    rpy = rpy_from_rotation(rotation_ned_from_body(roll, pitch, yaw))
    np.testing.assert_allclose(
        rotation_ned_from_body(*rpy), rotation_ned_from_body(roll, pitch, yaw), atol=1e-9
    )
    assert math.isfinite(sum(rpy))
