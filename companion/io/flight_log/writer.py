"""Writing a flight log: rosbag2 directory with MCAP storage, flushed so a crash loses about 1 s.

rosbags' MCAP writer keeps messages in an in-memory chunk and only writes it out when the chunk
passes 1 MiB or at close; a killed process would lose everything since the last full chunk. The
writer below closes the pending chunk and flushes the file every ``flush_interval_s`` instead, so a
SIGKILL loses at most that much (the file then lacks its summary and footer; ``read_flight_log``
recovers every complete chunk). ``metadata.yaml`` is written at close.

:class:`FlightLogWriter` is synchronous and owned by one thread. :class:`FlightLogger` is what the
asyncio app uses: ``log()`` only puts on a bounded queue (never blocks; drops and counts when full)
and a writer thread encodes, writes and flushes.
"""

from __future__ import annotations

import logging
import os
import queue
import struct
import threading
import time
import zlib
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from types import MappingProxyType, TracebackType
from typing import Any

import cv2  # imported here, not at the first frame: the import takes ~0.1 s
import numpy as np
import numpy.typing as npt
from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter

from companion.config.sections.flight_log import FlightLogConfig
from companion.core.records import RecordError
from companion.io.flight_log.errors import LogWriteError
from companion.io.flight_log.messages import (
    TOPIC_TYPES,
    _Codec,
    build_typestore,
    encode,
    stamp_ns,
)
from companion.io.flight_log.records import (
    TEXT_LOG_LEVELS,
    CameraFrame,
    CameraModel,
    LogRecord,
    RunInfo,
    TextLog,
)

__all__ = ["FlightLogWriter", "FlightLogger", "LoggerStats", "epoch_offset_ns_now", "new_log_path"]

_log = logging.getLogger(__name__)


_EARLY_TEXT_MAX = 200  # text lines kept while waiting for the run to start
_CHUNK_MAX_BYTES = 128 * 1024  # rosbags' own bound is 1 MiB; a smaller one bounds a crash's loss by size too


class _FlushingMcapWriter(McapWriter):
    """rosbags' MCAP storage with a way to end the pending chunk and push it to the OS, and chunk
    CRCs (rosbags writes 0, "no checksum"), so a reader can tell a damaged chunk from a good one.

    Chunks also end at ``_CHUNK_MAX_BYTES``, so a burst of records (or a log written faster than
    wall time, as in tests and replays) never piles up in one chunk that a truncation loses whole."""

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() > _CHUNK_MAX_BYTES:
            self.close_chunk()

    def close_chunk(self) -> None:
        raw = self.chunk.bio.getvalue()
        record_start = self.bio.tell()
        super().close_chunk()
        # Chunk record: opcode u8, length u64, message_start_time u64, message_end_time u64,
        # uncompressed_size u64, uncompressed_crc u32 (MCAP specification).
        end = self.bio.tell()
        self.bio.seek(record_start + 1 + 8 + 24)
        self.bio.write(struct.pack("<I", zlib.crc32(raw)))
        self.bio.seek(end)

    def flush_chunk(self, *, fsync: bool) -> None:
        if self.chunk.bio.tell():
            self.close_chunk()
        self.bio.flush()
        if fsync:
            os.fsync(self.bio.fileno())


class _Rosbag2Writer(Writer):
    STORAGE_PLUGINS = MappingProxyType({**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _FlushingMcapWriter})

    def flush(self, *, fsync: bool) -> None:
        storage = self.storage
        if not isinstance(storage, _FlushingMcapWriter):
            raise LogWriteError(f"{self.path}: log is not open for writing")
        storage.flush_chunk(fsync=fsync)


def _camera_of(info: RunInfo) -> CameraModel | None:
    """The camera model of the run's config (None when the config does not parse: no CameraInfo)."""
    from companion.config import ConfigError, loads_config

    try:
        cam = loads_config(info.config_toml).camera
    except (ConfigError, ValueError, TypeError) as err:
        _log.warning("flight log: no camera model from the run's config", extra={"error": str(err)})
        return None
    return CameraModel(
        t_s=0.0,
        width_px=cam.width_px,
        height_px=cam.height_px,
        fx_px=cam.fx_px,
        fy_px=cam.fy_px,
        cx_px=cam.cx_px,
        cy_px=cam.cy_px,
        distortion=tuple(cam.distortion),
    )


def _jpeg_size(jpeg: bytes) -> tuple[int, int] | None:
    """(width, height) from a JPEG's start-of-frame header, None if there is none."""
    i = 2
    while i + 9 < len(jpeg):
        if jpeg[i] != 0xFF:
            return None
        marker, length = jpeg[i + 1], struct.unpack(">H", jpeg[i + 2 : i + 4])[0]
        if marker in (0xC0, 0xC1, 0xC2):
            height, width = struct.unpack(">HH", jpeg[i + 5 : i + 9])
            return (width, height) if width and height else None
        i += 2 + length
    return None


def epoch_offset_ns_now(clock_now_s: float) -> int:
    """The offset that maps process time ``clock_now_s`` (read now) to wall-clock nanoseconds."""
    return time.time_ns() - round(clock_now_s * 1e9)


def new_log_path(directory: Path | str, command: str, *, now: datetime | None = None) -> Path:
    """A fresh log directory name ``<directory>/<command>-YYYYmmddTHHMMSSZ[-n]`` (not created)."""
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%dT%H%M%SZ")
    base = Path(directory) / f"{command}-{stamp}"
    path, n = base, 1
    while path.exists():
        path = base.with_name(f"{base.name}-{n}")
        n += 1
    return path


class FlightLogWriter:
    """Writes our records to one new rosbag2/MCAP log directory. One thread owns an instance.

    The run information (version, effective config, the run's start) is the first message,
    stamped at the run's start (``run_info.t_start_s``, else the first record's time) and flushed at
    once, with the camera model of the config (CameraInfo) beside it.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        run_info: RunInfo,
        compression: str = "zstd",
        fsync: bool = False,
    ) -> None:
        self.path = Path(path)
        self._fsync = fsync
        self._store = build_typestore()
        self._codec = _Codec(self._store, run_info.epoch_offset_ns)
        self._connections: dict[str, Connection] = {}
        self.messages_written = 0
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._bag = _Rosbag2Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            if compression == "zstd":
                self._bag.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            elif compression != "none":
                raise LogWriteError(f"{self.path}: unknown compression {compression!r}; use 'zstd' or 'none'")
            self._bag.set_custom_data("zerotilt.software_version", run_info.software_version)
            self._bag.set_custom_data("zerotilt.command", run_info.command)
            self._bag.open()
        except (OSError, WriterError) as err:
            raise LogWriteError(f"{self.path}: cannot create flight log: {err}") from err
        self._open = True
        self._camera = _camera_of(run_info)
        self._pending: RunInfo | None = run_info
        self._early_text: list[TextLog] = []
        self.run_info = run_info
        if run_info.t_start_s is not None:
            self._start(run_info.t_start_s)

    @property
    def mcap_path(self) -> Path:
        """The MCAP file inside the log directory."""
        return self.path / f"{self.path.name}.mcap"

    def _start(self, t_start_s: float) -> None:
        """Write the run information stamped at the run's start, a first text-log line (so /rosout is
        there from the start) and the camera model; flush."""
        info = self._pending
        if info is None:
            return
        self._pending = None
        self.run_info = replace(info, t_start_s=t_start_s)
        start_ns = self.run_info.start_unix_ns
        self._bag.set_custom_data("zerotilt.start_unix_ns", str(start_ns))
        self._write(self.run_info, t_start_s)
        info_line = f"run started: zerotilt {info.software_version} {info.command}"
        self._write(TextLog(t_s=t_start_s, level="info", name="zerotilt", message=info_line), t_start_s)
        if self._camera is not None:
            self._write(replace(self._camera, t_s=t_start_s), t_start_s)
        self.flush()

    def write(self, record: LogRecord) -> None:
        """Encode and append ``record`` (its exact topic and its standard-type view, if any).

        The first record also starts the run (the run information is written first, stamped at
        its time) when the run information did not say when the run started."""
        if not self._open:
            raise LogWriteError(f"{self.path}: log is closed")
        if isinstance(record, RunInfo):
            raise LogWriteError(f"{self.path}: the run information is given once, when the log is opened")
        if self._pending is not None:
            if isinstance(record, TextLog):  # text lines do not start the run: they wait for it
                if len(self._early_text) < _EARLY_TEXT_MAX:
                    self._early_text.append(record)
                return
            self._start(record.t_s)
            for line in self._early_text:
                self._write(line, line.t_s)
            self._early_text.clear()
        self._write(record, record.t_s)
        if isinstance(record, CameraFrame) and self._camera is not None:
            size = _jpeg_size(record.jpeg)
            if size is not None:
                self._write(replace(self._camera.scaled(*size), t_s=record.t_s), record.t_s)

    def _write(self, record: LogRecord, t_s: float) -> None:
        ts_ns = stamp_ns(t_s, self._codec.epoch_offset_ns)
        try:
            for topic, msg in encode(self._codec, record):
                conn = self._connections.get(topic)
                if conn is None:
                    conn = self._bag.add_connection(topic, TOPIC_TYPES[topic], typestore=self._store)
                    self._connections[topic] = conn
                data = self._store.serialize_cdr(msg, TOPIC_TYPES[topic])
                self._bag.write(conn, ts_ns, data)
                self.messages_written += 1
        except (OSError, WriterError) as err:
            raise LogWriteError(f"{self.path}: cannot write {type(record).__name__}: {err}") from err

    def flush(self) -> None:
        """End the pending chunk and hand it to the OS (and the disk, with ``fsync``)."""
        try:
            self._bag.flush(fsync=self._fsync)
        except OSError as err:
            raise LogWriteError(f"{self.path}: cannot flush flight log: {err}") from err

    def close(self) -> None:
        """Write the MCAP summary and footer and ``metadata.yaml``. Idempotent."""
        if not self._open:
            return
        if self._pending is not None:  # no record at all: the run information alone
            self._start(0.0)
        self._open = False
        try:
            self._bag.close()
        except (OSError, WriterError) as err:
            raise LogWriteError(f"{self.path}: cannot close flight log: {err}") from err

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


@dataclass(frozen=True, kw_only=True)
class LoggerStats:
    """What became of the records handed to a :class:`FlightLogger`."""

    path: Path
    queued: int
    written: int
    dropped_queue_full: int
    failed: int
    images_logged: int
    images_skipped_rate: int


@dataclass(frozen=True, kw_only=True, slots=True)
class _Image:
    t_s: float
    image: npt.NDArray[Any]


_STOP = object()

# LogRecord attributes that are not a call's key=value fields (``extra=``).
_STANDARD_ATTRS = frozenset(vars(logging.LogRecord("", 0, "", 0, "", None, None))) | {"message", "asctime"}


class _TextLogHandler(logging.Handler):
    """Puts the process's text log into the flight log (``/rosout``): each line with its key=value
    fields, timed on the process clock through the log's epoch offset. Never blocks (the logger's
    queue); the flight log's own lines stay out (they would feed back while it drains)."""

    def __init__(self, logger: FlightLogger, epoch_offset_ns: int, level: int) -> None:
        super().__init__(level)
        self._logger = logger
        self._offset_ns = epoch_offset_ns

    def emit(self, record: logging.LogRecord) -> None:
        if record.name.startswith(__package__ or "companion.io.flight_log"):
            return
        try:
            fields = " ".join(f"{k}={v}" for k, v in vars(record).items() if k not in _STANDARD_ATTRS)
            text = record.getMessage() + (f" {fields}" if fields else "")
            index = min(len(TEXT_LOG_LEVELS) - 1, max(0, record.levelno // 10 - 1))
            self._logger.log(
                TextLog(
                    t_s=(round(record.created * 1e9) - self._offset_ns) / 1e9,
                    level=TEXT_LOG_LEVELS[index],
                    name=record.name,
                    message=text,
                    file=record.pathname,
                    function=record.funcName or "",
                    line=record.lineno,
                )
            )
        except Exception:  # a logging handler must never raise into the code that logged
            self.handleError(record)


class FlightLogger:
    """Non-blocking flight logging for the asyncio app: a bounded queue and one writer thread.

    ``log()`` and ``log_image()`` return at once (True if queued); the thread writes and flushes
    every ``cfg.flush_interval_s`` of wall time, so a crash loses at most about that much. Call
    :meth:`close` (or ``await aclose()``) at the end: it drains the queue and finalises the log.
    A write error is logged once; the logger then drops further records and counts them.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        run_info: RunInfo,
        cfg: FlightLogConfig,
        text_log_level: int | None = logging.INFO,
    ) -> None:
        self._cfg = cfg
        self._writer = FlightLogWriter(path, run_info=run_info, compression=cfg.compression, fsync=cfg.fsync)
        self.path = self._writer.path
        self._queue: queue.Queue[object] = queue.Queue(maxsize=cfg.queue_max_messages)
        self._lock = threading.Lock()
        self._queued = self._dropped = self._failed = 0
        self._written = 0
        self._images = self._images_skipped = 0
        self._next_image_t_s = -float("inf")
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="flight-log-writer", daemon=True)
        self._thread.start()
        self._text: _TextLogHandler | None = None
        if text_log_level is not None:
            self._text = _TextLogHandler(self, run_info.epoch_offset_ns, text_log_level)
            logging.getLogger().addHandler(self._text)
        _log.info("flight log opened", extra={"path": str(self.path)})

    def log(self, record: LogRecord) -> bool:
        """Queue ``record`` for writing; False (and counted) when the queue is full or closed."""
        return self._put(record)

    def log_image(self, t_s: float, image: npt.NDArray[Any]) -> bool:
        """Queue a camera frame (H x W gray or H x W x 3 BGR, uint8) if the image rate allows.

        A frame that is taken is copied here (a plain copy, about 1 ms for 1080p BGR; cheaper
        than scaling on this thread), so the caller may reuse its buffer; scaling to
        ``image_max_width_px`` and JPEG encoding happen on the writer thread.
        """
        rate = self._cfg.image_rate_hz
        if rate <= 0.0 or t_s < self._next_image_t_s:
            self._images_skipped += 1
            return False
        self._next_image_t_s = t_s + 1.0 / rate
        if self._put(_Image(t_s=t_s, image=np.array(image, copy=True))):
            self._images += 1
            return True
        return False

    def _put(self, item: object) -> bool:
        if self._closed:
            self._dropped += 1
            return False
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self._dropped += 1
            return False
        self._queued += 1
        return True

    def _run(self) -> None:
        interval = self._cfg.flush_interval_s
        next_flush = time.monotonic() + interval
        broken = False
        while True:
            try:
                item = self._queue.get(timeout=max(0.0, next_flush - time.monotonic()))
            except queue.Empty:
                item = None
            if item is _STOP:
                break
            if item is not None and not broken:
                broken = self._write_one(item)
            elif item is not None:
                self._failed += 1
            if not broken and time.monotonic() >= next_flush:
                try:
                    self._writer.flush()
                except LogWriteError as err:
                    _log.error("flight log flush failed; dropping further records", extra={"error": str(err)})
                    broken = True
                next_flush = time.monotonic() + interval
        try:  # also after a failure: whatever reached the file gets its index and footer if it can
            self._writer.close()
        except LogWriteError as err:
            _log.error("flight log close failed", extra={"error": str(err)})

    def _write_one(self, item: object) -> bool:
        """Write one queued item; True when the log is broken (I/O failure)."""
        try:
            record = self._jpeg(item) if isinstance(item, _Image) else item
            self._writer.write(record)  # type: ignore[arg-type]
            self._written += 1
        except LogWriteError as err:
            self._failed += 1
            _log.error("flight log write failed; dropping further records", extra={"error": str(err)})
            return True
        except (TypeError, ValueError, RecordError) as err:  # a record that cannot be encoded
            self._failed += 1
            _log.warning("flight log record skipped", extra={"error": str(err), "type": type(item).__name__})
        return False

    def _jpeg(self, item: _Image) -> CameraFrame:
        img = item.image
        width = int(img.shape[1])
        if width > self._cfg.image_max_width_px:
            height = max(1, round(img.shape[0] * self._cfg.image_max_width_px / width))
            img = cv2.resize(img, (self._cfg.image_max_width_px, height), interpolation=cv2.INTER_AREA)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self._cfg.image_jpeg_quality])
        if not ok:
            raise ValueError(f"JPEG encoding failed for a frame of shape {item.image.shape}")
        return CameraFrame(t_s=item.t_s, jpeg=buf.tobytes())

    def close(self, timeout_s: float = 10.0) -> LoggerStats:
        """Drain the queue, finalise the log, stop the thread. Blocking: in async code use :meth:`aclose`."""
        if self._text is not None:
            logging.getLogger().removeHandler(self._text)
        with self._lock:
            if not self._closed:
                self._closed = True
                self._queue.put(_STOP)
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            _log.error(
                "flight log writer did not finish", extra={"path": str(self.path), "timeout_s": timeout_s}
            )
        stats = self.stats()
        _log.info(
            "flight log closed",
            extra={"path": str(self.path), "written": stats.written, "dropped": stats.dropped_queue_full},
        )
        return stats

    async def aclose(self, timeout_s: float = 10.0) -> LoggerStats:
        """:meth:`close` without blocking the event loop."""
        import asyncio

        return await asyncio.to_thread(self.close, timeout_s)

    def stats(self) -> LoggerStats:
        """Counts so far."""
        return LoggerStats(
            path=self.path,
            queued=self._queued,
            written=self._written,
            dropped_queue_full=self._dropped,
            failed=self._failed,
            images_logged=self._images,
            images_skipped_rate=self._images_skipped,
        )

    def __enter__(self) -> FlightLogger:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
