"""Pad pose from rendered frames with known poses: accuracy, official orientation, bundle vs single
tag, the IPPE ambiguity, unknown ids, and the noise estimate."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import PadTag, VisionConfig
from companion.core.vision.camera_model import intrinsics_from_config
from companion.core.vision.detect import CornerRefinement, DetectorSettings, TagDetection, TagDetector
from companion.core.vision.errors import LayoutError, RejectReason, VisionRejection
from companion.core.vision.geometry import pad_pose_in_camera
from companion.core.vision.pose import PoseEstimate, layout_from_config, rotation_angle_rad, solve_pad_pose
from sitl_sim.render import PadRenderer

CAM = CameraConfig()
VISION = VisionConfig()
LAYOUT = layout_from_config(VISION)
INTR = intrinsics_from_config(CAM)
RENDERER = PadRenderer(CAM, VISION)


def _truth(
    alt_m: float, uav_rpy: tuple[float, float, float], deck_rpy: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    return pad_pose_in_camera((0.05, -0.03, -alt_m - 0.1), uav_rpy, (0.0, 0.0, 0.0), deck_rpy, CAM)


def _detect(img: np.ndarray, refinement: CornerRefinement = CornerRefinement.EDGES) -> list[TagDetection]:
    return TagDetector(DetectorSettings(refinement=refinement)).detect(img, decimation=2)


def _solve(dets: list[TagDetection], **kw: object) -> PoseEstimate:
    est = solve_pad_pose(dets, LAYOUT, INTR, t_s=1.0, **kw)  # type: ignore[arg-type]
    assert isinstance(est, PoseEstimate), est
    return est


@pytest.mark.parametrize(
    ("alt_m", "uav_rpy", "deck_rpy"),
    [
        (0.3, (0.1, -0.05, 0.4), (0.2, -0.3, 1.0)),
        (1.0, (-0.2, 0.1, -2.0), (-0.4, 0.1, 0.3)),
        (4.0, (0.3, 0.0, 2.5), (0.0, 0.45, -1.2)),
        (12.0, (0.0, -0.25, 0.0), (0.3, 0.3, 3.0)),
    ],
)
def test_pose_matches_the_rendered_pose(
    alt_m: float, uav_rpy: tuple[float, float, float], deck_rpy: tuple[float, float, float]
) -> None:
    r, t = _truth(alt_m, uav_rpy, deck_rpy)
    est = _solve(_detect(RENDERER.render(r, t)))
    ang = math.degrees(rotation_angle_rad(cv2.Rodrigues(r)[0].ravel(), np.asarray(est.pose.rvec_cam_pad)))
    pos_err = float(np.linalg.norm(est.t_cam_pad_m - t))
    assert ang < 0.3 + 0.03 * alt_m, f"rotation error {ang:.3f} deg at {alt_m} m"
    assert pos_err < 0.002 + 0.004 * alt_m, f"position error {100 * pos_err:.2f} cm at {alt_m} m"
    assert est.pose.reproj_err_px < 1.0


def test_single_official_tag_gives_the_right_heading_not_180_off() -> None:
    """A pad with one tag printed in the official orientation: the pose's heading is the true one.
    Had we used OpenCV's generateImageMarker orientation, it would be off by 180 deg."""
    one = dataclasses.replace(VISION, pad_tags=(PadTag(tag_id=3, size_m=0.3, x_m=0.1, y_m=-0.05),))
    r, t = _truth(2.0, (0.05, 0.02, 0.7), (0.1, -0.1, 0.0))
    img = PadRenderer(CAM, one).render(r, t)
    est = solve_pad_pose(_detect(img), layout_from_config(one), INTR, t_s=0.0)
    assert isinstance(est, PoseEstimate)
    assert est.pose.n_tags == 1
    ang = math.degrees(rotation_angle_rad(cv2.Rodrigues(r)[0].ravel(), np.asarray(est.pose.rvec_cam_pad)))
    assert ang < 1.0, f"single-tag rotation error {ang:.2f} deg"
    np.testing.assert_allclose(est.t_cam_pad_m, t, atol=0.02)


def test_bundle_agrees_with_each_single_tag_and_is_tighter() -> None:
    r, t = _truth(3.0, (0.1, 0.1, 0.2), (0.2, 0.1, 0.5))
    dets = [d for d in _detect(RENDERER.render(r, t)) if LAYOUT.sizes_m.get(d.tag_id) == 0.5]
    assert len(dets) >= 3
    bundle = _solve(dets)
    assert bundle.pose.n_tags == len(dets)
    for d in dets:
        single = _solve([d], prior_rvec=np.asarray(bundle.pose.rvec_cam_pad))
        ang = math.degrees(
            rotation_angle_rad(np.asarray(single.pose.rvec_cam_pad), np.asarray(bundle.pose.rvec_cam_pad))
        )
        assert ang < 1.0, f"tag {d.tag_id} alone differs from the bundle by {ang:.2f} deg"
        np.testing.assert_allclose(single.t_cam_pad_m, bundle.t_cam_pad_m, atol=0.03)
        assert np.trace(single.cov_rvec_tvec[:3, :3]) > np.trace(bundle.cov_rvec_tvec[:3, :3])


def test_ambiguity_is_resolved_consistently_by_the_prior() -> None:
    """A small far tag nearly face-on with noisy corners: both IPPE solutions fit; the one nearer
    the prior (the last pose) is kept, whichever it is."""
    one = dataclasses.replace(VISION, pad_tags=(PadTag(tag_id=9, size_m=0.06, x_m=0.0, y_m=0.0),))
    layout = layout_from_config(one)
    r, t = _truth(3.0, (0.0, 0.0, 0.0), (0.05, 0.0, 0.0))
    uv, _ = cv2.projectPoints(layout.corners_pad_m[9], cv2.Rodrigues(r)[0], t, INTR.k, INTR.dist)
    uv = uv.reshape(4, 2) + np.random.default_rng(3).normal(0.0, 0.3, (4, 2))
    dets = [TagDetection(tag_id=9, corners_px=uv)]
    free = solve_pad_pose(dets, layout, INTR, t_s=0.0)
    assert isinstance(free, PoseEstimate)
    assert free.ambiguous
    half = 0.03
    local = np.array([[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]])
    n, rvecs, _, _ = cv2.solvePnPGeneric(local, uv, INTR.k, INTR.dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    assert n == 2
    r_pad_tag = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    picked = []
    for k in range(2):
        # the tag-local IPPE frame differs from the pad frame by a fixed rotation: compose it
        prior = cv2.Rodrigues(cv2.Rodrigues(rvecs[k])[0] @ r_pad_tag.T)[0].ravel()
        est = solve_pad_pose(dets, layout, INTR, t_s=0.0, prior_rvec=prior)
        assert isinstance(est, PoseEstimate)
        assert math.degrees(rotation_angle_rad(np.asarray(est.pose.rvec_cam_pad), prior)) < 0.01
        picked.append(np.asarray(est.pose.rvec_cam_pad))
    assert math.degrees(rotation_angle_rad(picked[0], picked[1])) > 5.0


def test_unknown_and_missing_tags_are_typed_rejections() -> None:
    stray = TagDetection(
        tag_id=300, corners_px=np.array([[10.0, 10.0], [50.0, 10.0], [50.0, 50.0], [10.0, 50.0]])
    )
    res = solve_pad_pose([stray], LAYOUT, INTR, t_s=2.0)
    assert isinstance(res, VisionRejection)
    assert res.reason == RejectReason.UNKNOWN_TAG
    assert "300" in res.detail
    none = solve_pad_pose([], LAYOUT, INTR, t_s=2.0)
    assert isinstance(none, VisionRejection)
    assert none.reason == RejectReason.NO_TAGS


def test_corners_that_no_pose_explains_are_rejected() -> None:
    r, t = _truth(2.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    dets = _detect(RENDERER.render(r, t))
    bad = [TagDetection(tag_id=d.tag_id, corners_px=d.corners_px[[0, 2, 1, 3]]) for d in dets]  # scrambled
    res = solve_pad_pose(bad, LAYOUT, INTR, t_s=0.0)
    assert isinstance(res, VisionRejection)
    assert res.reason in (RejectReason.HIGH_REPROJECTION, RejectReason.POSE_FAILED)


def test_noise_estimate_grows_with_altitude() -> None:
    sig = []
    for alt in (1.0, 4.0, 12.0):
        r, t = _truth(alt, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        est = _solve(_detect(RENDERER.render(r, t)))
        sig.append(float(np.trace(est.cov_rvec_tvec[3:, 3:])))
    assert sig[0] < sig[1] < sig[2]


def test_overlapping_or_duplicate_layout_is_refused() -> None:
    with pytest.raises(LayoutError, match="twice"):
        layout_from_config(
            dataclasses.replace(VISION, pad_tags=(PadTag(tag_id=1), PadTag(tag_id=1, x_m=2.0)))
        )
    with pytest.raises(LayoutError, match="quiet zone"):
        layout_from_config(
            dataclasses.replace(
                VISION, pad_tags=(PadTag(tag_id=1, size_m=0.2), PadTag(tag_id=2, size_m=0.2, x_m=0.21))
            )
        )


def test_a_decimated_roi_search_of_any_size_finds_the_full_frame_s_corners() -> None:
    """An ROI whose sides are not multiples of the decimation is searched on whole d x d blocks: with
    its origin on the frame's block grid, its corners are the full frame's (a fractional resize
    scale would stretch them by up to d px across the ROI)."""
    from companion.core.vision.roi import Roi

    r, t = _truth(4.0, (0.1, 0.0, 0.3), (0.2, -0.1, 0.5))
    img = RENDERER.render(r, t)
    detector = TagDetector(DetectorSettings(refinement=CornerRefinement.NONE))
    full = {d.tag_id: d.corners_px for d in detector.detect(img, decimation=4)}
    h, w = img.shape
    roi = Roi(x0=0, y0=0, x1=w - 5, y1=h - 3)  # (w - 5) % 4 == 3, (h - 3) % 4 == 1
    part = {d.tag_id: d.corners_px for d in detector.detect(img, roi=roi, decimation=4)}
    assert len(full) >= 4
    assert part.keys() == full.keys()
    for tag_id, corners in full.items():
        np.testing.assert_array_equal(part[tag_id], corners)
