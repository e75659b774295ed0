"""The official AprilTag 36h11 images and how OpenCV's corner order maps onto them.

OpenCV's ``cv2.aruco.generateImageMarker`` draws each 36h11 tag rotated by 180 degrees relative
to the official image (the one the AprilTag project publishes and users print). We render and
reason in the official orientation: :func:`official_tag_image` is what goes on the pad, and
:data:`OFFICIAL_FROM_OPENCV_CORNER` reorders the corners ``cv2.aruco.ArucoDetector`` reports so
that they are the official image's top-left, top-right, bottom-right, bottom-left.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

__all__ = [
    "OFFICIAL_FROM_OPENCV_CORNER",
    "TAG36H11_COUNT",
    "official_tag_image",
    "tag_corners_pad_m",
]

TAG36H11_COUNT = 587
# official corner k (TL, TR, BR, BL) is OpenCV's corner OFFICIAL_FROM_OPENCV_CORNER[k]
OFFICIAL_FROM_OPENCV_CORNER: tuple[int, int, int, int] = (2, 3, 0, 1)


def official_tag_image(tag_id: int, cell_px: int, *, quiet_cells: int = 1) -> npt.NDArray[np.uint8]:
    """The official 36h11 tag ``tag_id`` as a mono8 image (0 black, 255 white).

    Shape ((8 + 2 quiet_cells) cell_px,) * 2: the 8x8-cell black-bordered tag and ``quiet_cells``
    of white around it. The image's top row is the printed tag's top edge.
    """
    if not 0 <= tag_id < TAG36H11_COUNT:
        raise ValueError(f"tag36h11 id must be in [0, {TAG36H11_COUNT - 1}], got {tag_id}")
    if cell_px < 1 or quiet_cells < 0:
        raise ValueError(f"cell_px must be >= 1 and quiet_cells >= 0, got {cell_px}, {quiet_cells}")
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    marker = cv2.aruco.generateImageMarker(dictionary, tag_id, 8 * cell_px)
    official = np.ascontiguousarray(np.rot90(marker, 2))
    pad = quiet_cells * cell_px
    return np.pad(official, pad, mode="constant", constant_values=255).astype(np.uint8)


def tag_corners_pad_m(size_m: float, x_m: float, y_m: float) -> npt.NDArray[np.float64]:
    """The black square's corners (4, 3) in the pad frame, official order TL, TR, BR, BL.

    The printed tag's top edge faces pad +x (forward), its right edge pad +y (starboard); z = 0.
    """
    h = 0.5 * size_m
    return np.array(
        [
            [x_m + h, y_m - h, 0.0],
            [x_m + h, y_m + h, 0.0],
            [x_m - h, y_m + h, 0.0],
            [x_m - h, y_m - h, 0.0],
        ]
    )
