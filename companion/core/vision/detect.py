"""AprilTag 36h11 detection on a mono8 frame, optionally in a region of interest and decimated.

Backends: OpenCV's ``cv2.aruco.ArucoDetector`` (default) and ``pupil_apriltags`` (the AprilTag 3
reference library, when installed). Both report corners in the *official* tag orientation
(top-left, top-right, bottom-right, bottom-left of the printed tag; see
:mod:`companion.core.vision.tags`) in full-frame pixel coordinates with OpenCV's convention
(pixel centres at integer coordinates).

Decimation: the quad search runs on a ``1/decimation`` area-averaged copy (cheap: the cost of
detection scales with the pixel count) and the corners are then refined on the full-resolution
frame, so decimation costs little accuracy.

A :class:`TagDetector` owns OpenCV/AprilTag objects that are not shared between threads: create
one per executor thread (it holds no other state; ``detect`` only adds cached AprilTag detectors).
"""

from __future__ import annotations

import enum
import functools
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from companion.core.vision.errors import RejectReason
from companion.core.vision.tags import OFFICIAL_FROM_OPENCV_CORNER

__all__ = [
    "CornerRefinement",
    "DetectorBackend",
    "DetectorSettings",
    "Roi",
    "TagDetection",
    "TagDetector",
    "apriltag_detector",
    "frame_problem",
]

FloatArray = npt.NDArray[np.float64]
ImageU8 = npt.NDArray[np.uint8]


class DetectorBackend(enum.StrEnum):
    ARUCO = "aruco"
    APRILTAG = "apriltag"  # pupil_apriltags


class CornerRefinement(enum.StrEnum):
    NONE = "none"  # the detector's own quad corners (at the decimated resolution)
    SUBPIX = "subpix"  # cv2.cornerSubPix on the full-resolution frame
    EDGES = "edges"  # fit a line to each edge at full resolution, intersect (see refine_corners_edges)


@dataclass(frozen=True, kw_only=True)
class DetectorSettings:
    backend: DetectorBackend = DetectorBackend.ARUCO
    refinement: CornerRefinement = CornerRefinement.SUBPIX
    adaptive_windows: tuple[int, ...] = (3, 13, 23)  # ArUco adaptive-threshold window sizes, px


@dataclass(frozen=True, kw_only=True, slots=True)
class Roi:
    """A pixel rectangle [x0, x1) x [y0, y1) of the full frame."""

    x0: int
    y0: int
    x1: int
    y1: int

    @property
    def area_px(self) -> int:
        return max(0, self.x1 - self.x0) * max(0, self.y1 - self.y0)


@dataclass(frozen=True, kw_only=True)
class TagDetection:
    """One tag: ``corners_px`` (4, 2), official TL, TR, BR, BL, full-frame pixels."""

    tag_id: int
    corners_px: FloatArray


@functools.cache
def _apriltag_detector_class() -> type[Any]:
    import pupil_apriltags  # optional dependency (dev extra)

    class _OrderedFreeDetector(pupil_apriltags.Detector):  # type: ignore[misc]
        """pupil_apriltags 1.0.4's ``__del__`` frees the tag families before the detector, whose
        own destruction still reads them: after real detections that crashes the process at
        garbage collection (reproduced: 3 of 3 runs of 20 detectors on a rendered 1080p frame).
        This one frees the detector first, then its families, as the AprilTag C examples do."""

        def __del__(self) -> None:
            ptr = getattr(self, "tag_detector_ptr", None)
            if ptr is None:
                return
            self.tag_detector_ptr = None
            self.libc.apriltag_detector_destroy.restype = None
            self.libc.apriltag_detector_destroy(ptr)
            for family, tf in self.tag_families.items():
                destroy = getattr(self.libc, f"{family}_destroy")
                destroy.restype = None
                destroy(tf)

    return _OrderedFreeDetector


def apriltag_detector(**params: Any) -> Any:
    """A ``pupil_apriltags.Detector(**params)`` that frees its C objects in a safe order."""
    return _apriltag_detector_class()(**params)


def frame_problem(  # noqa: PLR0911  (one return per reason)
    image: Any, width_px: int, height_px: int
) -> tuple[RejectReason, str] | None:
    """Why ``image`` cannot be searched for tags, or None when it can.

    Checks type and shape (mono8 (h, w) or BGR8 (h, w, 3)), the configured size, and exposure on a
    1/8-subsampled view (black: 99th percentile < 20; saturated: > 90 % of pixels >= 250;
    truncated: the bottom eighth all zero, as a buffer filled only in part leaves it).
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        kind = type(image).__name__ if not isinstance(image, np.ndarray) else str(image.dtype)
        return RejectReason.TRUNCATED, f"frame must be a uint8 array, got {kind}"
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        return RejectReason.TRUNCATED, f"frame must be (h, w) mono8 or (h, w, 3) BGR, got {image.shape}"
    if image.shape[:2] != (height_px, width_px):
        return (
            RejectReason.WRONG_SIZE,
            f"frame is {image.shape[1]}x{image.shape[0]}, camera is {width_px}x{height_px}",
        )
    view = image[::8, ::8]
    if float(np.percentile(view, 99)) < 20.0:
        return RejectReason.BLACK, f"99th percentile {float(np.percentile(view, 99)):.0f} < 20"
    saturated = float(np.mean(view >= 250))
    if saturated > 0.9:
        return RejectReason.SATURATED, f"{100 * saturated:.0f} % of pixels saturated"
    tail_rows = max(2, view.shape[0] // 8)
    if not np.any(view[-tail_rows:]):
        return RejectReason.TRUNCATED, f"the last {tail_rows * 8} rows are all zero (frame cut short)"
    return None


def _refine_subpix(gray: ImageU8, corners: FloatArray, decimation: int) -> FloatArray:
    """cv2.cornerSubPix per tag with a window scaled to the tag (half a border cell, 2..8 px)."""
    out = corners.copy()
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 20, 0.01)
    for i in range(len(corners)):
        edge = float(np.min(np.linalg.norm(corners[i] - np.roll(corners[i], 1, axis=0), axis=1)))
        win = int(np.clip(round(edge / 16.0), max(2, decimation), 8))
        pts = corners[i].astype(np.float32).reshape(-1, 1, 2)
        cv2.cornerSubPix(gray, pts, (win, win), (-1, -1), criteria)
        out[i] = pts.reshape(4, 2)
    return out


def refine_corners_edges(gray: ImageU8, corners: FloatArray, *, max_move_px: float = 3.0) -> FloatArray:
    """Corners (n, 4, 2) refined by fitting a line to each edge of the black square and intersecting.

    Along each edge, 12 profiles normal to the edge (length +/- one border cell, capped at 6 px)
    are sampled bilinearly; each profile's edge is where the intensity crosses the midpoint of its
    dark and bright ends (unbiased for any symmetric blur). A total-least-squares line through
    those points per edge; neighbouring lines intersect at the refined corner. Tags whose fit is
    degenerate, or whose corners would move more than ``max_move_px``, keep their input corners.
    """
    n = len(corners)
    if n == 0:
        return corners
    n_prof, n_samp = 12, 15
    a = corners  # (n, 4, 2)
    b = np.roll(corners, -1, axis=1)
    edge_vec = b - a
    length = np.linalg.norm(edge_vec, axis=2, keepdims=True)  # (n, 4, 1)
    unit = edge_vec / np.maximum(length, 1e-9)
    # the tag's corners go clockwise in the image (TL, TR, BR, BL): the outward normal of edge
    # a->b is (dy, -dx) rotated accordingly; decide per tag from the signed area
    area = 0.5 * np.sum(a[..., 0] * b[..., 1] - b[..., 0] * a[..., 1], axis=1)  # (n,)
    sign = np.where(area > 0, 1.0, -1.0)[:, None, None]
    normal_out = sign * np.stack([unit[..., 1], -unit[..., 0]], axis=2)
    half = np.clip(length / 16.0, 1.5, 6.0)  # half a border cell
    s = np.linspace(0.15, 0.85, n_prof)[None, None, :, None]  # positions along the edge
    base = a[:, :, None, :] + s * edge_vec[:, :, None, :]  # (n, 4, P, 2)
    off = np.linspace(-1.0, 1.0, n_samp)[None, None, None, :, None] * half[:, :, None, None, :]
    pts = base[:, :, :, None, :] + off * normal_out[:, :, None, None, :]  # (n, 4, P, S, 2)
    mx = pts[..., 0].astype(np.float32).reshape(1, -1)
    my = pts[..., 1].astype(np.float32).reshape(1, -1)
    vals = cv2.remap(gray, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    prof = vals.reshape(n, 4, n_prof, n_samp).astype(np.float64)
    lo = prof[..., :3].mean(axis=-1, keepdims=True)  # inside: black
    hi = prof[..., -3:].mean(axis=-1, keepdims=True)  # outside: white
    contrast = (hi - lo)[..., 0]
    frac = np.clip((prof - lo) / np.maximum(hi - lo, 1e-6), 0.0, 1.0)
    # crossing position: integral of (1 - frac) over the profile counts the dark part's length
    step = 2.0 / (n_samp - 1)
    cross = -1.0 + step * (np.sum(1.0 - frac, axis=-1) - 0.5)  # in units of `half`
    edge_pts = base + (cross[..., None] * half[:, :, None, :]) * normal_out[:, :, None, :]
    w = (contrast > 20.0).astype(np.float64)  # (n, 4, P) usable profiles
    sw = w.sum(axis=2)  # (n, 4)
    mean = np.einsum("nep,nepk->nek", w, edge_pts) / np.maximum(sw, 1.0)[..., None]
    d = edge_pts - mean[:, :, None, :]
    cxx = np.einsum("nep,nep->ne", w, d[..., 0] ** 2)
    cyy = np.einsum("nep,nep->ne", w, d[..., 1] ** 2)
    cxy = np.einsum("nep,nep->ne", w, d[..., 0] * d[..., 1])
    theta = 0.5 * np.arctan2(2.0 * cxy, cxx - cyy)  # principal direction of each edge's points
    direction = np.stack([np.cos(theta), np.sin(theta)], axis=-1)  # (n, 4, 2)
    # corner k = intersection of edge k-1 (ends at k) and edge k (starts at k)
    c1, d1 = np.roll(mean, 1, axis=1), np.roll(direction, 1, axis=1)
    c2, d2 = mean, direction
    det = d2[..., 0] * d1[..., 1] - d1[..., 0] * d2[..., 1]
    rhs = c2 - c1
    t1 = (d2[..., 0] * rhs[..., 1] - d2[..., 1] * rhs[..., 0]) / np.where(np.abs(det) < 1e-3, 1.0, det)
    new = c1 + t1[..., None] * d1
    ok = (
        np.all(sw >= 4.0, axis=1)
        & np.all(np.abs(det) >= 1e-3, axis=1)
        & np.all(np.abs(new - corners).max(axis=2) < max_move_px, axis=1)
    )
    return np.where(ok[:, None, None], new, corners)


class TagDetector:
    """36h11 detector for one thread. ``detect`` returns detections of any id (filter by layout)."""

    def __init__(self, settings: DetectorSettings | None = None) -> None:
        self.settings = settings or DetectorSettings()
        self._aruco: Any = None
        self._apriltag: Any = None
        self._apriltag_by_decimation: dict[int, Any] = {}
        if self.settings.backend == DetectorBackend.ARUCO:
            params = cv2.aruco.DetectorParameters()
            wins = self.settings.adaptive_windows
            params.adaptiveThreshWinSizeMin = wins[0]
            params.adaptiveThreshWinSizeMax = wins[-1]
            params.adaptiveThreshWinSizeStep = max(1, wins[1] - wins[0]) if len(wins) > 1 else 1
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
            dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
            self._aruco = cv2.aruco.ArucoDetector(dictionary, params)
        else:
            import pupil_apriltags  # optional dependency (dev extra)

            self._apriltag = pupil_apriltags

    def _quads(self, img: ImageU8, decimation: int) -> tuple[list[int], FloatArray]:
        """(ids, corners (n, 4, 2) official order) at ``img``'s own resolution, pixel centres."""
        if self._aruco is not None:
            small: ImageU8 = img
            if decimation > 1:
                h, w = img.shape
                small = np.asarray(
                    cv2.resize(img, (w // decimation, h // decimation), interpolation=cv2.INTER_AREA),
                    dtype=np.uint8,
                )
            corners, ids, _ = self._aruco.detectMarkers(small)
            if ids is None or len(ids) == 0:
                return [], np.zeros((0, 4, 2))
            c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)[:, list(OFFICIAL_FROM_OPENCV_CORNER)]
            if decimation > 1:
                c = (c + 0.5) * decimation - 0.5
            return [int(i) for i in np.asarray(ids).ravel()], c
        det = self._apriltag_by_decimation.get(decimation)
        if det is None:  # one per decimation, built on first use (AprilTag fixes it at construction)
            det = apriltag_detector(
                families="tag36h11", nthreads=1, quad_decimate=float(decimation), refine_edges=1
            )
            self._apriltag_by_decimation[decimation] = det
        found = det.detect(np.ascontiguousarray(img))
        if not found:
            return [], np.zeros((0, 4, 2))
        # pupil: BL, BR, TR, TL with pixel corners at integers -> official TL, TR, BR, BL, centres
        c = np.array([np.asarray(d.corners, dtype=np.float64)[[3, 2, 1, 0]] for d in found]) - 0.5
        return [int(d.tag_id) for d in found], c

    def detect(self, image: ImageU8, *, roi: Roi | None = None, decimation: int = 1) -> list[TagDetection]:
        """Tags in ``image`` (mono8 or BGR8), searched in ``roi`` (full frame when None).

        ``decimation`` >= 1 divides the search resolution; corners are refined at full
        resolution per ``settings.refinement``. Never raises on image content.
        """
        gray: ImageU8 = (
            image if image.ndim == 2 else np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), np.uint8)
        )
        h, w = gray.shape
        x0, y0, x1, y1 = (
            (0, 0, w, h) if roi is None else (max(0, roi.x0), max(0, roi.y0), min(w, roi.x1), min(h, roi.y1))
        )
        if x1 - x0 < 16 or y1 - y0 < 16:
            return []
        d = max(1, int(decimation))
        # a whole number of d x d blocks: the decimated search is then an exact block average (and
        # corners map back by (c + 0.5) d - 0.5 exactly); a fractional scale costs INTER_AREA ~50x
        x1 -= (x1 - x0) % d
        y1 -= (y1 - y0) % d
        sub = gray[y0:y1, x0:x1]
        ids, corners = self._quads(sub, d)
        if not ids:
            return []
        corners = corners + np.array([x0, y0], dtype=np.float64)
        refinement = self.settings.refinement
        if refinement == CornerRefinement.SUBPIX:
            corners = _refine_subpix(gray, corners, decimation)
        elif refinement == CornerRefinement.EDGES:
            corners = refine_corners_edges(gray, corners, max_move_px=1.5 * decimation + 1.5)
        return [TagDetection(tag_id=i, corners_px=c) for i, c in zip(ids, corners, strict=True)]
