"""One frame in, one pad pose (or a typed rejection) out: the vision step function.

Pure apart from the :class:`~companion.core.vision.detect.TagDetector`, whose OpenCV objects the
caller owns (one per executor thread). The tracking state is an immutable :class:`TrackState`
passed in and returned::

    ctx = make_context(cfg.camera, cfg.vision)
    detector = TagDetector(ctx.detector_settings)        # in the executor thread
    state = TrackState()
    step = process_frame(image, t_capture_s, state, ctx, detector)
    state = step.state
    if isinstance(step.outcome, PoseEstimate):
        uav = interpolate_uav_state(telemetry, step.outcome.pose.t_s)   # may be a rejection
        obs = deck_observation(step.outcome.pose, uav, cfg.camera,
                               cov_rvec_tvec=step.outcome.cov_rvec_tvec)

Steps: frame checks (size, type, exposure) -> search in the ROI predicted from the last pose at
the decimation it suggests, or the full frame at ``search_decimation`` when not tracking; an empty
ROI search falls back to the full frame (counted in ``fell_back``) -> joint PnP with the last pose
as the ambiguity prior -> pose-jump gate (a jump repeated ``relock_frames`` times re-locks).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import VisionConfig
from companion.core.vision.camera_model import Intrinsics, intrinsics_from_config
from companion.core.vision.detect import (
    CornerRefinement,
    DetectorBackend,
    DetectorSettings,
    TagDetector,
    frame_problem,
)
from companion.core.vision.errors import RejectReason, VisionRejection
from companion.core.vision.pose import (
    PadLayout,
    PoseEstimate,
    layout_from_config,
    rotation_angle_rad,
    solve_pad_pose,
)
from companion.core.vision.roi import SearchPlan, plan_search

__all__ = ["FrameStep", "TrackState", "VisionContext", "make_context", "process_frame"]

ImageU8 = npt.NDArray[np.uint8]


@dataclass(frozen=True, kw_only=True)
class VisionContext:
    """Everything constant across frames: layout, intrinsics, settings."""

    layout: PadLayout
    intrinsics: Intrinsics
    vision: VisionConfig
    detector_settings: DetectorSettings


def make_context(
    cam: CameraConfig, vision: VisionConfig, intrinsics: Intrinsics | None = None
) -> VisionContext:
    """Build the context once (``intrinsics`` from a camera_info file replace ``[camera]``'s)."""
    settings = DetectorSettings(
        backend=DetectorBackend(vision.detector), refinement=CornerRefinement(vision.corner_refinement)
    )
    return VisionContext(
        layout=layout_from_config(vision),
        intrinsics=intrinsics or intrinsics_from_config(cam),
        vision=vision,
        detector_settings=settings,
    )


@dataclass(frozen=True, kw_only=True)
class TrackState:
    """What the next frame needs from the previous ones."""

    last: PoseEstimate | None = None
    plan: SearchPlan | None = None  # where to search next; None: full frame
    jump_streak: int = 0
    pending: PoseEstimate | None = None  # the last rejected jump, to test the next one against


@dataclass(frozen=True, kw_only=True)
class FrameStep:
    """The outcome of one frame and the state for the next."""

    state: TrackState
    outcome: PoseEstimate | VisionRejection
    searched_roi: bool  # the first search was an ROI
    fell_back: bool  # the ROI search found nothing and the full frame was searched
    unknown_ids: tuple[int, ...] = ()


def _is_tracking(state: TrackState, t_s: float, timeout_s: float) -> bool:
    return state.last is not None and 0.0 <= t_s - state.last.pose.t_s <= timeout_s


def _jumped(a: PoseEstimate, b: PoseEstimate, v: VisionConfig) -> str:
    dt = max(0.0, b.pose.t_s - a.pose.t_s)
    dpos = float(np.linalg.norm(b.t_cam_pad_m - a.t_cam_pad_m))
    dang = rotation_angle_rad(np.asarray(a.pose.rvec_cam_pad), np.asarray(b.pose.rvec_cam_pad))
    range_m = float(np.linalg.norm(a.t_cam_pad_m))
    lim_pos = v.jump_base_m + v.jump_speed_m_s * dt + v.jump_range_frac * range_m
    lim_ang = v.jump_base_rad + v.jump_rate_rad_s * dt
    if dpos > lim_pos:
        return f"moved {dpos:.2f} m in {dt * 1e3:.0f} ms (limit {lim_pos:.2f} m)"
    if dang > lim_ang:
        return (
            f"turned {math.degrees(dang):.1f} deg in {dt * 1e3:.0f} ms "
            f"(limit {math.degrees(lim_ang):.1f} deg)"
        )
    return ""


def process_frame(
    image: ImageU8, t_s: float, state: TrackState, ctx: VisionContext, detector: TagDetector
) -> FrameStep:
    """Detect the pad in one frame captured at ``t_s``; never raises on frame content."""
    v = ctx.vision
    intr = ctx.intrinsics
    problem = frame_problem(image, intr.width_px, intr.height_px)
    if problem is not None:
        reason, detail = problem
        return FrameStep(
            state=state,
            outcome=VisionRejection(t_s=t_s, reason=reason, detail=detail),
            searched_roi=False,
            fell_back=False,
        )
    tracking = _is_tracking(state, t_s, v.track_timeout_s)
    full = SearchPlan(roi=None, decimation=v.search_decimation)
    plan = state.plan if tracking and state.plan is not None else full
    dets = detector.detect(image, roi=plan.roi, decimation=plan.decimation)
    known = [d for d in dets if d.tag_id in ctx.layout.corners_pad_m]
    fell_back = False
    if not known and plan != full:
        fell_back = True
        dets = detector.detect(image, roi=None, decimation=v.search_decimation)
    unknown = tuple(sorted({d.tag_id for d in dets if d.tag_id not in ctx.layout.corners_pad_m}))
    prior = np.asarray(state.last.pose.rvec_cam_pad) if tracking and state.last is not None else None
    est = solve_pad_pose(
        dets,
        ctx.layout,
        intr,
        t_s=t_s,
        prior_rvec=prior,
        ambiguity_ratio=v.ambiguity_ratio,
        max_reproj_px=v.max_reproj_px,
    )
    searched_roi = plan.roi is not None
    if isinstance(est, VisionRejection):
        lost = dataclasses.replace(state, plan=None) if fell_back or not tracking else state
        return FrameStep(
            state=lost, outcome=est, searched_roi=searched_roi, fell_back=fell_back, unknown_ids=unknown
        )
    if tracking and state.last is not None:
        why = _jumped(state.last, est, v)
        if why:
            consistent = state.pending is not None and not _jumped(state.pending, est, v)
            streak = state.jump_streak + 1 if consistent or state.pending is None else 1
            if streak < v.relock_frames:
                new_state = dataclasses.replace(state, jump_streak=streak, pending=est)
                return FrameStep(
                    state=new_state,
                    outcome=VisionRejection(t_s=t_s, reason=RejectReason.POSE_JUMP, detail=why),
                    searched_roi=searched_roi,
                    fell_back=fell_back,
                    unknown_ids=unknown,
                )
    next_plan = plan_search(
        est.r_cam_pad,
        est.t_cam_pad_m,
        ctx.layout,
        intr,
        margin_frac=v.roi_margin_frac,
        margin_px=v.roi_margin_px,
        target_tag_px=v.roi_target_tag_px,
        max_decimation=v.max_decimation,
    )
    return FrameStep(
        state=TrackState(last=est, plan=next_plan),
        outcome=est,
        searched_roi=searched_roi,
        fell_back=fell_back,
        unknown_ids=unknown,
    )
