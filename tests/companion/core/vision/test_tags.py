"""The official 36h11 orientation (what a user prints) versus OpenCV's marker images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from companion.core.vision.detect import CornerRefinement, DetectorSettings, TagDetector, apriltag_detector
from companion.core.vision.tags import official_tag_image


def _on_white(tag: np.ndarray) -> np.ndarray:
    img = np.full((300, 300), 255, np.uint8)
    img[50 : 50 + tag.shape[0], 50 : 50 + tag.shape[1]] = tag
    return img


@pytest.mark.parametrize("tag_id", [0, 7, 123, 586])
def test_official_image_is_opencvs_marker_turned_half_a_turn(tag_id: int) -> None:
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    opencv = cv2.aruco.generateImageMarker(dictionary, tag_id, 80)
    official = official_tag_image(tag_id, 10, quiet_cells=0)
    assert np.array_equal(official, np.rot90(opencv, 2))
    assert not np.array_equal(official, opencv)  # the trap is real for these ids


def test_reference_detector_reads_the_official_image_upright() -> None:
    pytest.importorskip("pupil_apriltags")
    img = _on_white(official_tag_image(42, 20))  # black square spans 70..230 px
    (det,) = apriltag_detector(families="tag36h11").detect(img)
    assert det.tag_id == 42
    # AprilTag reports bottom-left first, counter-clockwise, pixel corners at integers
    np.testing.assert_allclose(det.corners, [[70, 230], [230, 230], [230, 70], [70, 70]], atol=1.0)


def test_our_detector_reports_official_corners_top_left_first() -> None:
    img = _on_white(official_tag_image(42, 20))
    (det,) = TagDetector(DetectorSettings(refinement=CornerRefinement.EDGES)).detect(img)
    assert det.tag_id == 42
    np.testing.assert_allclose(
        det.corners_px, [[69.5, 69.5], [229.5, 69.5], [229.5, 229.5], [69.5, 229.5]], atol=0.3
    )
