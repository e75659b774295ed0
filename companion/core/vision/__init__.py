"""AprilTag detection, PnP pose, camera model, deck pose in the world frame.

Public API (see each module for details):

* :func:`~companion.core.vision.pipeline.make_context`, :class:`~companion.core.vision.pipeline.TrackState`,
  :func:`~companion.core.vision.pipeline.process_frame` -> :class:`~companion.core.vision.pipeline.FrameStep`
  (outcome: :class:`~companion.core.vision.pose.PoseEstimate` or
  :class:`~companion.core.vision.errors.VisionRejection`);
* :class:`~companion.core.vision.detect.TagDetector` (one per thread);
* :func:`~companion.core.vision.world.interpolate_uav_state`,
  :func:`~companion.core.vision.world.deck_observation`;
* :func:`~companion.core.vision.geometry.pad_pose_in_camera` (true pose from world states, for the SITL);
* :func:`~companion.core.vision.camera_model.parse_camera_info`.
"""

from companion.core.vision.camera_model import (
    Intrinsics,
    apply_camera_info,
    intrinsics_from_config,
    parse_camera_info,
)
from companion.core.vision.detect import TagDetection, TagDetector
from companion.core.vision.errors import RejectReason, VisionError, VisionRejection
from companion.core.vision.geometry import pad_pose_in_camera, pad_pose_in_world
from companion.core.vision.pipeline import FrameStep, TrackState, VisionContext, make_context, process_frame
from companion.core.vision.pose import PoseEstimate
from companion.core.vision.world import deck_observation, interpolate_uav_state

__all__ = [
    "FrameStep",
    "Intrinsics",
    "PoseEstimate",
    "RejectReason",
    "TagDetection",
    "TagDetector",
    "TrackState",
    "VisionContext",
    "VisionError",
    "VisionRejection",
    "apply_camera_info",
    "deck_observation",
    "interpolate_uav_state",
    "intrinsics_from_config",
    "make_context",
    "pad_pose_in_camera",
    "pad_pose_in_world",
    "parse_camera_info",
    "process_frame",
]
