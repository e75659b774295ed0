"""Pad pose from tag corners: IPPE, the two-fold ambiguity, joint refinement over all tags.

All tags lie in the pad plane (z = 0), so the whole pad is one planar PnP problem:

* one tag: ``cv2.SOLVEPNP_IPPE_SQUARE`` on its four corners gives the two IPPE solutions;
* several tags: ``cv2.SOLVEPNP_IPPE`` on all corners gives the two solutions of the plane, each
  refined by Levenberg-Marquardt (``cv2.SOLVEPNP_ITERATIVE`` with the solution as initial guess)
  over every corner jointly.

Ambiguity: when the second solution's reprojection error is within ``ambiguity_ratio`` of the
first's (a small or far tag seen nearly face-on), the solution whose rotation is closer to
``prior_rvec`` (the last accepted pose, or one predicted from the attitude) is taken, so the
choice is consistent over time; without a prior, the lower error wins.

Noise: first-order covariance of (rvec, tvec), ``sigma^2 (J^T J)^-1`` with J the projection
Jacobian (``cv2.projectPoints``) and sigma the residual RMS (floored at ``min_sigma_px``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from companion.config.sections.vision import VisionConfig
from companion.core.records import PadPoseInCamera
from companion.core.vision.camera_model import DistortionModel, Intrinsics, pinhole_view, undistort_px
from companion.core.vision.detect import TagDetection
from companion.core.vision.errors import LayoutError, RejectReason, VisionRejection
from companion.core.vision.tags import tag_corners_pad_m

__all__ = ["PadLayout", "PoseEstimate", "layout_from_config", "rotation_angle_rad", "solve_pad_pose"]

FloatArray = npt.NDArray[np.float64]

# tag-local frame of IPPE_SQUARE: corners (-h, h), (h, h), (h, -h), (-h, -h) are our TL, TR, BR, BL
# at pad offsets (h, -h), (h, h), (-h, h), (-h, -h): pad = R_PAD_TAG @ local, det +1
_R_PAD_TAG = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True, kw_only=True)
class PadLayout:
    """Tag id -> its black square's corners (4, 3) in the pad frame (official TL, TR, BR, BL)."""

    corners_pad_m: dict[int, FloatArray]
    centres_pad_m: dict[int, FloatArray]
    sizes_m: dict[int, float]


def layout_from_config(vision: VisionConfig) -> PadLayout:
    """The layout of ``[vision].pad_tags``; :class:`LayoutError` on duplicate ids or overlap."""
    corners: dict[int, FloatArray] = {}
    centres: dict[int, FloatArray] = {}
    sizes: dict[int, float] = {}
    boxes: list[tuple[int, float, float, float, float]] = []
    for tag in vision.pad_tags:
        if tag.tag_id in corners:
            raise LayoutError(f"pad_tags: tag id {tag.tag_id} appears twice")
        h = 0.5 * tag.size_m
        quiet = tag.size_m / 8.0
        for other, x0, x1, y0, y1 in boxes:
            # black squares must keep one cell of white around each other
            gap_x = max(x0 - (tag.x_m + h), (tag.x_m - h) - x1)
            gap_y = max(y0 - (tag.y_m + h), (tag.y_m - h) - y1)
            if max(gap_x, gap_y) < quiet - 1e-9:
                raise LayoutError(f"pad_tags: tag {tag.tag_id} overlaps the quiet zone of tag {other}")
        boxes.append((tag.tag_id, tag.x_m - h, tag.x_m + h, tag.y_m - h, tag.y_m + h))
        corners[tag.tag_id] = tag_corners_pad_m(tag.size_m, tag.x_m, tag.y_m)
        centres[tag.tag_id] = np.array([tag.x_m, tag.y_m, 0.0])
        sizes[tag.tag_id] = tag.size_m
    return PadLayout(corners_pad_m=corners, centres_pad_m=centres, sizes_m=sizes)


@dataclass(frozen=True, kw_only=True)
class PoseEstimate:
    """A solved pad pose, its (rvec, tvec) covariance (6, 6) and what went into it."""

    pose: PadPoseInCamera
    cov_rvec_tvec: FloatArray
    tag_ids: tuple[int, ...]
    ambiguous: bool  # the two IPPE solutions explained the corners about equally well

    @property
    def r_cam_pad(self) -> FloatArray:
        r, _ = cv2.Rodrigues(np.asarray(self.pose.rvec_cam_pad, dtype=np.float64))
        return np.asarray(r, dtype=np.float64)

    @property
    def t_cam_pad_m(self) -> FloatArray:
        return np.asarray(self.pose.t_cam_pad_m, dtype=np.float64)


def rotation_angle_rad(rvec_a: FloatArray, rvec_b: FloatArray) -> float:
    """Angle (rad) of the rotation between two Rodrigues vectors."""
    ra, _ = cv2.Rodrigues(np.asarray(rvec_a, dtype=np.float64))
    rb, _ = cv2.Rodrigues(np.asarray(rvec_b, dtype=np.float64))
    c = (np.trace(ra.T @ rb) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, float(c))))


def _reproj_rms(
    obj: FloatArray, img: FloatArray, rvec: FloatArray, tvec: FloatArray, intr: Intrinsics
) -> float:
    proj, _ = cv2.projectPoints(obj, rvec, tvec, intr.k, intr.dist)
    return float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))


def _per_tag_reproj_rms(
    by_id: dict[int, TagDetection], layout: PadLayout, rvec: FloatArray, tvec: FloatArray, intr: Intrinsics
) -> dict[int, float]:
    """Each tag's RMS reprojection error (px) at one pose: one projection of every tag's corners
    (projectPoints maps each point on its own, so the values are those of one call per tag)."""
    ids = list(by_id)
    obj = np.concatenate([layout.corners_pad_m[i] for i in ids]).astype(np.float64)
    img = np.concatenate([by_id[i].corners_px for i in ids]).astype(np.float64)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, intr.k, intr.dist)
    sq = np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1).reshape(len(ids), -1)
    return {i: float(np.sqrt(np.mean(row))) for i, row in zip(ids, sq, strict=True)}


def _candidates(
    obj: FloatArray, img: FloatArray, single_tag_corners: FloatArray | None, intr: Intrinsics
) -> list[tuple[FloatArray, FloatArray]]:
    """The (up to two) IPPE solutions (rvec (3,), tvec (3,)) of the pad in the camera."""
    out: list[tuple[FloatArray, FloatArray]] = []
    if single_tag_corners is not None:
        centre = single_tag_corners.mean(axis=0)
        h = 0.5 * float(np.linalg.norm(single_tag_corners[1] - single_tag_corners[0]))
        local = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            local, img, intr.k, intr.dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
        )
        for i in range(n):
            r_cam_tag, _ = cv2.Rodrigues(rvecs[i])
            r_cam_pad = r_cam_tag @ _R_PAD_TAG.T
            t = tvecs[i].ravel() - r_cam_pad @ centre
            rv, _ = cv2.Rodrigues(r_cam_pad)
            out.append((rv.ravel(), t))
        return out
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, intr.k, intr.dist, flags=cv2.SOLVEPNP_IPPE)
    for i in range(n):
        rv = rvecs[i].copy()
        tv = tvecs[i].copy()
        ok, rv, tv = cv2.solvePnP(obj, img, intr.k, intr.dist, rv, tv, True, cv2.SOLVEPNP_ITERATIVE)
        if ok:
            out.append((np.asarray(rv, np.float64).ravel(), np.asarray(tv, np.float64).ravel()))
    return out


def _covariance(
    obj: FloatArray,
    img: FloatArray,
    rvec: FloatArray,
    tvec: FloatArray,
    intr: Intrinsics,
    min_sigma_px: float,
) -> FloatArray:
    proj, jac = cv2.projectPoints(obj, rvec, tvec, intr.k, intr.dist)
    res = proj.reshape(-1, 2) - img
    dof = max(1, 2 * len(obj) - 6)
    sigma2 = max(float(np.sum(res**2)) / dof, min_sigma_px**2)
    j = jac[:, :6]
    jtj = j.T @ j
    try:
        cov = sigma2 * np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov = np.full((6, 6), np.inf)
    return np.asarray(cov, dtype=np.float64)


def solve_pad_pose(
    detections: Sequence[TagDetection],
    layout: PadLayout,
    intr: Intrinsics,
    *,
    t_s: float,
    prior_rvec: FloatArray | None = None,
    ambiguity_ratio: float = 1.5,
    max_reproj_px: float = 3.0,
    min_sigma_px: float = 0.2,
    outlier_px: float = 1.5,
) -> PoseEstimate | VisionRejection:
    """The pad pose X_cam = R X_pad + t from detected tags, or a rejection saying why not.

    ``detections``: any ids (those not in ``layout`` are ignored). ``prior_rvec`` (3,): the
    expected R_cam_pad as a Rodrigues vector, used only to resolve an ambiguous IPPE pair.
    ``max_reproj_px``: RMS reprojection error above which the pose is rejected. Before that test,
    tags whose own RMS exceeds both twice the median tag's and ``outlier_px`` are dropped and the
    rest re-solved once. A fisheye (equidistant) camera's corners are first moved into the image
    of its K without distortion, where the solve runs as for a pinhole camera.
    """
    known = [d for d in detections if d.tag_id in layout.corners_pad_m]
    if intr.model is DistortionModel.EQUIDISTANT:
        known = [dataclasses.replace(d, corners_px=undistort_px(intr, d.corners_px)) for d in known]
        intr = pinhole_view(intr)
    if not known:
        if detections:
            ids = sorted({d.tag_id for d in detections})
            return VisionRejection(
                t_s=t_s, reason=RejectReason.UNKNOWN_TAG, detail=f"ids {ids} not in layout"
            )
        return VisionRejection(t_s=t_s, reason=RejectReason.NO_TAGS)
    # one detection per id: keep the largest if a tag id was reported twice
    by_id: dict[int, TagDetection] = {}
    for d in known:
        prev = by_id.get(d.tag_id)
        if prev is None or cv2.contourArea(d.corners_px.astype(np.float32)) > cv2.contourArea(
            prev.corners_px.astype(np.float32)
        ):
            by_id[d.tag_id] = d
    result = _solve(list(by_id.values()), layout, intr, t_s, prior_rvec, ambiguity_ratio, min_sigma_px)
    if isinstance(result, PoseEstimate) and len(by_id) > 1:
        # drop tags that fit much worse than the rest (a misdetected or badly refined quad), re-solve
        rv, tv = np.asarray(result.pose.rvec_cam_pad), np.asarray(result.pose.t_cam_pad_m)
        per_tag = _per_tag_reproj_rms(by_id, layout, rv, tv, intr)
        limit = max(2.0 * float(np.median(list(per_tag.values()))), outlier_px)
        keep = [d for i, d in by_id.items() if per_tag[i] <= limit]
        if keep and len(keep) < len(by_id):
            retry = _solve(keep, layout, intr, t_s, prior_rvec, ambiguity_ratio, min_sigma_px)
            if isinstance(retry, PoseEstimate):
                result = retry
    if isinstance(result, PoseEstimate) and result.pose.reproj_err_px > max_reproj_px:
        return VisionRejection(
            t_s=t_s,
            reason=RejectReason.HIGH_REPROJECTION,
            detail=f"reprojection RMS {result.pose.reproj_err_px:.2f} px > {max_reproj_px:.2f} px",
        )
    return result


def _solve(
    dets: list[TagDetection],
    layout: PadLayout,
    intr: Intrinsics,
    t_s: float,
    prior_rvec: FloatArray | None,
    ambiguity_ratio: float,
    min_sigma_px: float,
) -> PoseEstimate | VisionRejection:
    obj = np.concatenate([layout.corners_pad_m[d.tag_id] for d in dets]).astype(np.float64)
    img = np.concatenate([d.corners_px for d in dets]).astype(np.float64)
    single = layout.corners_pad_m[dets[0].tag_id] if len(dets) == 1 else None
    try:
        cands = _candidates(obj, img, single, intr)
    except cv2.error as err:
        return VisionRejection(t_s=t_s, reason=RejectReason.POSE_FAILED, detail=f"solvePnP: {err}")
    scored = []
    for rv, tv in cands:
        if np.all(np.isfinite(rv)) and np.all(np.isfinite(tv)) and tv[2] > 0.0:
            scored.append((_reproj_rms(obj, img, rv, tv, intr), rv, tv))
    if not scored:
        return VisionRejection(
            t_s=t_s, reason=RejectReason.POSE_FAILED, detail="no finite pose in front of the camera"
        )
    scored.sort(key=lambda s: s[0])
    # two candidates are a real ambiguity only when they differ (LM may bring both to one minimum)
    ambiguous = (
        len(scored) > 1
        and scored[1][0] <= ambiguity_ratio * max(scored[0][0], min_sigma_px)
        and rotation_angle_rad(scored[0][1], scored[1][1]) > math.radians(1.0)
    )
    best = scored[0]
    if ambiguous and prior_rvec is not None:
        best = min(scored[:2], key=lambda s: rotation_angle_rad(s[1], prior_rvec))
    rms_px, rv, tv = best
    cov = _covariance(obj, img, rv, tv, intr, min_sigma_px)
    if not np.all(np.isfinite(cov)):
        return VisionRejection(t_s=t_s, reason=RejectReason.POSE_FAILED, detail="degenerate corner geometry")
    pose = PadPoseInCamera(
        t_s=t_s,
        t_cam_pad_m=(float(tv[0]), float(tv[1]), float(tv[2])),
        rvec_cam_pad=(float(rv[0]), float(rv[1]), float(rv[2])),
        n_tags=len(dets),
        reproj_err_px=rms_px,
    )
    return PoseEstimate(
        pose=pose, cov_rvec_tvec=cov, tag_ids=tuple(d.tag_id for d in dets), ambiguous=ambiguous
    )
