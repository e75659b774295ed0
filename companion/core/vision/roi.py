"""Where to look in the next frame: a region of interest and a search decimation from the last pose.

The pad's tags (with their quiet zones) are projected with the last accepted pose; the ROI is their
bounding box, grown by a margin for the motion between frames and clipped to the image. The
decimation is chosen so that the largest visible tag still spans ``target_tag_px`` pixels at the
search resolution (corners are refined at full resolution afterwards).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from companion.core.vision.camera_model import Intrinsics, project_px
from companion.core.vision.detect import Roi
from companion.core.vision.pose import PadLayout

__all__ = ["SearchPlan", "plan_search"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True, slots=True)
class SearchPlan:
    """Where and how coarsely to search; ``roi`` None means the full frame."""

    roi: Roi | None
    decimation: int


def plan_search(
    r_cam_pad: FloatArray,
    t_cam_pad_m: FloatArray,
    layout: PadLayout,
    intr: Intrinsics,
    *,
    margin_frac: float,
    margin_px: int,
    target_tag_px: float,
    max_decimation: int,
) -> SearchPlan:
    """ROI and decimation for the next frame from the pose (R (3, 3), t (3,)) of the last one."""
    ids = list(layout.corners_pad_m)
    quads = []
    for i in ids:
        c = layout.centres_pad_m[i]
        quads.append(c + (layout.corners_pad_m[i] - c) * 1.25)  # with the quiet zone
    pts = np.concatenate(quads)  # (4 n, 3)
    cam_pts = pts @ np.asarray(r_cam_pad).T + np.asarray(t_cam_pad_m)
    z = cam_pts[:, 2].reshape(-1, 4)
    in_front = np.all(z > 0.05, axis=1)
    if not np.any(in_front):
        return SearchPlan(roi=None, decimation=1)
    rvec, _ = cv2.Rodrigues(np.asarray(r_cam_pad, dtype=np.float64))
    uv = project_px(intr, pts, rvec, np.asarray(t_cam_pad_m, dtype=np.float64)).reshape(-1, 4, 2)[in_front]
    w, h = intr.width_px, intr.height_px
    lo, hi = uv.min(axis=1), uv.max(axis=1)  # (m, 2) per tag box
    visible = (hi[:, 0] > 0) & (lo[:, 0] < w) & (hi[:, 1] > 0) & (lo[:, 1] < h)
    if not np.any(visible):
        return SearchPlan(roi=None, decimation=1)
    lo_v, hi_v = lo[visible].min(axis=0), hi[visible].max(axis=0)
    size = hi_v - lo_v
    grow = margin_frac * size + margin_px
    x0 = max(0, math.floor(lo_v[0] - grow[0]))
    y0 = max(0, math.floor(lo_v[1] - grow[1]))
    x1 = min(w, math.ceil(hi_v[0] + grow[0]))
    y1 = min(h, math.ceil(hi_v[1] + grow[1]))
    # decimation from the largest tag fully inside the image (its black square: 0.8 of the quad)
    inside = (lo[:, 0] >= 0) & (lo[:, 1] >= 0) & (hi[:, 0] < w) & (hi[:, 1] < h)
    edges = np.linalg.norm(uv - np.roll(uv, 1, axis=1), axis=2).min(axis=1) * 0.8
    largest = float(edges[inside].max()) if np.any(inside) else float(edges[visible].max())
    decimation = int(np.clip(math.floor(largest / target_tag_px), 1, max_decimation))
    if x1 - x0 < 16 or y1 - y0 < 16:
        return SearchPlan(roi=None, decimation=1)
    roi = Roi(x0=x0, y0=y0, x1=x1, y1=y1)
    return SearchPlan(roi=None if roi.area_px >= w * h else roi, decimation=decimation)
