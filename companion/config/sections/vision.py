"""[vision]: AprilTag detection, the pad's tag layout, pose and deck pose in the world frame."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param, table_list

__all__ = ["PadTag", "VisionConfig"]


@dataclass(frozen=True, kw_only=True)
class PadTag:
    """One AprilTag on the landing pad. Pad frame: origin at the pad centre, x forward (bow),
    y starboard, z down into the deck; the tag's centre at (x_m, y_m, 0), its edges along x and y."""

    tag_id: int = param(0, unit="-", min=0, max=586, description="Tag id in the 36h11 family")
    size_m: float = param(
        0.8, unit="m", min=0.01, max=5.0, description="Edge length of the tag's black border square"
    )
    x_m: float = param(0.0, unit="m", min=-5.0, max=5.0, description="Tag centre, pad x (forward)")
    y_m: float = param(0.0, unit="m", min=-5.0, max=5.0, description="Tag centre, pad y (starboard)")


@dataclass(frozen=True, kw_only=True)
class VisionConfig:
    tag_family: str = param(
        "tag36h11", unit="-", choices=("tag36h11",), description="AprilTag family printed on the pad"
    )
    frame_rate_hz: float = param(30.0, unit="Hz", min=1.0, max=240.0, description="Nominal camera frame rate")
    pad_size_m: float = param(2.0, unit="m", min=0.2, max=20.0, description="Edge of the square landing pad")
    detector: str = param(
        "aruco",
        unit="-",
        choices=("aruco", "apriltag"),
        description="Tag detector: OpenCV ArucoDetector, or pupil-apriltags (AprilTag 3) when installed",
    )
    corner_refinement: str = param(
        "edges",
        unit="-",
        choices=("none", "subpix", "edges"),
        description="Corner refinement at full resolution: none, cv2.cornerSubPix, or edge-line fits",
    )
    search_decimation: int = param(
        2, unit="-", min=1, max=4, description="Decimation of the full-frame search when no pad is tracked"
    )
    max_decimation: int = param(4, unit="-", min=1, max=8, description="Largest decimation of an ROI search")
    roi_target_tag_px: float = param(
        40.0,
        unit="px",
        min=10.0,
        max=500.0,
        description="ROI search decimates until the largest tag spans about this many pixels",
    )
    roi_margin_frac: float = param(
        0.25, unit="-", min=0.0, max=5.0, description="ROI grows by this fraction of the pad's image size"
    )
    roi_margin_px: int = param(32, unit="px", min=0, max=2000, description="ROI grows by this many pixels")
    track_timeout_s: float = param(
        0.5, unit="s", min=0.0, max=10.0, description="After this long without a pose, search the full frame"
    )
    max_reproj_px: float = param(
        3.0, unit="px", min=0.1, max=50.0, description="Reject a pose whose RMS reprojection error is larger"
    )
    ambiguity_ratio: float = param(
        1.5,
        unit="-",
        min=1.0,
        max=10.0,
        description="IPPE solutions whose errors are within this ratio are resolved by the previous pose",
    )
    jump_speed_m_s: float = param(
        8.0, unit="m/s", min=0.1, max=100.0, description="Largest plausible pad speed in the camera frame"
    )
    jump_rate_rad_s: float = param(
        4.0, unit="rad/s", min=0.1, max=100.0, description="Largest plausible pad rotation rate in the camera"
    )
    jump_range_frac: float = param(
        0.08,
        unit="-",
        min=0.0,
        max=1.0,
        description="Pose-jump tolerance grows by this fraction of the range (depth noise grows with it)",
    )
    jump_base_m: float = param(
        0.15, unit="m", min=0.0, max=10.0, description="Pose-jump tolerance at zero time"
    )
    jump_base_rad: float = param(
        0.15, unit="rad", min=0.0, max=3.2, description="Rotation-jump tolerance at zero time"
    )
    relock_frames: int = param(
        3,
        unit="-",
        min=1,
        max=100,
        description="Consecutive consistent 'jumped' poses that re-lock the track",
    )
    attitude_noise_rad: float = param(
        0.003, unit="rad", min=0.0, max=1.0, description="1-sigma error of the autopilot's attitude estimate"
    )
    telemetry_max_gap_s: float = param(
        0.1, unit="s", min=0.001, max=5.0, description="Largest telemetry gap to interpolate across"
    )
    telemetry_max_extrapolation_s: float = param(
        0.02, unit="s", min=0.0, max=1.0, description="Largest extrapolation past the newest telemetry sample"
    )
    pad_tags: tuple[PadTag, ...] = table_list(
        (
            # Four 0.5 m tags on the axes: seen from 1.4 m up to beyond 15 m.
            PadTag(tag_id=0, size_m=0.5, x_m=0.62, y_m=0.0),
            PadTag(tag_id=1, size_m=0.5, x_m=0.0, y_m=0.62),
            PadTag(tag_id=2, size_m=0.5, x_m=-0.62, y_m=0.0),
            PadTag(tag_id=3, size_m=0.5, x_m=0.0, y_m=-0.62),
            # Four 0.2 m tags on the diagonals: from 0.6 m up to ~14 m.
            PadTag(tag_id=4, size_m=0.2, x_m=0.2, y_m=0.2),
            PadTag(tag_id=5, size_m=0.2, x_m=-0.2, y_m=0.2),
            PadTag(tag_id=6, size_m=0.2, x_m=-0.2, y_m=-0.2),
            PadTag(tag_id=7, size_m=0.2, x_m=0.2, y_m=-0.2),
            # Four 0.1 m tags on the axes near the centre: from 0.3 m up to ~5 m, bridging the tiers.
            PadTag(tag_id=12, size_m=0.1, x_m=0.17, y_m=0.0),
            PadTag(tag_id=13, size_m=0.1, x_m=0.0, y_m=0.17),
            PadTag(tag_id=14, size_m=0.1, x_m=-0.17, y_m=0.0),
            PadTag(tag_id=15, size_m=0.1, x_m=0.0, y_m=-0.17),
            # A 2x2 cluster of 0.06 m tags around the pad centre: touchdown (0.3 m) up to ~4 m.
            PadTag(tag_id=8, size_m=0.06, x_m=0.04, y_m=0.04),
            PadTag(tag_id=9, size_m=0.06, x_m=-0.04, y_m=0.04),
            PadTag(tag_id=10, size_m=0.06, x_m=-0.04, y_m=-0.04),
            PadTag(tag_id=11, size_m=0.06, x_m=0.04, y_m=-0.04),
        ),
        description=(
            "Tags printed on the pad, official 36h11 orientation with the tag image's top towards pad +x; "
            "each tag needs one cell of white around its black border"
        ),
    )
