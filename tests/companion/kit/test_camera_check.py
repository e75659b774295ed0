"""`zerotilt camera check` on recorded video: detection rate, frame rate, latency and pad pose."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.cli import main
from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import VisionConfig
from companion.core.vision.geometry import pad_pose_in_camera
from companion.core.vision.pipeline import make_context
from companion.io.calibration import camera_model_from_config
from companion.io.camera import CameraStoppedError, FileCameraSource
from companion.kit.camera_check import CheckStats, CheckSummary, FrameResult, format_summary, run_check
from sitl_sim.render import PadRenderer

CAM = CameraConfig(width_px=640, height_px=480, fx_px=500.0, fy_px=500.0, cx_px=320.0, cy_px=240.0)
VISION = VisionConfig()


def _frames(n: int, blank_every: int = 0) -> list[np.ndarray]:
    renderer = PadRenderer(CAM, VISION)
    out = []
    for i in range(n):
        r, t = pad_pose_in_camera(
            (0.1 * math.sin(i / 3), 0.05, -4.0 - 0.05 * i),
            (0.02, -0.03, 0.1),
            (0.0, 0.0, 0.0),
            (0.05, 0.0, 0.0),
            CAM,
        )
        img = renderer.render(r, t)
        if blank_every and i % blank_every == 0:
            img = np.full_like(img, 120)
        out.append(img)
    return out


def _check(url_path: Path, **kw: object) -> CheckSummary:
    ctx = make_context(CAM, VISION, camera_model_from_config(CAM))
    source = FileCameraSource(url_path, rate_hz=30.0)
    return asyncio.run(
        run_check(aiter(source), ctx, clock=time.monotonic, capture_latency=False, every_frame=True, **kw)
    )  # type: ignore[arg-type]


def test_recorded_video_is_checked_to_its_end(tmp_path: Path) -> None:
    path = tmp_path / "flight.avi"
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (CAM.width_px, CAM.height_px), False
    )
    assert writer.isOpened()
    for img in _frames(20, blank_every=5):
        writer.write(img)
    writer.release()
    s = _check(path)
    assert s.frames_delivered == 20
    assert (s.frames_processed, s.frames_skipped) == (20, 0)
    assert s.stopped.startswith("end of video")
    assert s.frames_detected == 16, s  # 4 of the 20 frames are blank
    assert dict(s.reasons) == {"no_tags": 4}, s.reasons
    assert 3.5 < s.last_range_m < 5.5
    assert s.latency_kind == "delivery"
    assert 0.0 < s.latency_p50_ms <= s.latency_p95_ms <= s.latency_max_ms
    assert "detected" in format_summary(s)


def test_image_folder_with_a_frame_limit(tmp_path: Path) -> None:
    for i, img in enumerate(_frames(6)):
        cv2.imwrite(str(tmp_path / f"{i:03d}.png"), img)
    s = _check(tmp_path, max_frames=3)
    assert s.frames_processed == 3
    assert s.frames_detected == 3
    assert 0.0 <= s.last_off_axis_deg < 20.0


def test_capture_latency_uses_the_capture_stamps() -> None:
    stats = CheckStats(capture_latency=True)
    for i in range(10):
        stats.delivery(i / 10)
        stats.add(
            FrameResult(t_capture_s=i / 10 - 0.03, t_delivered_s=i / 10, t_done_s=i / 10 + 0.02, reason="")
        )
    s = stats.summary()
    assert s.fps == pytest.approx(10.0)
    assert s.latency_p50_ms == pytest.approx(50.0)
    assert s.detection_rate == 1.0


def test_a_camera_that_never_delivers_reports_nothing_seen() -> None:
    async def silent() -> AsyncIterator[object]:
        raise CameraStoppedError("camera device '/dev/video9' could not be opened")
        yield  # pragma: no cover

    ctx = make_context(CAM, VISION)
    s = asyncio.run(run_check(silent(), ctx, clock=time.monotonic, capture_latency=True))  # type: ignore[arg-type]
    assert s.frames_delivered == 0
    assert math.isnan(s.detection_rate)
    assert "video9" in s.stopped
    assert "pad not seen" in format_summary(s)


def test_cli_checks_a_recorded_video(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "flight.avi"
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (CAM.width_px, CAM.height_px), False
    )
    for img in _frames(8):
        writer.write(img)
    writer.release()
    cfg = tmp_path / "cam.toml"
    cfg.write_text(
        "[camera]\nwidth_px = 640\nheight_px = 480\n"
        "fx_px = 500.0\nfy_px = 500.0\ncx_px = 320.0\ncy_px = 240.0\n"
    )
    assert main(["camera", "check", "--config", str(cfg), "--url", f"file:{path}"]) == 0
    out = capfd.readouterr().out
    assert "8 frames" in out
    assert "detected 100.0 % of 8" in out
    assert "delivery->detection" in out
    assert "end of video" in out
    assert main(["camera", "check", "--config", str(cfg), "--url", "http://camera"]) == 2
    assert "use device:/dev/videoN" in capfd.readouterr().err
