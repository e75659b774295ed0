"""The vision step: bad frames, ROI tracking and its full-frame fallback, the pose-jump gate,
unknown tags, and running in executor threads."""

from __future__ import annotations

import concurrent.futures
import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import PadTag, VisionConfig
from companion.core.vision.detect import TagDetector
from companion.core.vision.errors import RejectReason, VisionRejection
from companion.core.vision.geometry import pad_pose_in_camera
from companion.core.vision.pipeline import TrackState, make_context, process_frame
from companion.core.vision.pose import PoseEstimate
from sitl_sim.render import PadRenderer

CAM = CameraConfig()
VISION = VisionConfig()
CTX = make_context(CAM, VISION)
RENDERER = PadRenderer(CAM, VISION)


def _frame(
    alt_m: float,
    north_m: float = 0.0,
    east_m: float = 0.0,
    deck_roll: float = 0.1,
    renderer: PadRenderer = RENDERER,
) -> np.ndarray:
    r, t = pad_pose_in_camera(
        (north_m, east_m, -alt_m - 0.1), (0.05, -0.05, 0.3), (0.0, 0.0, 0.0), (deck_roll, -0.05, 0.2), CAM
    )
    return renderer.render(r, t)


@pytest.fixture(scope="module")
def detector() -> TagDetector:
    return TagDetector(CTX.detector_settings)


@pytest.mark.parametrize(
    ("image", "reason"),
    [
        (np.zeros((1080, 1920), np.uint8), RejectReason.BLACK),
        (np.full((1080, 1920), 255, np.uint8), RejectReason.SATURATED),
        (np.zeros((480, 640), np.uint8), RejectReason.WRONG_SIZE),
        (np.zeros((1080, 1920), np.float32), RejectReason.TRUNCATED),
        (np.zeros(1920 * 1080 // 2, np.uint8), RejectReason.TRUNCATED),
        (np.zeros((1080, 1920, 4), np.uint8), RejectReason.TRUNCATED),
        (b"not an image", RejectReason.TRUNCATED),
        (
            np.vstack([np.full((900, 1920), 90, np.uint8), np.zeros((180, 1920), np.uint8)]),
            RejectReason.TRUNCATED,
        ),
    ],
)
def test_bad_frames_are_rejected_with_a_reason(
    image: object, reason: RejectReason, detector: TagDetector
) -> None:
    step = process_frame(image, 3.0, TrackState(), CTX, detector)  # type: ignore[arg-type]
    assert isinstance(step.outcome, VisionRejection)
    assert step.outcome.reason == reason
    assert step.outcome.t_s == 3.0


def test_empty_sea_is_no_tags(detector: TagDetector) -> None:
    r, t = pad_pose_in_camera((40.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), CAM)
    step = process_frame(RENDERER.render(r, t), 0.0, TrackState(), CTX, detector)
    assert isinstance(step.outcome, VisionRejection)
    assert step.outcome.reason == RejectReason.NO_TAGS


def test_bgr_frames_work_like_mono(detector: TagDetector) -> None:
    mono = _frame(3.0)
    bgr = np.repeat(mono[:, :, None], 3, axis=2)
    a = process_frame(mono, 0.0, TrackState(), CTX, detector)
    b = process_frame(bgr, 0.0, TrackState(), CTX, detector)
    assert isinstance(a.outcome, PoseEstimate)
    assert isinstance(b.outcome, PoseEstimate)
    np.testing.assert_allclose(a.outcome.pose.t_cam_pad_m, b.outcome.pose.t_cam_pad_m, atol=1e-6)


def test_tracking_searches_an_roi_and_falls_back_to_the_full_frame(detector: TagDetector) -> None:
    first = process_frame(_frame(6.0), 0.0, TrackState(), CTX, detector)
    assert isinstance(first.outcome, PoseEstimate)
    assert not first.searched_roi
    plan = first.state.plan
    assert plan is not None
    assert plan.roi is not None
    assert plan.roi.area_px < 0.5 * CAM.width_px * CAM.height_px
    second = process_frame(_frame(6.0, north_m=0.02), 1 / 30, first.state, CTX, detector)
    assert isinstance(second.outcome, PoseEstimate)
    assert second.searched_roi
    assert not second.fell_back
    # the pad moved out of the ROI (e.g. a dropped stretch of frames): found again on the full frame
    moved = process_frame(_frame(6.0, east_m=3.0), 2 / 30, second.state, CTX, detector)
    assert moved.searched_roi
    assert moved.fell_back
    assert not isinstance(moved.outcome, VisionRejection) or moved.outcome.reason == RejectReason.POSE_JUMP


def test_pose_jump_is_rejected_then_relocked(detector: TagDetector) -> None:
    state = process_frame(_frame(4.0), 0.0, TrackState(), CTX, detector).state
    reasons = []
    t = 0.0
    for _ in range(VISION.relock_frames):
        t += 1 / 30
        step = process_frame(_frame(4.0, north_m=1.5), t, state, CTX, detector)
        state = step.state
        reasons.append(step.outcome.reason if isinstance(step.outcome, VisionRejection) else "pose")
    assert reasons[: VISION.relock_frames - 1] == [RejectReason.POSE_JUMP] * (VISION.relock_frames - 1)
    assert reasons[-1] == "pose"  # consistent new poses re-lock the track


def test_tag_not_in_layout_is_reported(detector: TagDetector) -> None:
    stray = dataclasses.replace(VISION, pad_tags=(PadTag(tag_id=400, size_m=0.5, x_m=0.0, y_m=0.0),))
    step = process_frame(_frame(4.0, renderer=PadRenderer(CAM, stray)), 0.0, TrackState(), CTX, detector)
    assert isinstance(step.outcome, VisionRejection)
    assert step.outcome.reason == RejectReason.UNKNOWN_TAG
    assert step.unknown_ids == (400,)


def test_detection_runs_in_executor_threads_with_one_detector_each() -> None:
    frames = [_frame(alt) for alt in (0.5, 2.0, 8.0, 12.0)]

    def work(img: np.ndarray) -> tuple[float, float, float]:
        det = TagDetector(CTX.detector_settings)
        out = process_frame(img, 0.0, TrackState(), CTX, det).outcome
        assert isinstance(out, PoseEstimate)
        return out.pose.t_cam_pad_m

    serial = [work(f) for f in frames]
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        threaded = list(pool.map(work, frames))
    np.testing.assert_allclose(threaded, serial, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(
    st.sampled_from([(1080, 1920), (1080, 1920, 3), (100, 100), (0, 1920), (1080,)]),
    st.integers(0, 255),
    st.integers(0, 2**16),
)
def test_any_frame_gives_a_pose_or_a_reason_never_an_exception(
    shape: tuple[int, ...], level: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    img = np.clip(rng.normal(level, 30.0, shape), 0, 255).astype(np.uint8)
    step = process_frame(img, 0.0, TrackState(), CTX, TagDetector(CTX.detector_settings))
    assert isinstance(step.outcome, (VisionRejection, PoseEstimate))
