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
