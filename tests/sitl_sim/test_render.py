"""The pad renderer: geometry against projected corners, official tag orientation, bad poses."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import VisionConfig
from companion.core.vision.detect import apriltag_detector
from companion.core.vision.geometry import camera_matrix, distortion_coeffs, pad_pose_in_camera
from companion.core.vision.tags import OFFICIAL_FROM_OPENCV_CORNER, tag_corners_pad_m
from sitl_sim.render import PadRenderer, RenderError, render_pad_image

CAM = CameraConfig()
VISION = VisionConfig()


def _pose(
    alt_m: float, uav_rpy: tuple[float, float, float] = (0.05, -0.08, 0.3)
) -> tuple[np.ndarray, np.ndarray]:
    return pad_pose_in_camera((0.03, -0.02, -alt_m - 0.1), uav_rpy, (0.0, 0.0, 0.0), (0.15, -0.1, 0.2), CAM)


def _projected(tag_id: int, r: np.ndarray, t: np.ndarray, cam: CameraConfig = CAM) -> np.ndarray:
    tag = next(x for x in VISION.pad_tags if x.tag_id == tag_id)
    pts = tag_corners_pad_m(tag.size_m, tag.x_m, tag.y_m)
    rvec, _ = cv2.Rodrigues(r)
    uv, _ = cv2.projectPoints(pts, rvec, t, camera_matrix(cam), distortion_coeffs(cam))
    return np.asarray(uv.reshape(4, 2))


def _aruco_corners(img: np.ndarray) -> dict[int, np.ndarray]:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params)
    corners, ids, _ = det.detectMarkers(img)
    if ids is None:
        return {}
    return {
        int(i): c.reshape(4, 2)[list(OFFICIAL_FROM_OPENCV_CORNER)]
        for c, i in zip(corners, ids.ravel(), strict=True)
    }


def test_frame_has_configured_size_and_is_deterministic() -> None:
    r, t = _pose(3.0)
    a = render_pad_image(CAM, VISION, r, t, sea_seed=1)
    b = render_pad_image(CAM, VISION, r, t, sea_seed=1)
    assert a.shape == (CAM.height_px, CAM.width_px)
    assert a.dtype == np.uint8
    assert np.array_equal(a, b)
    small = dataclasses.replace(
        CAM, width_px=640, height_px=480, cx_px=320.0, cy_px=240.0, fx_px=500.0, fy_px=500.0
    )
    assert render_pad_image(small, VISION, r, t).shape == (480, 640)


@pytest.mark.parametrize("alt_m", [0.3, 1.0, 4.0, 12.0])
def test_tag_corners_land_where_the_camera_model_projects_them(alt_m: float) -> None:
    r, t = _pose(alt_m)
    found = _aruco_corners(render_pad_image(CAM, VISION, r, t))
    assert found, f"no tag detected at {alt_m} m"
    for tag_id, corners in found.items():
        expected = _projected(tag_id, r, t)
        # OpenCV's sub-pixel corners sit up to ~0.4 px inside the square; its centre is unbiased
        err = np.abs(corners - expected).max()
        centre_err = np.abs(corners.mean(axis=0) - expected.mean(axis=0)).max()
        assert err < 1.2, f"tag {tag_id} at {alt_m} m: corner error {err:.2f} px"
        assert centre_err < 0.25, f"tag {tag_id} at {alt_m} m: centre error {centre_err:.2f} px"


def test_rendered_tags_are_official_orientation_per_reference_detector() -> None:
    """pupil-apriltags (the AprilTag 3 library) decodes the official pattern and reports corners
    bottom-left, bottom-right, top-right, top-left of the printed tag, in a pixel-corner convention
    (+0.5 px). The printed tag's top faces pad +x."""
    pytest.importorskip("pupil_apriltags")
    r, t = _pose(2.0)
    img = render_pad_image(CAM, VISION, r, t)
    dets = apriltag_detector(families="tag36h11").detect(img)
    inside = []  # a tag cut by the image border is still decoded, its corners extrapolated
    for d in dets:
        expected = _projected(d.tag_id, r, t)[[3, 2, 1, 0]] + 0.5
        if (expected.min(axis=0) > 2.0).all() and (
            expected.max(axis=0) < [CAM.width_px - 2, CAM.height_px - 2]
        ).all():
            inside.append((d, expected))
    assert len(inside) >= 4
    for d, expected in inside:
        err = np.abs(np.asarray(d.corners) - expected).max()
        assert err < 0.5, f"tag {d.tag_id}: corners differ by {err:.2f} px from the official orientation"


def test_lens_distortion_moves_corners_as_the_camera_model_says() -> None:
    cam = dataclasses.replace(CAM, distortion=(-0.12, 0.03, 0.0, 0.0, 0.0))
    r, t = _pose(1.5, (0.0, 0.0, 0.0))
    found = _aruco_corners(PadRenderer(cam, VISION).render(r, t))
    assert found
    moved = 0.0
    for tag_id, corners in found.items():
        err = np.abs(corners - _projected(tag_id, r, t, cam)).max()
        assert err < 1.0, f"tag {tag_id}: distorted corner error {err:.2f} px"
        moved = max(moved, float(np.abs(_projected(tag_id, r, t, cam) - _projected(tag_id, r, t)).max()))
    assert moved > 3.0  # the distortion was strong enough to matter


def test_pad_out_of_view_gives_background_only() -> None:
    r, t = pad_pose_in_camera((30.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), CAM)
    img = render_pad_image(CAM, VISION, r, t)
    assert _aruco_corners(img) == {}
    assert img.max() < 200  # no white pad in view


@pytest.mark.parametrize(
    ("r", "t"),
    [
        (np.eye(3), np.array([0.0, 0.0, np.nan])),
        (np.eye(3) * 2.0, np.array([0.0, 0.0, 3.0])),
        (np.eye(2), np.array([0.0, 0.0, 3.0])),
    ],
)
def test_bad_pose_is_rejected_with_render_error(r: np.ndarray, t: np.ndarray) -> None:
    with pytest.raises(RenderError):
        render_pad_image(CAM, VISION, r, t)


def test_camera_below_the_pad_plane_does_not_crash() -> None:
    r, t = pad_pose_in_camera((0.0, 0.0, 0.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), CAM)
    img = render_pad_image(CAM, VISION, r, t)
    assert img.shape == (CAM.height_px, CAM.width_px)
