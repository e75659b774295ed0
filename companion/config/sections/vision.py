"""[vision]: camera model, AprilTag detection, pose and deck pose in the world frame."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["VisionConfig"]


@dataclass(frozen=True, kw_only=True)
class VisionConfig:
    tag_family: str = param(
        "tag36h11", unit="-", choices=("tag36h11",), description="AprilTag family printed on the pad"
    )
    frame_rate_hz: float = param(30.0, unit="Hz", min=1.0, max=240.0, description="Nominal camera frame rate")
