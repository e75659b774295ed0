"""Camera sources behind one protocol: the SITL frame socket, an OpenCV video device, image files.

:func:`make_camera_source` turns ``[link] frame_url`` into a :class:`CameraSource` through the
:data:`CAMERA_SCHEMES` registry (as :func:`companion.io.transports.make_transport` does for links):
``tcp:HOST:PORT`` (the SITL's frame socket, :mod:`companion.io.frame_wire`), ``device:/dev/video0``
or ``device:0`` (OpenCV ``VideoCapture``), ``file:PATH`` (a directory of images or a video). A new
source is one class and one registry line.

A source is an async iterator of :data:`CameraMessage` (``async for msg in source``): images and,
from the SITL's pose-noise camera, :class:`~companion.core.records.PadPoseInCamera`. Each
iteration opens the camera and closes it when it ends; a camera that cannot be opened raises
:class:`CameraOpenError`, one that stops (end of stream, socket closed, no frame within its
timeout) :class:`CameraStoppedError`. :func:`reopening` iterates a source again after each stop.
Capture times are in the source's :class:`TimeBase`: the autopilot's boot time (socket: stamped
by the SITL) or this computer's clock (device: the return time minus ``latency_s``; files:
``t0_s + index / rate_hz``). Blocking OpenCV calls run in a worker thread, never on the loop.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import enum
import logging
import math
from collections.abc import AsyncIterator, Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
import numpy.typing as npt

from companion.core.records import PadPoseInCamera
from companion.core.vision.detect import TagDetector
from companion.core.vision.pipeline import FrameStep, TrackState, VisionContext, process_frame
from companion.io.errors import LinkUrlError
from companion.io.frame_wire import CameraImage, FrameDecoder, largest_image_bytes

__all__ = [
    "CAMERA_SCHEMES",
    "CameraError",
    "CameraImage",
    "CameraMessage",
    "CameraOpenError",
    "CameraSettings",
    "CameraSource",
    "CameraStoppedError",
    "DeviceCameraSource",
    "FileCameraSource",
    "SocketCameraSource",
    "TimeBase",
    "VisionWorker",
    "make_camera_source",
    "reopening",
]

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".pgm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")

CameraMessage = CameraImage | PadPoseInCamera
"""What a camera source yields: an image, or a pad pose (the SITL's pose-noise camera)."""


class CameraError(Exception):
    """Base of the camera sources' errors."""


class CameraOpenError(CameraError):
    """The camera (socket, device, file) could not be opened."""


class CameraStoppedError(CameraError):
    """The camera stopped delivering frames (end of stream, closed, or timed out)."""


class TimeBase(enum.Enum):
    """The clock a source's capture times are on."""

    AUTOPILOT_BOOT = "autopilot_boot"  # MAVLink time_boot_ms's base: map with the telemetry's offset
    LOCAL = "local"  # this computer's clock (the companion clock)


class CameraSource(Protocol):
    """A camera: ``async for msg in source`` opens it and yields :data:`CameraMessage` until it
    stops (:class:`CameraStoppedError`) or cannot be opened (:class:`CameraOpenError`)."""

    @property
    def time_base(self) -> TimeBase:
        """The clock of the capture times this source yields."""
        ...

    def __aiter__(self) -> AsyncIterator[CameraMessage]: ...

    def counters(self) -> dict[str, int]:
        """The source's own fault counters (for the run report); empty when it keeps none."""
        ...


@dataclass(frozen=True, kw_only=True)
class CameraSettings:
    """What every source may need, from the config: ``clock`` (s, the companion clock) stamps
    device frames; ``width_px``/``height_px`` the configured image size (requested from devices;
    the frame socket refuses larger frames); ``latency_s`` sensor-to-driver delay of a device;
    ``frame_timeout_s`` a device or file silent this long has stopped; ``socket_idle_timeout_s``
    the same for the frame socket (``math.inf``: a pose camera is silent while the pad is out of
    view, which is not a broken socket); ``stall_timeout_s`` a frame-socket message begun but not
    finished within this is dropped and the stream resynchronised; ``rate_hz`` file frame rate."""

    clock: Callable[[], float]
    width_px: int
    height_px: int
    latency_s: float = 0.0
    frame_timeout_s: float = 1.0
    socket_idle_timeout_s: float = math.inf
    stall_timeout_s: float = 0.5
    rate_hz: float = 30.0


def _socket_source(rest: str, settings: CameraSettings) -> SocketCameraSource:
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise LinkUrlError(f"camera url tcp:{rest!r} is not tcp:HOST:PORT")
    return SocketCameraSource(
        host,
        int(port),
        frame_timeout_s=settings.socket_idle_timeout_s,
        stall_timeout_s=settings.stall_timeout_s,
        decoder=FrameDecoder(max_payload_bytes=largest_image_bytes(settings.width_px, settings.height_px)),
    )


def _device_source(rest: str, settings: CameraSettings) -> DeviceCameraSource:
    if not rest:
        raise LinkUrlError("camera url device: names no device (device:/dev/video0 or device:0)")
    return DeviceCameraSource(
        int(rest) if rest.isdigit() else rest,
        clock=settings.clock,
        width_px=settings.width_px,
        height_px=settings.height_px,
        latency_s=settings.latency_s,
        frame_timeout_s=settings.frame_timeout_s,
    )


def _file_source(rest: str, settings: CameraSettings) -> FileCameraSource:
    if not rest:
        raise LinkUrlError("camera url file: names no path (file:DIR or file:VIDEO)")
    return FileCameraSource(rest, rate_hz=settings.rate_hz, t0_s=settings.clock())


CAMERA_SCHEMES: Mapping[str, Callable[[str, CameraSettings], CameraSource]] = {
    "tcp": _socket_source,
    "device": _device_source,
    "file": _file_source,
}
"""URL scheme -> factory of the source it names (the part after ``scheme:`` and the settings)."""


def make_camera_source(url: str, settings: CameraSettings) -> CameraSource:
    """The camera ``url`` names (``tcp:HOST:PORT``, ``device:PATH|INDEX``, ``file:PATH``).

    Raises :class:`~companion.io.errors.LinkUrlError` for an unknown scheme or a malformed url,
    :class:`CameraOpenError` for a file source whose path does not exist."""
    scheme, sep, rest = url.partition(":")
    factory = CAMERA_SCHEMES.get(scheme)
    if not sep or factory is None:
        raise LinkUrlError(f"camera url {url!r}: scheme must be one of {', '.join(sorted(CAMERA_SCHEMES))}")
    return factory(rest, settings)


async def reopening(
    source: CameraSource, *, retry_s: float, on_stop: Callable[[CameraError], None]
) -> AsyncIterator[CameraMessage]:
    """``source``'s messages for ever: after each stop (or failed open) ``on_stop`` is told and the
    source is opened again ``retry_s`` later. Ends only when cancelled."""
    while True:
        try:
            async for msg in source:
                yield msg
        except CameraError as err:
            on_stop(err)
        await asyncio.sleep(retry_s)


class SocketCameraSource:
    """Frames from the SITL camera over a local stream socket (:mod:`companion.io.frame_wire`).

    ``async for msg in source`` connects and yields :class:`CameraImage` and
    :class:`PadPoseInCamera` (capture times in the autopilot's boot time); raises
    :class:`CameraStoppedError` when the sender closes or nothing arrives for ``frame_timeout_s``.
    A message begun but not completed within ``stall_timeout_s`` is dropped
    (``decoder.stalls``) and the stream resynchronised on the next header; corrupt headers are
    skipped the same way (``decoder.bad_headers``). Each such event is logged as a warning.
    """

    time_base = TimeBase.AUTOPILOT_BOOT

    def __init__(
        self,
        host: str,
        port: int,
        *,
        frame_timeout_s: float = 1.0,
        stall_timeout_s: float = 0.5,
        chunk_bytes: int = 1 << 22,
        decoder: FrameDecoder | None = None,
    ) -> None:
        self.host = host
        self.port = port
        self.frame_timeout_s = frame_timeout_s
        self.stall_timeout_s = stall_timeout_s
        self.chunk_bytes = chunk_bytes
        self.decoder = decoder or FrameDecoder()

    async def _read(self, reader: asyncio.StreamReader) -> bytes:
        timeout_s = self.stall_timeout_s if self.decoder.pending_bytes else self.frame_timeout_s
        if not math.isfinite(timeout_s):
            return await reader.read(self.chunk_bytes)
        async with asyncio.timeout(timeout_s):
            return await reader.read(self.chunk_bytes)

    def counters(self) -> dict[str, int]:
        d = self.decoder
        return {
            "bad_headers": d.bad_headers,
            "stalls": d.stalls,
            "skipped_bytes": d.skipped_bytes,
            "rejected": d.rejected,
        }

    def _log_events(self, address: str) -> None:
        for kind, detail in self.decoder.take_events():
            log.warning(
                "camera stream resynchronised",
                extra={
                    "address": address,
                    "event": kind,
                    "detail": detail,
                    "bad_headers": self.decoder.bad_headers,
                    "stalls": self.decoder.stalls,
                },
            )

    async def __aiter__(self) -> AsyncIterator[CameraMessage]:
        address = f"{self.host}:{self.port}"
        try:
            reader, writer = await asyncio.open_connection(self.host, self.port)
        except OSError as err:
            raise CameraOpenError(f"camera socket {address}: {err.strerror or err}") from err
        log.info("camera socket connected", extra={"address": address})
        self.decoder.reset()
        try:
            while True:
                try:
                    chunk = await self._read(reader)
                except TimeoutError as err:
                    if self.decoder.pending_bytes:
                        self.decoder.drop_partial(f"no byte for {self.stall_timeout_s:g} s mid-message")
                        self._log_events(address)
                        continue
                    raise CameraStoppedError(
                        f"no data from camera socket {address} for {self.frame_timeout_s:.2f} s"
                    ) from err
                except OSError as err:
                    raise CameraStoppedError(f"camera socket {address}: {err}") from err
                if not chunk:
                    raise CameraStoppedError(f"camera socket {address} closed by the sender")
                messages = self.decoder.feed(chunk)
                self._log_events(address)
                for msg in messages:
                    yield msg
        finally:
            writer.close()


class DeviceCameraSource:
    """An OpenCV ``VideoCapture`` device (``/dev/video0``, index 0, GStreamer pipeline string).

    ``clock`` gives the vehicle-time seconds when a frame returns; the capture time is that minus
    ``latency_s`` (the sensor-to-driver delay, measured once per camera). Colour frames are
    converted to mono8.
    """

    time_base = TimeBase.LOCAL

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

    def counters(self) -> dict[str, int]:
        return {}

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

    async def __aiter__(self) -> AsyncIterator[CameraImage]:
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
                yield CameraImage(seq=seq, t_capture_s=t_s, image=_to_mono8(img))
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

    time_base = TimeBase.LOCAL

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

    def counters(self) -> dict[str, int]:
        return {"skipped_files": self.skipped}

    async def __aiter__(self) -> AsyncIterator[CameraImage]:
        if self._files:
            for index, p in enumerate(self._files):
                img = await asyncio.to_thread(cv2.imread, str(p), cv2.IMREAD_UNCHANGED)
                if img is None:
                    self.skipped += 1
                    log.warning("unreadable camera file", extra={"path": str(p)})
                    continue
                yield CameraImage(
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
                yield CameraImage(
                    seq=index, t_capture_s=self.t0_s + index / self.rate_hz, image=_to_mono8(img)
                )
                index += 1
        finally:
            await asyncio.to_thread(cap.release)


class VisionWorker:
    """Runs :func:`~companion.core.vision.pipeline.process_frame` off the event loop.

    One worker thread (``executor``, a single-thread pool: its own by default) owns the
    :class:`~companion.core.vision.detect.TagDetector` (created in that thread on first use), so
    frames are processed one at a time, in order, and the event loop never blocks on detection
    (~5-10 ms per 2 MP frame). ``close()`` cancels what has not started in its own pool.
    """

    def __init__(
        self, ctx: VisionContext, *, executor: concurrent.futures.ThreadPoolExecutor | None = None
    ) -> None:
        self._ctx = ctx
        self._own_pool = executor is None
        self._pool = executor or concurrent.futures.ThreadPoolExecutor(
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
        if self._own_pool:
            self._pool.shutdown(wait=False, cancel_futures=True)
