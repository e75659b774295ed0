"""`zerotilt camera check`: how well a real camera sees the pad, before a flight.

The check runs the flight's own vision step (:func:`~companion.core.vision.pipeline.process_frame`
with the configured camera model and pad) on a camera source and reports, live and at the end:

* the frame rate the source delivers and how many frames the check had to skip (it always works
  on the newest frame, as the app does, so a slow computer shows as skipped frames, not as a
  growing queue);
* the detection rate: frames with an accepted pad pose, and the commonest reasons for the rest;
* the latency from capture to detection for device cameras (``capture`` = arrival minus
  ``camera.latency_s``), or from delivery to detection for files and sockets, whose capture
  stamps are not on this computer's clock;
* the pad pose: range and the angle between the camera axis and the pad's normal.

:class:`CheckStats` is the pure accumulator; :func:`run_check` is the asyncio loop around it.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections import Counter
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from companion.core.vision.detect import TagDetector
from companion.core.vision.pipeline import TrackState, VisionContext, process_frame
from companion.core.vision.pose import PoseEstimate
from companion.io.camera import CameraError

__all__ = ["CheckStats", "CheckSummary", "FrameLike", "FrameResult", "format_summary", "run_check"]


class FrameLike(Protocol):
    """What the check needs of a camera message: an image and its capture time."""

    @property
    def t_capture_s(self) -> float: ...

    @property
    def image(self) -> npt.NDArray[np.uint8]: ...


@dataclass(frozen=True, kw_only=True)
class FrameResult:
    """One processed frame: clock readings (s) and what the vision step made of it."""

    t_capture_s: float
    t_delivered_s: float
    t_done_s: float
    reason: str  # "" for an accepted pose, else the rejection reason
    n_tags: int = 0
    range_m: float = math.nan
    off_axis_deg: float = math.nan


@dataclass(frozen=True, kw_only=True)
class CheckSummary:
    frames_delivered: int
    frames_processed: int
    frames_skipped: int
    frames_detected: int
    span_s: float
    fps: float
    detection_rate: float  # of processed frames
    latency_kind: str  # "capture" or "delivery"
    latency_p50_ms: float
    latency_p95_ms: float
    latency_max_ms: float
    reasons: tuple[tuple[str, int], ...]
    last_range_m: float
    last_off_axis_deg: float
    last_n_tags: int
    stopped: str


@dataclass
class CheckStats:
    """Accumulates :class:`FrameResult`; ``capture_latency`` says whether capture stamps are on the
    checking computer's clock (device cameras) or only delivery times are (files, sockets)."""

    capture_latency: bool
    delivered: int = 0
    skipped: int = 0
    results: list[FrameResult] = field(default_factory=list)
    first_delivery_s: float = math.nan
    last_delivery_s: float = math.nan
    stopped: str = ""  # why the camera stopped delivering, if it did

    def delivery(self, t_s: float) -> None:
        if self.delivered == 0:
            self.first_delivery_s = t_s
        self.delivered += 1
        self.last_delivery_s = t_s

    def add(self, result: FrameResult) -> None:
        self.results.append(result)

    def summary(self) -> CheckSummary:
        done = self.results
        detected = [r for r in done if not r.reason]
        if self.capture_latency:
            lat = np.array([r.t_done_s - r.t_capture_s for r in done])
        else:
            lat = np.array([r.t_done_s - r.t_delivered_s for r in done])
        span = self.last_delivery_s - self.first_delivery_s if self.delivered > 1 else 0.0
        last = detected[-1] if detected else None

        def pct(q: float) -> float:
            return float(np.percentile(lat, q) * 1000.0) if lat.size else math.nan

        return CheckSummary(
            frames_delivered=self.delivered,
            frames_processed=len(done),
            frames_skipped=self.skipped,
            frames_detected=len(detected),
            span_s=span,
            fps=(self.delivered - 1) / span if span > 0 else math.nan,
            detection_rate=len(detected) / len(done) if done else math.nan,
            latency_kind="capture" if self.capture_latency else "delivery",
            latency_p50_ms=pct(50),
            latency_p95_ms=pct(95),
            latency_max_ms=float(lat.max() * 1000.0) if lat.size else math.nan,
            reasons=tuple(Counter(r.reason for r in done if r.reason).most_common(3)),
            last_range_m=last.range_m if last else math.nan,
            last_off_axis_deg=last.off_axis_deg if last else math.nan,
            last_n_tags=last.n_tags if last else 0,
            stopped=self.stopped,
        )


def format_summary(s: CheckSummary) -> str:
    """One line for the operator (the live display and the closing line)."""
    pose = (
        f"pad {s.last_range_m:.2f} m, {s.last_off_axis_deg:.1f} deg off axis, {s.last_n_tags} tags"
        if s.frames_detected
        else "pad not seen"
    )
    why = ", ".join(f"{r} {n}" for r, n in s.reasons)
    return (
        f"{s.span_s:6.1f} s  {s.frames_delivered} frames ({s.fps:.1f} fps, {s.frames_skipped} skipped)  "
        f"detected {100.0 * s.detection_rate:.1f} % of {s.frames_processed}  "
        f"{s.latency_kind}->detection p50 {s.latency_p50_ms:.0f} ms p95 {s.latency_p95_ms:.0f} ms "
        f"max {s.latency_max_ms:.0f} ms  {pose}" + (f"  rejected: {why}" if why else "")
    )


def _result(frame: FrameLike, t_delivered_s: float, t_done_s: float, outcome: object) -> FrameResult:
    if isinstance(outcome, PoseEstimate):
        r = outcome.r_cam_pad
        return FrameResult(
            t_capture_s=frame.t_capture_s,
            t_delivered_s=t_delivered_s,
            t_done_s=t_done_s,
            reason="",
            n_tags=outcome.pose.n_tags,
            range_m=float(np.linalg.norm(outcome.t_cam_pad_m)),
            off_axis_deg=math.degrees(math.acos(max(-1.0, min(1.0, abs(float(r[2, 2])))))),
        )
    reason = getattr(outcome, "reason", "rejected")
    return FrameResult(
        t_capture_s=frame.t_capture_s, t_delivered_s=t_delivered_s, t_done_s=t_done_s, reason=str(reason)
    )


class _Newest:
    """Keeps only the newest delivered frame (older ones are counted as skipped in ``stats``), or,
    with ``every_frame`` (recordings, which wait for the reader), hands over each frame in turn."""

    def __init__(self, stats: CheckStats, clock: Callable[[], float], *, every_frame: bool) -> None:
        self.stats = stats
        self.clock = clock
        self.every_frame = every_frame
        self.frame: tuple[FrameLike, float] | None = None
        self.ready = asyncio.Event()
        self.taken = asyncio.Event()
        self.ended = False

    async def intake(self, frames: AsyncIterator[FrameLike]) -> None:
        try:
            async for frame in frames:
                now = self.clock()
                self.stats.delivery(now)
                if self.frame is not None:
                    self.stats.skipped += 1
                self.frame = (frame, now)
                self.ready.set()
                if self.every_frame:
                    self.taken.clear()
                    await self.taken.wait()
        except CameraError as err:  # end of a file, a closed socket, a camera that stopped
            self.stats.stopped = str(err)
        finally:
            self.ended = True
            self.ready.set()

    async def take(self) -> tuple[FrameLike, float] | None:
        """The newest frame and its delivery time; None once the source has ended."""
        while self.frame is None:
            if self.ended:
                return None
            self.ready.clear()
            await self.ready.wait()
        frame, self.frame = self.frame, None
        self.taken.set()
        return frame


async def run_check(
    frames: AsyncIterator[FrameLike],
    ctx: VisionContext,
    *,
    clock: Callable[[], float],
    capture_latency: bool,
    every_frame: bool = False,
    max_frames: int | None = None,
    duration_s: float | None = None,
    report_every_s: float = 1.0,
    report: Callable[[CheckSummary], None] | None = None,
) -> CheckSummary:
    """Process the newest frame of ``frames`` (each frame with ``every_frame``, for recordings)
    until it ends, ``max_frames`` were processed or
    ``duration_s`` passed; ``report`` gets a summary about every ``report_every_s``. A camera that
    stops (:class:`~companion.io.camera.CameraError`) ends the check; the summary's ``stopped``
    says why."""
    stats = CheckStats(capture_latency=capture_latency)
    newest = _Newest(stats, clock, every_frame=every_frame)
    detector = TagDetector(ctx.detector_settings)
    track = TrackState()
    t_start = clock()
    next_report = t_start + report_every_s
    task = asyncio.create_task(newest.intake(frames), name="camera-check-intake")
    try:
        while (got := await newest.take()) is not None:
            frame, t_delivered = got
            step = await asyncio.to_thread(
                process_frame, frame.image, frame.t_capture_s, track, ctx, detector
            )
            track = step.state
            now = clock()
            stats.add(_result(frame, t_delivered, now, step.outcome))
            if report is not None and now >= next_report:
                report(stats.summary())
                next_report = now + report_every_s
            if max_frames is not None and len(stats.results) >= max_frames:
                break
            if duration_s is not None and now - t_start >= duration_s:
                break
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
    return stats.summary()
