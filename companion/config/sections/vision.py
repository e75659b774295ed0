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
            PadTag(tag_id=0, size_m=0.8, x_m=0.45, y_m=0.0),
            PadTag(tag_id=1, size_m=0.15, x_m=-0.2, y_m=0.0),
        ),
        description="Tags printed on the pad (provisional layout; the vision issue designs the final one)",
    )
