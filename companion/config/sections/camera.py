"""[camera]: the downward camera's intrinsics, distortion and mounting on the drone.

The same section describes the real camera to the vision stage and the simulated camera to the SITL
renderer. Camera frame is OpenCV's: x right, y down (in the image), z along the optical axis.
Nominal mounting looks straight down with the image top towards the drone's nose, i.e.
x_cam = y_body (right), y_cam = -x_body (backwards), z_cam = z_body (down); the mount angles rotate
the camera away from that nominal orientation (see companion.core.vision.geometry).

The default mounting turns the camera -90 deg about the body's down axis, so the image's long side
(1920 px, +-34 deg at f = 1400 px) runs fore-aft and its short side (+-21 deg) across, and the camera
axes are the body axes (x forward = image right, y starboard = image down). The sign matters: with
+90 deg a level drone over a pad heading its way sees the pad rotated by 180 deg, where the Rodrigues
vectors of PnP sit at |r| = pi and their conversion from a matrix loses precision. A drone holding
station in a headwind flies pitched 8-18 deg nose-down, which swings the pad up to 28-47 deg ahead of
the optical axis low over the deck (measured in render campaign traces): the fore-aft axis is where the
field of view runs out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["CameraConfig"]


@dataclass(frozen=True, kw_only=True)
class CameraConfig:
    width_px: int = param(1920, unit="px", min=64, max=8192, description="Image width")
    height_px: int = param(1080, unit="px", min=64, max=8192, description="Image height")
    fx_px: float = param(1400.0, unit="px", min=10.0, max=1e5, description="Focal length along x")
    fy_px: float = param(1400.0, unit="px", min=10.0, max=1e5, description="Focal length along y")
    cx_px: float = param(960.0, unit="px", min=0.0, max=8192.0, description="Principal point x")
    cy_px: float = param(540.0, unit="px", min=0.0, max=8192.0, description="Principal point y")
    distortion: tuple[float, ...] = param(
        (0.0, 0.0, 0.0, 0.0, 0.0),
        unit="-",
        min=-10.0,
        max=10.0,
        length=5,
        description="OpenCV plumb-bob distortion k1, k2, p1, p2, k3",
    )
    mount_pos_body_frd_m: tuple[float, ...] = param(
        (0.0, 0.0, 0.1),
        unit="m",
        min=-2.0,
        max=2.0,
        length=3,
        description="Camera optical centre in the body frame (forward, right, down)",
    )
    mount_rpy_rad: tuple[float, ...] = param(
        (0.0, 0.0, -math.pi / 2.0),
        unit="rad",
        min=-3.2,
        max=3.2,
        length=3,
        description=(
            "Z-Y-X rotation in body axes applied on top of the nominal straight-down mounting: "
            "R_body_cam = Rzyx(roll, pitch, yaw) @ R_nominal. The default yaw of -90 deg puts the "
            "image's long side fore-aft (camera axes = body axes), the axis a drone pitches along "
            "in a headwind"
        ),
    )
    mount: str = param(
        "fixed",
        unit="-",
        choices=("fixed", "gimbal"),
        description="fixed = the camera tilts with the drone; gimbal = a roll/pitch-stabilised gimbal "
        "reports the camera platform's attitude in GIMBAL_DEVICE_ATTITUDE_STATUS, vision fuses it "
        "(interpolated to each frame's capture time) in place of the drone's roll and pitch, and a "
        "frame without a gimbal report around its capture time is rejected",
    )
    gimbal_max_gap_s: float = param(
        0.1,
        unit="s",
        min=0.005,
        max=2.0,
        description="Longest gap between two gimbal reports that is interpolated across (a frame "
        "within half of it of the nearest report takes that report)",
    )
    latency_s: float = param(
        0.0,
        unit="s",
        min=0.0,
        max=1.0,
        description=(
            "Sensor-to-driver delay of a device camera (frame_url device:...): a frame's capture "
            "time is its arrival time minus this; measure it once per camera and mode (docs/field-tools.md)"
        ),
    )
    camera_info_yaml: str = param(
        "",
        unit="-",
        description=(
            "Path of an optional ROS camera_info YAML (or OpenCV calibration YAML), relative to the "
            "working directory; when set, its size, K and distortion (distortion_model plumb_bob or "
            "equidistant) replace the values above, and a missing or unreadable file stops the run"
        ),
    )
