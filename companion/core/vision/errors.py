"""Vision errors (bad configuration or calibration input) and typed rejections (bad frames).

Errors are raised for things a person must fix (a malformed ``camera_info`` file, a layout with a
duplicate tag id). Per-frame problems are not exceptions: they come back as a
:class:`VisionRejection` carrying a :class:`RejectReason` the mission can count.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = [
    "CalibrationError",
    "LayoutError",
    "RejectReason",
    "VisionError",
    "VisionRejection",
]


class VisionError(Exception):
    """Base of all vision errors."""


class CalibrationError(VisionError):
    """Camera intrinsics that cannot be used (unparseable camera_info, wrong matrix shape)."""


class LayoutError(VisionError):
    """A pad layout that cannot be used (duplicate ids, overlapping tags, tags off the pad)."""


class RejectReason(enum.StrEnum):
    """Why a frame or a telemetry lookup gave no observation."""

    WRONG_SIZE = "wrong_size"  # frame shape differs from the configured camera
    TRUNCATED = "truncated"  # frame buffer shorter than its shape, or not uint8 mono/BGR
    BLACK = "black"  # underexposed: nothing can be detected
    SATURATED = "saturated"  # overexposed
    NO_TAGS = "no_tags"  # no tag of the family found
    UNKNOWN_TAG = "unknown_tag"  # only tags whose id is not in the pad layout
    POSE_FAILED = "pose_failed"  # PnP did not converge or gave a non-finite / behind-camera pose
    HIGH_REPROJECTION = "high_reprojection"  # pose does not explain the corners
    POSE_JUMP = "pose_jump"  # pose moved implausibly far from the last accepted one
    TELEMETRY_EMPTY = "telemetry_empty"
    TELEMETRY_BEFORE = "telemetry_before"  # capture time older than the telemetry buffer
    TELEMETRY_AFTER = "telemetry_after"  # capture time newer than the buffer allows extrapolating
    TELEMETRY_GAP = "telemetry_gap"  # samples around the capture time too far apart
    CAMERA_STOPPED = "camera_stopped"  # the source ended or stopped delivering frames


@dataclass(frozen=True, kw_only=True, slots=True)
class VisionRejection:
    """A frame (or telemetry lookup) that produced no observation, and why. ``t_s``: capture time."""

    t_s: float
    reason: RejectReason
    detail: str = ""
