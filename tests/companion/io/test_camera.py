"""Camera sources: socket (SITL wire format), OpenCV device, files; stopped and missing cameras."""

from __future__ import annotations

import asyncio
import threading
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import VisionConfig
from companion.core.records import PadPoseInCamera
from companion.core.vision.geometry import pad_pose_in_camera
from companion.core.vision.pipeline import TrackState, make_context
from companion.core.vision.pose import PoseEstimate
from companion.io.camera import (
    CameraImage,
    CameraOpenError,
    CameraSettings,
    CameraStoppedError,
    DeviceCameraSource,
    FileCameraSource,
    SocketCameraSource,
    TimeBase,
    VisionWorker,
    make_camera_source,
)
from companion.io.errors import LinkUrlError
from companion.io.frame_wire import encode_image, encode_pose
from sitl_sim.render import render_pad_image


async def _collect(source: Any) -> tuple[list[Any], BaseException | None]:
    got: list[Any] = []
    try:
        async for msg in source:
            got.append(msg)
    except (CameraStoppedError, CameraOpenError) as err:
        return got, err
    return got, None


async def test_socket_source_yields_frames_and_poses_then_reports_the_stop() -> None:
    img = np.arange(48 * 64, dtype=np.uint32).reshape(48, 64).astype(np.uint8)
    pose = PadPoseInCamera(
        t_s=2.5, t_cam_pad_m=(0.1, 0.0, 3.0), rvec_cam_pad=(0.0, 0.0, 1.5), n_tags=3, reproj_err_px=0.4
    )
    payload = encode_image(7, 2.0, img) + encode_pose(8, pose) + encode_image(9, 2.1, img)

    async def serve(_r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        for i in range(0, len(payload), 1000):  # arbitrary chunking
            w.write(payload[i : i + 1000])
            await w.drain()
        w.close()

    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    async with server:
        got, err = await _collect(SocketCameraSource("127.0.0.1", port, frame_timeout_s=2.0))
    assert isinstance(err, CameraStoppedError)
    assert "closed" in str(err)
    assert [type(m) for m in got] == [CameraImage, PadPoseInCamera, CameraImage]
    assert got[0].seq == 7
    assert got[0].t_capture_s == 2.0
    np.testing.assert_array_equal(got[0].image, img)
    assert got[1] == pose


async def test_silent_socket_times_out_as_stopped() -> None:
    async def serve(_r: asyncio.StreamReader, w: asyncio.StreamWriter) -> None:
        await asyncio.sleep(5.0)
        w.close()

    server = await asyncio.start_server(serve, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    async with server:
        got, err = await _collect(SocketCameraSource("127.0.0.1", port, frame_timeout_s=0.05))
    assert got == []
    assert isinstance(err, CameraStoppedError)
    assert "no data" in str(err)


async def test_missing_socket_camera_is_an_open_error() -> None:
    server = await asyncio.start_server(lambda r, w: None, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    server.close()
    await server.wait_closed()
    _, err = await _collect(SocketCameraSource("127.0.0.1", port))
    assert isinstance(err, CameraOpenError)
    assert str(port) in str(err)


class _FakeCapture:
    def __init__(self, frames: list[np.ndarray], opened: bool = True) -> None:
        self.frames = frames
        self.opened = opened
        self.released = False

    def isOpened(self) -> bool:  # noqa: N802  (OpenCV's name)
        return self.opened

    def set(self, _prop: int, _value: float) -> bool:
        return True

    def read(self) -> tuple[bool, np.ndarray | None]:
        if not self.frames:
            return False, None
        return True, self.frames.pop(0)

    def release(self) -> None:
        self.released = True


async def test_device_source_converts_to_mono_timestamps_and_stops() -> None:
    bgr = np.zeros((20, 30, 3), np.uint8)
    bgr[..., 2] = 200
    cap = _FakeCapture([bgr, bgr])
    times = iter([10.0, 10.033, 10.066])
    src = DeviceCameraSource(0, clock=lambda: next(times), latency_s=0.01, capture_factory=lambda _d: cap)
    got, err = await _collect(src)
    assert isinstance(err, CameraStoppedError)
    assert [f.t_capture_s for f in got] == pytest.approx([9.99, 10.023])
    assert got[0].image.shape == (20, 30)
    assert got[0].image.dtype == np.uint8
    assert cap.released


async def test_device_that_does_not_open_is_an_open_error() -> None:
    src = DeviceCameraSource(
        "/dev/video9", clock=lambda: 0.0, capture_factory=lambda _d: _FakeCapture([], opened=False)
    )
    _, err = await _collect(src)
    assert isinstance(err, CameraOpenError)
    assert "/dev/video9" in str(err)


async def test_file_source_replays_a_directory_and_skips_unreadable_files(tmp_path: Path) -> None:
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"frame_{i:03d}.png"), np.full((10, 12), 40 * i, np.uint8))
    (tmp_path / "frame_001b.png").write_bytes(b"not a png")
    src = FileCameraSource(tmp_path, rate_hz=20.0, t0_s=1.0)
    got, err = await _collect(src)
    assert isinstance(err, CameraStoppedError)
    assert len(got) == 3
    assert src.skipped == 1
    assert [int(f.image[0, 0]) for f in got] == [0, 40, 80]
    assert got[-1].t_capture_s > got[0].t_capture_s


def test_missing_or_empty_file_camera_is_an_open_error(tmp_path: Path) -> None:
    with pytest.raises(CameraOpenError, match="do not exist"):
        FileCameraSource(tmp_path / "nope")
    with pytest.raises(CameraOpenError, match="no images"):
        FileCameraSource(tmp_path)


async def test_vision_worker_processes_frames_off_the_event_loop() -> None:
    cam, vision = CameraConfig(), VisionConfig()
    r, t = pad_pose_in_camera((0.0, 0.0, -3.1), (0.0, 0.1, 0.0), (0.0, 0.0, 0.0), (0.1, 0.0, 0.0), cam)
    img = render_pad_image(cam, vision, r, t)
    worker = VisionWorker(make_context(cam, vision))
    try:
        step = await worker.process(img, 5.0, TrackState())
        again = await worker.process(img, 5.03, step.state)
    finally:
        worker.close()
    assert isinstance(step.outcome, PoseEstimate)
    assert step.outcome.pose.t_s == 5.0
    assert again.searched_roi
    assert threading.current_thread() is threading.main_thread()
    np.testing.assert_allclose(step.outcome.t_cam_pad_m, t, atol=0.01)


def test_camera_urls_name_their_source(tmp_path: Path) -> None:
    settings = CameraSettings(clock=lambda: 0.0, width_px=640, height_px=480)
    sock = make_camera_source("tcp:127.0.0.1:5601", settings)
    assert isinstance(sock, SocketCameraSource)
    assert (sock.host, sock.port, sock.time_base) == ("127.0.0.1", 5601, TimeBase.AUTOPILOT_BOOT)
    dev = make_camera_source("device:/dev/video0", settings)
    assert isinstance(dev, DeviceCameraSource)
    assert dev.device == "/dev/video0"
    assert dev.time_base is TimeBase.LOCAL
    index = make_camera_source("device:2", settings)
    assert isinstance(index, DeviceCameraSource)
    assert index.device == 2
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((4, 4), dtype=np.uint8))
    assert isinstance(make_camera_source(f"file:{tmp_path}", settings), FileCameraSource)
    for bad in ("udp:1.2.3.4:5", "tcp:1.2.3.4", "tcp:host:99999", "device:", "nocolon"):
        with pytest.raises(LinkUrlError, match="camera url"):
            make_camera_source(bad, settings)
