"""Camera calibration from views of a ChArUco board or a chessboard, into a ROS camera_info.

The board is a :class:`BoardSpec`: ``charuco`` (OpenCV ``CharucoBoard``, markers from
``DICT_5X5_100`` so they are never mistaken for the pad's 36h11 tags; partly visible boards
still give corners) or ``chessboard`` (inner corners, the whole board must be seen). A view is the
board's corners in one image (:func:`detect_board`); :func:`calibrate` solves the intrinsics from
several views, ``plumb_bob`` with ``cv2.calibrateCamera`` or ``equidistant`` with
``cv2.fisheye.calibrate``, and reports the RMS reprojection error in pixels.
:func:`board_image` draws the ChArUco board for printing. Everything here is pure: images in,
numbers out; the CLI reads the images and writes the YAML.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from companion.core.vision.camera_model import DistortionModel, Intrinsics
from companion.kit.errors import CalibrationFailedError

__all__ = [
    "BoardKind",
    "BoardSpec",
    "BoardView",
    "CalibrationResult",
    "board_image",
    "calibrate",
    "detect_board",
]

FloatArray = npt.NDArray[np.float64]
_CHARUCO_DICTIONARY = cv2.aruco.DICT_5X5_100
_MIN_VIEWS = 4
_MIN_CORNERS = 8  # a ChArUco view with fewer corners constrains too little
_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)


class BoardKind(enum.StrEnum):
    CHARUCO = "charuco"
    CHESSBOARD = "chessboard"


@dataclass(frozen=True, kw_only=True)
class BoardSpec:
    """A calibration board: ``squares_x`` x ``squares_y`` squares of ``square_m`` (for ChArUco also
    the marker's edge ``marker_m``); a chessboard's inner corners are (squares - 1) each way."""

    kind: BoardKind = BoardKind.CHARUCO
    squares_x: int = 7
    squares_y: int = 5
    square_m: float = 0.04
    marker_m: float = 0.03

    def __post_init__(self) -> None:
        if self.squares_x < 3 or self.squares_y < 3:
            raise CalibrationFailedError(
                f"a board needs at least 3 x 3 squares, got {self.squares_x} x {self.squares_y}"
            )
        if not (math.isfinite(self.square_m) and self.square_m > 0):
            raise CalibrationFailedError(f"square size must be > 0 m, got {self.square_m}")
        if self.kind is BoardKind.CHARUCO and not 0 < self.marker_m < self.square_m:
            raise CalibrationFailedError(
                f"a ChArUco marker ({self.marker_m} m) must be smaller than its square ({self.square_m} m)"
            )

    def charuco(self) -> cv2.aruco.CharucoBoard:
        dictionary = cv2.aruco.getPredefinedDictionary(_CHARUCO_DICTIONARY)
        return cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary
        )

    def chessboard_corners_m(self) -> FloatArray:
        """Inner corners (n, 3) on the board plane, row by row as ``findChessboardCorners`` orders them."""
        nx, ny = self.squares_x - 1, self.squares_y - 1
        grid = np.mgrid[0:nx, 0:ny].T.reshape(-1, 2) * self.square_m
        return np.column_stack([grid, np.zeros(len(grid))]).astype(np.float64)


@dataclass(frozen=True, kw_only=True)
class BoardView:
    """The board's corners seen in one image: board points (n, 3) m and image points (n, 2) px."""

    obj_m: FloatArray
    img_px: FloatArray


@dataclass(frozen=True, kw_only=True)
class CalibrationResult:
    intrinsics: Intrinsics
    rms_px: float  # RMS reprojection error over every corner of every view
    n_views: int
    n_corners: int


def _mono(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    if image.ndim == 3:
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), dtype=np.uint8)
    return image


def detect_board(image: npt.NDArray[np.uint8], board: BoardSpec) -> BoardView | None:
    """The board's corners in ``image`` (mono8 or BGR8), or None when too little of it is seen."""
    gray = _mono(image)
    if board.kind is BoardKind.CHARUCO:
        corners, ids, _mc, _mi = cv2.aruco.CharucoDetector(board.charuco()).detectBoard(gray)
        if corners is None or ids is None or len(ids) < _MIN_CORNERS:
            return None
        corners = cv2.cornerSubPix(
            gray, np.asarray(corners, np.float32).reshape(-1, 1, 2), (4, 4), (-1, -1), _SUBPIX
        )
        charuco: Any = board.charuco()  # its stub wants a sequence where detectBoard gives an array
        obj, img = charuco.matchImagePoints(corners, ids)
        return BoardView(
            obj_m=np.asarray(obj, np.float64).reshape(-1, 3),
            img_px=np.asarray(img, np.float64).reshape(-1, 2),
        )
    pattern = (board.squares_x - 1, board.squares_y - 1)
    found, corners = cv2.findChessboardCorners(gray, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH)
    if not found:
        return None
    refined = cv2.cornerSubPix(gray, np.asarray(corners, np.float32), (5, 5), (-1, -1), _SUBPIX)
    return BoardView(
        obj_m=board.chessboard_corners_m(), img_px=np.asarray(refined, np.float64).reshape(-1, 2)
    )


def calibrate(
    views: Sequence[BoardView],
    width_px: int,
    height_px: int,
    model: DistortionModel = DistortionModel.PLUMB_BOB,
    *,
    fit_k3: bool = False,
) -> CalibrationResult:
    """Intrinsics from ``views`` of one camera at ``width_px`` x ``height_px``.

    plumb_bob keeps k3 = 0 unless ``fit_k3``: for lenses of ordinary field of view k3 trades off
    against k2 and mostly fits noise at the image's edge; wide lenses want it (or equidistant).

    Raises :class:`CalibrationFailedError` with fewer than 4 views or when the solver fails."""
    if len(views) < _MIN_VIEWS:
        raise CalibrationFailedError(
            f"{len(views)} usable board views; at least {_MIN_VIEWS} are needed (10-30 is good)"
        )
    obj = [v.obj_m.astype(np.float32).reshape(-1, 1, 3) for v in views]
    img = [v.img_px.astype(np.float32).reshape(-1, 1, 2) for v in views]
    size = (width_px, height_px)
    try:
        if model is DistortionModel.EQUIDISTANT:
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-9)
            rms, k, dist, _r, _t = cv2.fisheye.calibrate(
                obj, img, size, np.eye(3), np.zeros(4), flags=flags, criteria=criteria
            )
        else:
            flags = 0 if fit_k3 else cv2.CALIB_FIX_K3
            rms, k, dist, _r, _t = cv2.calibrateCamera(obj, img, size, None, None, flags=flags)
    except cv2.error as err:
        raise CalibrationFailedError(f"the solver failed on {len(views)} views: {err.msg or err}") from err
    k_px: FloatArray = np.asarray(k, np.float64)
    dist = np.asarray(dist, np.float64).ravel()[: 4 if model is DistortionModel.EQUIDISTANT else 5]
    if not (math.isfinite(rms) and np.all(np.isfinite(k_px)) and np.all(np.isfinite(dist))):
        raise CalibrationFailedError(
            "the solver returned non-finite intrinsics; take views covering the whole image"
        )
    intr = Intrinsics(width_px=width_px, height_px=height_px, k=k_px, dist=dist, model=model)
    return CalibrationResult(
        intrinsics=intr, rms_px=float(rms), n_views=len(views), n_corners=sum(len(v.obj_m) for v in views)
    )


def board_image(board: BoardSpec, px_per_square: int = 100) -> npt.NDArray[np.uint8]:
    """The ChArUco board as a mono8 image, exactly ``squares`` x ``px_per_square`` pixels each way
    (no margin), for printing at ``square_m`` per square."""
    if board.kind is not BoardKind.CHARUCO:
        raise CalibrationFailedError(
            "only the ChArUco board is drawn; print any chessboard for --board chessboard"
        )
    w, h = board.squares_x * px_per_square, board.squares_y * px_per_square
    return np.asarray(board.charuco().generateImage((w, h), marginSize=0, borderBits=1), dtype=np.uint8)
