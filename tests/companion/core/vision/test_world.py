"""Telemetry interpolation at the capture time and the world-frame deck observation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from companion.config.sections.camera import CameraConfig
from companion.core.records import PadPoseInCamera, UavState
from companion.core.vision.errors import RejectReason, VisionRejection
from companion.core.vision.geometry import pad_pose_in_camera
from companion.core.vision.world import deck_observation, interpolate_uav_state

CAM = CameraConfig()


def _uav(t_s: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0, x: float = 0.0) -> UavState:
    return UavState(
        t_s=t_s,
        pos_ned_m=(x, 0.0, -5.0),
        vel_ned_m_s=(1.0, 0.0, 0.0),
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
    )


def _pose(r: np.ndarray, t: np.ndarray, t_s: float = 0.0) -> PadPoseInCamera:
    from scipy.spatial.transform import Rotation

    # not cv2.Rodrigues: it rounds a rotation under 1e-5 rad to none, and the default camera mount
    # makes R_cam_pad of a level pad the identity
    rv = Rotation.from_matrix(r).as_rotvec()
    return PadPoseInCamera(
        t_s=t_s,
        t_cam_pad_m=(float(t[0]), float(t[1]), float(t[2])),
        rvec_cam_pad=(float(rv[0]), float(rv[1]), float(rv[2])),
        n_tags=4,
        reproj_err_px=0.2,
    )


def test_interpolation_is_linear_in_position_and_slerps_attitude() -> None:
    a, b = _uav(1.0, roll=0.1, x=0.0), _uav(1.02, roll=0.3, x=0.02)
    mid = interpolate_uav_state([a, b], 1.005)
    assert isinstance(mid, UavState)
    assert mid.t_s == 1.005
    assert mid.pos_ned_m[0] == pytest.approx(0.005)
    assert mid.roll_rad == pytest.approx(0.15, abs=1e-9)  # single-axis slerp is linear in angle


def test_heading_interpolates_across_the_wrap_not_through_zero() -> None:
    a, b = _uav(0.0, yaw=math.pi - 0.05), _uav(0.01, yaw=-math.pi + 0.05)
    mid = interpolate_uav_state([a, b], 0.005)
    assert isinstance(mid, UavState)
    assert abs(abs(mid.yaw_rad) - math.pi) < 1e-6


_angle = st.floats(-1.5, 1.5)


@settings(max_examples=200, deadline=None)
@given(
    st.tuples(_angle, _angle, st.floats(-math.pi, math.pi)),
    st.tuples(_angle, _angle, st.floats(-math.pi, math.pi)),
    st.floats(0.0, 1.0, exclude_max=True),
)
def test_attitude_is_scipys_slerp(
    rpy_a: tuple[float, float, float], rpy_b: tuple[float, float, float], w: float
) -> None:
    from scipy.spatial.transform import Rotation, Slerp

    rots = Rotation.from_euler("ZYX", [rpy_a[::-1], rpy_b[::-1]])
    # a relative rotation of ~pi has two geodesics; telemetry samples 10 ms apart are far from it
    assume((rots[0].inv() * rots[1]).magnitude() < 3.0)
    a, b = _uav(0.0, *rpy_a), _uav(1.0, *rpy_b)
    mid = interpolate_uav_state([a, b], w, max_gap_s=1.0)
    assert isinstance(mid, UavState)
    expected = Slerp([0.0, 1.0], rots)([w])[0]
    got = Rotation.from_euler("ZYX", [mid.yaw_rad, mid.pitch_rad, mid.roll_rad])
    assert (got.inv() * expected).magnitude() < 1e-9


def test_combined_roll_and_pitch_follow_the_geodesic() -> None:
    # quaternion slerp of a rotation about a tilted axis stays on that axis
    a, b = _uav(0.0, roll=0.0, pitch=0.0), _uav(0.01, roll=0.3, pitch=0.3)
    mid = interpolate_uav_state([a, b], 0.005)
    assert isinstance(mid, UavState)
    assert mid.roll_rad == pytest.approx(mid.pitch_rad, abs=0.01)
    assert 0.14 < mid.roll_rad < 0.16


@pytest.mark.parametrize(
    ("samples", "t_s", "reason"),
    [
        ([], 1.0, RejectReason.TELEMETRY_EMPTY),
        ([_uav(1.0), _uav(1.01)], 0.9, RejectReason.TELEMETRY_BEFORE),
        ([_uav(1.0), _uav(1.01)], 1.1, RejectReason.TELEMETRY_AFTER),
        ([_uav(1.0), _uav(1.5)], 1.2, RejectReason.TELEMETRY_GAP),
        ([_uav(1.0), _uav(1.01)], float("nan"), RejectReason.TELEMETRY_BEFORE),
    ],
)
def test_unusable_telemetry_is_a_typed_rejection(
    samples: list[UavState], t_s: float, reason: RejectReason
) -> None:
    res = interpolate_uav_state(samples, t_s)
    assert isinstance(res, VisionRejection)
    assert res.reason == reason


def test_short_extrapolation_advances_position_with_velocity() -> None:
    res = interpolate_uav_state([_uav(1.0), _uav(1.01, x=0.01)], 1.02)
    assert isinstance(res, UavState)
    assert res.pos_ned_m[0] == pytest.approx(0.02)


angle = st.floats(-0.3, 0.3)


@settings(max_examples=50, deadline=None)
@given(angle, angle, st.floats(-3.1, 3.1), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-3.1, 3.1))
def test_drone_tilt_does_not_leak_into_deck_tilt(
    ur: float, up: float, uy: float, dr: float, dp: float, dy: float
) -> None:
    uav = dataclasses.replace(_uav(0.0), roll_rad=ur, pitch_rad=up, yaw_rad=uy)
    pad_pos = (1.0, 2.0, 0.5)
    r, t = pad_pose_in_camera(uav.pos_ned_m, (ur, up, uy), pad_pos, (dr, dp, dy), CAM)
    obs = deck_observation(_pose(r, t), uav, CAM)
    assert obs.roll_rad == pytest.approx(dr, abs=1e-9)
    assert obs.pitch_rad == pytest.approx(dp, abs=1e-9)
    assert math.cos(obs.yaw_rad - dy) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(obs.pos_ned_m, pad_pos, atol=1e-9)


def test_wrongly_timed_attitude_shows_up_as_deck_tilt_error() -> None:
    """Using the attitude 40 ms late while rolling at 1 rad/s tilts the deck by ~2.3 deg."""
    uav = dataclasses.replace(_uav(0.0), roll_rad=0.3)
    r, t = pad_pose_in_camera(uav.pos_ned_m, (0.3, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), CAM)
    samples = [dataclasses.replace(uav, t_s=k * 0.01, roll_rad=0.3 + 1.0 * k * 0.01) for k in range(-3, 6)]
    right = interpolate_uav_state(samples, 0.0)
    assert isinstance(right, UavState)
    late = samples[-2]  # 40 ms after capture
    good = deck_observation(_pose(r, t), right, CAM)
    bad = deck_observation(_pose(r, t), late, CAM)
    assert abs(good.roll_rad) < 1e-9
    assert math.degrees(abs(bad.roll_rad)) == pytest.approx(2.29, abs=0.05)


def test_noise_estimate_is_finite_and_includes_the_attitude_error() -> None:
    r, t = pad_pose_in_camera((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), CAM)
    exact_rotation = np.diag([0.0] * 3 + [1e-4] * 3)
    obs = deck_observation(
        _pose(r, t), _uav(0.0), CAM, cov_rvec_tvec=exact_rotation, attitude_noise_rad=0.003
    )
    assert obs.tilt_noise_rad == pytest.approx(0.003, rel=1e-9)
    assert obs.pos_noise_m == pytest.approx(math.sqrt(1e-4 + (0.003 * 9.9) ** 2), rel=1e-3)
    noisy = deck_observation(_pose(r, t), _uav(0.0), CAM, cov_rvec_tvec=np.diag([1e-4] * 3 + [1e-4] * 3))
    assert noisy.tilt_noise_rad > 0.008  # ~ sqrt(1e-4) rad of PnP tilt noise dominates
    fallback = deck_observation(_pose(r, t), _uav(0.0), CAM, cov_rvec_tvec=np.full((6, 6), np.nan))
    assert math.isfinite(fallback.tilt_noise_rad)
    assert fallback.tilt_noise_rad > 0.02


def test_tilted_camera_mount_is_accounted_for() -> None:
    cam = dataclasses.replace(CAM, mount_rpy_rad=(0.05, -0.2, 0.1), mount_pos_body_frd_m=(0.1, -0.05, 0.12))
    uav = dataclasses.replace(_uav(0.0), roll_rad=0.1, pitch_rad=-0.2, yaw_rad=1.0)
    r, t = pad_pose_in_camera(uav.pos_ned_m, (0.1, -0.2, 1.0), (0.5, 0.5, 0.2), (0.3, -0.1, -2.0), cam)
    obs = deck_observation(_pose(r, t), uav, cam)
    np.testing.assert_allclose((obs.roll_rad, obs.pitch_rad, obs.yaw_rad), (0.3, -0.1, -2.0), atol=1e-9)
    wrong = deck_observation(_pose(r, t), uav, CAM)  # the same pose read with the nominal mount
    assert abs(wrong.pitch_rad - (-0.1)) > 0.1


def test_a_gimballed_frame_is_fused_with_the_platforms_tilt_not_the_drones() -> None:
    """The drone pitched 25 deg and rolled 10 deg, the camera platform held at (0.01, -0.02) rad: with
    the reported tilt the deck pose comes back exact; fused as if fixed to the body it is 25 deg off."""
    from companion.core.frames import rotation_ned_from_body
    from companion.core.vision.geometry import rotation_body_from_camera

    uav = _uav(0.0, roll=math.radians(10.0), pitch=math.radians(-25.0), yaw=0.4)
    tilt = (0.01, -0.02)
    r_ned_cam = rotation_ned_from_body(tilt[0], tilt[1], uav.yaw_rad) @ rotation_body_from_camera(CAM)
    r_ned_body = rotation_ned_from_body(uav.roll_rad, uav.pitch_rad, uav.yaw_rad)
    p_cam = np.asarray(uav.pos_ned_m) + r_ned_body @ np.asarray(CAM.mount_pos_body_frd_m)
    pad_pos = np.array([0.3, -0.2, 0.0])
    r_ned_pad = rotation_ned_from_body(0.05, -0.03, 0.2)
    pose = _pose(r_ned_cam.T @ r_ned_pad, r_ned_cam.T @ (pad_pos - p_cam))
    obs = deck_observation(pose, uav, CAM, camera_tilt_rad=tilt)
    assert obs.roll_rad == pytest.approx(0.05, abs=1e-9)
    assert obs.pitch_rad == pytest.approx(-0.03, abs=1e-9)
    assert obs.yaw_rad == pytest.approx(0.2, abs=1e-9)
    assert np.allclose(obs.pos_ned_m, pad_pos, atol=1e-9)
    wrong = deck_observation(pose, uav, CAM)
    assert abs(wrong.pitch_rad - (-0.03)) > math.radians(15.0) or abs(wrong.roll_rad - 0.05) > math.radians(
        15.0
    )
