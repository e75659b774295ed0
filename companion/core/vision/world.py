"""Deck pose in the world frame from a pad pose in the camera and the drone's state at capture time.

``R_ned_pad = R_ned_body(uav at t_capture) @ R_body_cam @ R_cam_pad`` (a gimballed camera: the
platform's reported tilt with the drone's heading in place of R_ned_body): the drone's own tilt is
removed exactly, provided the attitude is the one at the frame's capture time, which is what
:func:`interpolate_uav_state` gives from the telemetry buffer (attitude by quaternion slerp,
the rest linearly).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from companion.config.sections.camera import CameraConfig
from companion.core.frames import Vec3, rotation_ned_from_body
from companion.core.records import DeckObservation, PadPoseInCamera, UavState
from companion.core.vision.errors import RejectReason, VisionRejection
from companion.core.vision.geometry import camera_pose_in_world, rotation_body_from_camera, rpy_from_rotation

__all__ = ["deck_observation", "interpolate_uav_state"]

FloatArray = npt.NDArray[np.float64]


def _lerp3(a: Vec3, b: Vec3, w: float) -> Vec3:
    return (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))


def _sample_time(sample: UavState) -> float:
    return sample.t_s


def _slerp_rpy(a: UavState, b: UavState, w: float) -> tuple[float, float, float]:
    """Z-Y-X angles (roll, pitch, yaw) of ``R_a exp(w log(R_a^T R_b))``, 0 <= w <= 1: the attitude
    slerp, the same rotation as scipy's ``Slerp([0, 1], [R_a, R_b])([w])`` (a test holds them
    within 1e-9 rad). scipy's ``Rotation`` costs ~0.4 ms a call in per-call overhead for this two-rotation
    problem (12 % of a fast-fidelity landing), so the usual case, samples less than 90 deg apart, takes
    the logarithm from the matrix directly (angle atan2(|s|, c) about s, with s the axial vector of
    (R - R^T)/2 and c = (tr R - 1)/2; exact down to zero angle, where OpenCV's Rodrigues rounds a
    rotation under 1e-5 rad to none) and the exponential from OpenCV; larger steps go to scipy.
    """
    r_a = rotation_ned_from_body(a.roll_rad, a.pitch_rad, a.yaw_rad)
    r_ab = r_a.T @ rotation_ned_from_body(b.roll_rad, b.pitch_rad, b.yaw_rad)
    c = 0.5 * (float(r_ab[0, 0] + r_ab[1, 1] + r_ab[2, 2]) - 1.0)
    if c <= 0.0:
        log_ab = Rotation.from_matrix(r_ab).as_rotvec()
    else:
        axial = 0.5 * np.array([r_ab[2, 1] - r_ab[1, 2], r_ab[0, 2] - r_ab[2, 0], r_ab[1, 0] - r_ab[0, 1]])
        s = float(np.linalg.norm(axial))
        log_ab = axial if s == 0.0 else axial * (math.atan2(s, c) / s)
    step, _ = cv2.Rodrigues(log_ab * w)
    return rpy_from_rotation(r_a @ step)


def interpolate_uav_state(  # noqa: PLR0911  (one return per rejection reason)
    samples: Sequence[UavState],
    t_s: float,
    *,
    max_gap_s: float = 0.1,
    max_extrapolation_s: float = 0.02,
) -> UavState | VisionRejection:
    """The drone's state at ``t_s`` from telemetry ``samples`` sorted by ``t_s``.

    Between two samples at most ``max_gap_s`` apart: attitude by spherical linear interpolation of
    the Z-Y-X attitude quaternions (correct across yaw wrap-around and for combined roll/pitch),
    position, velocity, acceleration and yaw rate linearly. Up to ``max_extrapolation_s`` after the
    last sample: attitude held and position advanced with the last velocity. Anything else is a
    :class:`VisionRejection` (``TELEMETRY_EMPTY``, ``_BEFORE``, ``_AFTER``, ``_GAP``).
    """
    if not samples:
        return VisionRejection(t_s=t_s, reason=RejectReason.TELEMETRY_EMPTY)
    if not math.isfinite(t_s):
        return VisionRejection(t_s=0.0, reason=RejectReason.TELEMETRY_BEFORE, detail=f"capture time {t_s!r}")
    first, last = samples[0], samples[-1]
    if t_s < first.t_s:
        return VisionRejection(
            t_s=t_s,
            reason=RejectReason.TELEMETRY_BEFORE,
            detail=f"capture {t_s:.3f} s before oldest sample {first.t_s:.3f} s",
        )
    if t_s > last.t_s:
        ahead = t_s - last.t_s
        if ahead > max_extrapolation_s:
            return VisionRejection(
                t_s=t_s,
                reason=RejectReason.TELEMETRY_AFTER,
                detail=(
                    f"capture {ahead * 1e3:.1f} ms after newest sample "
                    f"(limit {max_extrapolation_s * 1e3:.1f} ms)"
                ),
            )
        pos = tuple(p + ahead * v for p, v in zip(last.pos_ned_m, last.vel_ned_m_s, strict=True))
        return UavState(
            t_s=t_s,
            pos_ned_m=(pos[0], pos[1], pos[2]),
            vel_ned_m_s=last.vel_ned_m_s,
            roll_rad=last.roll_rad,
            pitch_rad=last.pitch_rad,
            yaw_rad=last.yaw_rad,
            yaw_rate_rad_s=last.yaw_rate_rad_s,
            acc_ned_m_s2=last.acc_ned_m_s2,
        )
    i = bisect.bisect_right(samples, t_s, key=_sample_time)
    if i >= len(samples):
        return last  # t_s == last.t_s
    a, b = samples[i - 1], samples[i]
    span = b.t_s - a.t_s
    if span > max_gap_s:
        return VisionRejection(
            t_s=t_s,
            reason=RejectReason.TELEMETRY_GAP,
            detail=(
                f"samples {a.t_s:.3f} s and {b.t_s:.3f} s are {span * 1e3:.0f} ms apart "
                f"(limit {max_gap_s * 1e3:.0f} ms)"
            ),
        )
    if span <= 0.0:
        return b
    w = (t_s - a.t_s) / span
    roll, pitch, yaw = _slerp_rpy(a, b, w)
    return UavState(
        t_s=t_s,
        pos_ned_m=_lerp3(a.pos_ned_m, b.pos_ned_m, w),
        vel_ned_m_s=_lerp3(a.vel_ned_m_s, b.vel_ned_m_s, w),
        roll_rad=float(roll),
        pitch_rad=float(pitch),
        yaw_rad=float(yaw),
        yaw_rate_rad_s=a.yaw_rate_rad_s + w * (b.yaw_rate_rad_s - a.yaw_rate_rad_s),
        acc_ned_m_s2=_lerp3(a.acc_ned_m_s2, b.acc_ned_m_s2, w),
    )


def _rotation_error_jacobian(rvec: FloatArray) -> FloatArray:
    """J (3, 3): the left Jacobian of SO(3), R(rvec + d) ~ exp([J d]x) R(rvec).

    J = I + (1 - cos th) / th^2 [w]x + (th - sin th) / th^3 [w]x^2, th = |w|, w = rvec.
    """
    w = np.asarray(rvec, dtype=np.float64)
    th = float(np.linalg.norm(w))
    wx = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-8:
        return np.asarray(np.eye(3) + 0.5 * wx, dtype=np.float64)
    jac = np.eye(3) + (1.0 - math.cos(th)) / th**2 * wx + (th - math.sin(th)) / th**3 * (wx @ wx)
    return np.asarray(jac, dtype=np.float64)


def deck_observation(
    pose: PadPoseInCamera,
    uav_at_capture: UavState,
    cam: CameraConfig,
    *,
    cov_rvec_tvec: FloatArray | None = None,
    camera_tilt_rad: tuple[float, float] | None = None,
    attitude_noise_rad: float = 0.003,
    fallback_tilt_noise_rad: float = 0.02,
    fallback_pos_noise_m: float = 0.05,
) -> DeckObservation:
    """The deck (pad) pose in NED at the frame's capture time, with a 1-sigma noise estimate.

    ``uav_at_capture``: the drone's state at ``pose.t_s`` (see :func:`interpolate_uav_state`).
    ``camera_tilt_rad``: for a gimballed camera, the platform's (roll, pitch) in NED at capture as the
    gimbal reports it; the camera's rotation is then that tilt with the drone's heading (its optical
    centre still rides on the body), and the drone's own roll and pitch no longer enter.
    ``cov_rvec_tvec`` (6, 6): the PnP covariance (:class:`~companion.core.vision.pose.PoseEstimate`);
    without it the fallback noise figures are used. Noise: PnP rotation error about the world's
    horizontal axes and position error, each combined in quadrature with the attitude's
    ``attitude_noise_rad`` (and that error's lever arm over the range to the pad).
    """
    rvec = np.asarray(pose.rvec_cam_pad, dtype=np.float64)
    tvec = np.asarray(pose.t_cam_pad_m, dtype=np.float64)
    r_cam_pad, _ = cv2.Rodrigues(rvec)
    rpy = (uav_at_capture.roll_rad, uav_at_capture.pitch_rad, uav_at_capture.yaw_rad)
    r_ned_cam, p_cam = camera_pose_in_world(uav_at_capture.pos_ned_m, rpy, cam)
    if camera_tilt_rad is not None:  # gimballed: the platform's measured tilt, the drone's heading
        platform = rotation_ned_from_body(camera_tilt_rad[0], camera_tilt_rad[1], uav_at_capture.yaw_rad)
        r_ned_cam = platform @ rotation_body_from_camera(cam)
    r_ned_pad = r_ned_cam @ r_cam_pad
    pos = p_cam + r_ned_cam @ tvec
    roll, pitch, yaw = rpy_from_rotation(r_ned_pad)
    range_m = float(np.linalg.norm(tvec))
    if cov_rvec_tvec is not None and np.all(np.isfinite(cov_rvec_tvec)):
        jac = _rotation_error_jacobian(rvec)
        cov_phi = r_ned_cam @ (jac @ cov_rvec_tvec[:3, :3] @ jac.T) @ r_ned_cam.T
        tilt_var = 0.5 * float(cov_phi[0, 0] + cov_phi[1, 1])
        pos_var = float(np.trace(cov_rvec_tvec[3:, 3:])) / 3.0
    else:
        tilt_var = fallback_tilt_noise_rad**2
        pos_var = fallback_pos_noise_m**2
    tilt_noise = math.sqrt(max(tilt_var, 0.0) + attitude_noise_rad**2)
    pos_noise = math.sqrt(max(pos_var, 0.0) + (attitude_noise_rad * range_m) ** 2)
    return DeckObservation(
        t_s=pose.t_s,
        pos_ned_m=(float(pos[0]), float(pos[1]), float(pos[2])),
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        tilt_noise_rad=tilt_noise,
        pos_noise_m=pos_noise,
    )
