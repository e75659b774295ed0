"""Camera sources: the SITL frame socket, an OpenCV video device, and a file/directory replay.

Each source is an async iterator of :class:`CameraFrame` (and, for the socket, of
:class:`~companion.core.records.PadPoseInCamera` from the SITL's pose-noise camera). Blocking
OpenCV reads run in a worker thread (``asyncio.to_thread``), never on the event loop.

A camera that cannot be opened raises :class:`CameraOpenError`; one that stops (end of stream,
socket closed, no frame within ``frame_timeout_s``) raises :class:`CameraStoppedError`, which the
app counts as ``RejectReason.CAMERA_STOPPED`` and answers with the mission's safe behaviour.
Frames are timestamped at capture: by the sender (socket), by the clock when the driver returns
the frame minus ``latency_s`` (device), or at ``index / rate_hz`` (files).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import math
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from companion.core.records import PadPoseInCamera
from companion.core.vision.detect import TagDetector
from companion.core.vision.pipeline import FrameStep, TrackState, VisionContext, process_frame
from companion.io.frame_wire import FrameDecoder, WireImage

__all__ = [
    "CameraError",
    "CameraFrame",
    "CameraOpenError",
    "CameraStoppedError",
    "DeviceCameraSource",
    "FileCameraSource",
    "SocketCameraSource",
    "VisionWorker",
]

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".pgm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class CameraError(Exception):
    """Base of the camera sources' errors."""


class CameraOpenError(CameraError):
    """The camera (socket, device, file) could not be opened."""


class CameraStoppedError(CameraError):
    """The camera stopped delivering frames (end of stream, closed, or timed out)."""


@dataclass(frozen=True, kw_only=True)
class CameraFrame:
    """One frame: mono8 (h, w) or BGR8 (h, w, 3), its sequence number and capture time (s)."""

    seq: int
    t_capture_s: float
    image: npt.NDArray[np.uint8]


class SocketCameraSource:
    """Frames from the SITL camera over a local stream socket (:mod:`companion.io.frame_wire`).

    ``async for msg in source`` yields :class:`CameraFrame` and :class:`PadPoseInCamera`; raises
    :class:`CameraStoppedError` when the sender closes or nothing arrives for ``frame_timeout_s``.
    """

    def __init__(
        self, host: str, port: int, *, frame_timeout_s: float = 1.0, chunk_bytes: int = 1 << 20
    ) -> None:
        self.host = host
        self.port = port
        self.frame_timeout_s = frame_timeout_s
        self.chunk_bytes = chunk_bytes
        self.decoder = FrameDecoder()
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None

    async def open(self) -> None:
        try:
            self._reader, self._writer = await asyncio.open_connection(self.host, self.port)
        except OSError as err:
            raise CameraOpenError(f"camera socket {self.host}:{self.port}: {err.strerror or err}") from err

    async def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            try:
                await self._writer.wait_closed()
            except OSError as err:
                log.debug("camera socket close", extra={"error": str(err)})
            self._writer = None
            self._reader = None

    async def __aiter__(self) -> AsyncIterator[CameraFrame | PadPoseInCamera]:
        if self._reader is None:
            await self.open()
        reader = self._reader
        if reader is None:
            raise CameraOpenError(f"camera socket {self.host}:{self.port} is not open")
        try:
            while True:
                try:
                    chunk = await asyncio.wait_for(reader.read(self.chunk_bytes), self.frame_timeout_s)
                except TimeoutError as err:
                    raise CameraStoppedError(
                        f"no data from camera socket {self.host}:{self.port} for {self.frame_timeout_s:.2f} s"
                    ) from err
                except OSError as err:
                    raise CameraStoppedError(f"camera socket {self.host}:{self.port}: {err}") from err
                if not chunk:
                    raise CameraStoppedError(f"camera socket {self.host}:{self.port} closed by the sender")
                for msg in self.decoder.feed(chunk):
                    if isinstance(msg, WireImage):
                        yield CameraFrame(seq=msg.seq, t_capture_s=msg.t_capture_s, image=msg.image)
                    else:
                        yield msg
        finally:
            await self.close()


class DeviceCameraSource:
    """An OpenCV ``VideoCapture`` device (``/dev/video0``, index 0, GStreamer pipeline string).

    ``clock`` gives the vehicle-time seconds when a frame returns; the capture time is that minus
    ``latency_s`` (the sensor-to-driver delay, measured once per camera). Colour frames are
    converted to mono8.
    """

    def __init__(
        self,
        device: int | str,
        *,
        clock: Callable[[], float],
        width_px: int | None = None,
        height_px: int | None = None,
        latency_s: float = 0.0,
        frame_timeout_s: float = 1.0,
        capture_factory: Callable[[int | str], Any] | None = None,
    ) -> None:
        self.device = device
        self.clock = clock
        self.width_px = width_px
        self.height_px = height_px
        self.latency_s = latency_s
        self.frame_timeout_s = frame_timeout_s
        self._factory: Callable[[int | str], Any] = capture_factory or _open_video_capture
        self._cap: Any = None

    def _open_blocking(self) -> Any:
        cap = self._factory(self.device)
        if cap is None or not cap.isOpened():
            raise CameraOpenError(f"camera device {self.device!r} could not be opened")
        if self.width_px is not None:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width_px)
        if self.height_px is not None:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height_px)
        return cap

    def _read_blocking(self) -> tuple[bool, Any]:
        ok, img = self._cap.read()
        return bool(ok), img

    async def close(self) -> None:
        if self._cap is not None:
            await asyncio.to_thread(self._cap.release)
            self._cap = None

    async def __aiter__(self) -> AsyncIterator[CameraFrame]:
        if self._cap is None:
            self._cap = await asyncio.to_thread(self._open_blocking)
        seq = 0
        try:
            while True:
                try:
                    ok, img = await asyncio.wait_for(
                        asyncio.to_thread(self._read_blocking), self.frame_timeout_s
                    )
                except TimeoutError as err:
                    raise CameraStoppedError(
                        f"camera device {self.device!r}: no frame for {self.frame_timeout_s:.2f} s"
                    ) from err
                t_s = self.clock() - self.latency_s
                if not ok or img is None:
                    raise CameraStoppedError(f"camera device {self.device!r} stopped delivering frames")
                yield CameraFrame(seq=seq, t_capture_s=t_s, image=_to_mono8(img))
                seq += 1
        finally:
            await self.close()


def _open_video_capture(device: int | str) -> Any:
    return cv2.VideoCapture(device)


def _to_mono8(img: Any) -> npt.NDArray[np.uint8]:
    arr = np.asarray(img)
    if arr.ndim == 3 and arr.shape[2] == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_BGR2GRAY)
    elif arr.ndim == 3 and arr.shape[2] == 4:
        arr = cv2.cvtColor(arr, cv2.COLOR_BGRA2GRAY)
    if arr.dtype != np.uint8:
        arr = cv2.convertScaleAbs(arr, alpha=255.0 / max(1.0, float(np.max(arr)))) if arr.size else arr
    return np.ascontiguousarray(arr, dtype=np.uint8)


class FileCameraSource:
    """Frames from a directory of images (sorted by name) or a video file, for replay and tests.

    Capture times are ``t0_s + index / rate_hz``. Unreadable images are skipped and counted in
    ``skipped`` (with a warning); the end of the files raises :class:`CameraStoppedError`.
    """

    def __init__(self, path: str | Path, *, rate_hz: float = 30.0, t0_s: float = 0.0) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise CameraOpenError(f"file camera rate must be > 0 Hz, got {rate_hz!r}")
        self.path = Path(path)
        self.rate_hz = rate_hz
        self.t0_s = t0_s
        self.skipped = 0
        if not self.path.exists():
            raise CameraOpenError(f"camera files {str(self.path)!r} do not exist")
        if self.path.is_dir():
            self._files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not self._files:
                raise CameraOpenError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in {str(self.path)!r}")
        else:
            self._files = []

    async def __aiter__(self) -> AsyncIterator[CameraFrame]:
        if self._files:
            for index, p in enumerate(self._files):
                img = await asyncio.to_thread(cv2.imread, str(p), cv2.IMREAD_UNCHANGED)
                if img is None:
                    self.skipped += 1
                    log.warning("unreadable camera file", extra={"path": str(p)})
                    continue
                yield CameraFrame(
                    seq=index, t_capture_s=self.t0_s + index / self.rate_hz, image=_to_mono8(img)
                )
            raise CameraStoppedError(f"end of camera files in {str(self.path)!r} ({len(self._files)} files)")
        cap = await asyncio.to_thread(cv2.VideoCapture, str(self.path))
        if not cap.isOpened():
            raise CameraOpenError(f"video {str(self.path)!r} could not be opened")
        index = 0
        try:
            while True:
                ok, img = await asyncio.to_thread(cap.read)
                if not ok or img is None:
                    raise CameraStoppedError(f"end of video {str(self.path)!r} after {index} frames")
                yield CameraFrame(
                    seq=index, t_capture_s=self.t0_s + index / self.rate_hz, image=_to_mono8(img)
                )
                index += 1
        finally:
            await asyncio.to_thread(cap.release)


class VisionWorker:
    """Runs :func:`~companion.core.vision.pipeline.process_frame` off the event loop.

    One dedicated worker thread owns the :class:`~companion.core.vision.detect.TagDetector`
    (created in that thread on first use), so frames are processed one at a time, in order, and
    the event loop never blocks on detection (~5-10 ms per 2 MP frame). ``close()`` cancels what
    has not started.
    """

    def __init__(self, ctx: VisionContext) -> None:
        self._ctx = ctx
        self._pool = concurrent.futures.ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="zerotilt-vision"
        )
        self._detector: TagDetector | None = None

    def _run(self, image: npt.NDArray[np.uint8], t_s: float, state: TrackState) -> FrameStep:
        if self._detector is None:
            self._detector = TagDetector(self._ctx.detector_settings)
        return process_frame(image, t_s, state, self._ctx, self._detector)

    async def process(self, image: npt.NDArray[np.uint8], t_s: float, state: TrackState) -> FrameStep:
        """The step for one frame captured at ``t_s``, computed in the worker thread."""
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._pool, self._run, image, t_s, state)

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
