"""Wire format for camera frames (and pose-noise pad poses) on a local stream socket.

Used between the SITL camera and the companion's socket camera source; pure encode/decode, no
sockets here. Every message is ``header + payload``:

    header (little-endian, 40 bytes): magic b"ZTFW", version u8 (2), kind u8, encoding u8,
    reserved u8, seq u32, t_capture_s f64, width u32, height u32, payload_len u32, reserved u32,
    header_crc u32 (CRC-32 of the 36 bytes before it)

``kind`` 1 = image (``encoding`` 1 = mono8, 3 = bgr8; payload = height*width*channels bytes,
row-major), 2 = pad pose (payload = 7 little-endian f64: t_cam_pad_m[3], rvec_cam_pad[3],
reproj_err_px, then n_tags as u32). ``t_capture_s`` is the capture time in the sender's
vehicle time base (for the SITL: the autopilot's boot time, the base of MAVLink time_boot_ms).

:class:`FrameDecoder` accepts arbitrary chunks of a byte stream. A header is accepted only with
the magic, the version, a known kind, a payload no longer than ``max_payload_bytes`` (the
configured camera's largest frame) and a matching checksum; anything else is a corrupt header:
counted, and the decoder resynchronises on the next magic, so one bad header costs at most the
bytes up to the next message, never the stream. Nothing here raises on received bytes.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.records import PadPoseInCamera

__all__ = [
    "HEADER_BYTES",
    "MAX_PAYLOAD_BYTES",
    "CameraImage",
    "FrameDecoder",
    "FrameWireError",
    "encode_image",
    "encode_pose",
    "largest_image_bytes",
]

MAGIC = b"ZTFW"
VERSION = 2
_HEAD = struct.Struct("<4sBBBBIdIIII")  # everything the checksum covers
_CRC = struct.Struct("<I")
HEADER_BYTES = _HEAD.size + _CRC.size
KIND_IMAGE = 1
KIND_POSE = 2
ENC_MONO8 = 1
ENC_BGR8 = 3
_CHANNELS = {ENC_MONO8: 1, ENC_BGR8: 3}
_POSE = struct.Struct("<7dI")
MAX_PAYLOAD_BYTES = 8192 * 8192 * 3  # the schema's largest camera, in BGR


def largest_image_bytes(width_px: int, height_px: int) -> int:
    """The payload of the largest frame a ``width_px`` x ``height_px`` camera sends (BGR8)."""
    return width_px * height_px * 3


class FrameWireError(ValueError):
    """A frame that cannot be encoded (wrong dtype or shape, non-finite time)."""


@dataclass(frozen=True, kw_only=True)
class CameraImage:
    """One camera image: mono8 (height, width) or BGR8 (height, width, 3), uint8; its sequence
    number and capture time (s, in the time base of the source that produced it)."""

    seq: int
    t_capture_s: float
    image: npt.NDArray[np.uint8]


def _header(kind: int, enc: int, seq: int, t_s: float, w: int, h: int, n: int) -> bytes:
    head = _HEAD.pack(MAGIC, VERSION, kind, enc, 0, seq & 0xFFFFFFFF, t_s, w, h, n, 0)
    return head + _CRC.pack(zlib.crc32(head))


def encode_image(seq: int, t_capture_s: float, image: npt.NDArray[np.uint8]) -> bytes:
    """One image message; ``image`` is uint8 (h, w) mono or (h, w, 3) BGR."""
    if image.dtype != np.uint8:
        raise FrameWireError(f"image must be uint8, got {image.dtype}")
    if image.ndim == 2:
        enc = ENC_MONO8
    elif image.ndim == 3 and image.shape[2] == 3:
        enc = ENC_BGR8
    else:
        raise FrameWireError(f"image must be (h, w) or (h, w, 3), got shape {image.shape}")
    if not math.isfinite(t_capture_s):
        raise FrameWireError(f"capture time must be finite, got {t_capture_s!r}")
    payload = np.ascontiguousarray(image).tobytes()
    h, w = image.shape[:2]
    return _header(KIND_IMAGE, enc, seq, t_capture_s, w, h, len(payload)) + payload


def encode_pose(seq: int, pose: PadPoseInCamera) -> bytes:
    """One pad-pose message (the SITL's pose-noise camera)."""
    payload = _POSE.pack(*pose.t_cam_pad_m, *pose.rvec_cam_pad, pose.reproj_err_px, pose.n_tags)
    return _header(KIND_POSE, 0, seq, pose.t_s, 0, 0, len(payload)) + payload


class FrameDecoder:
    """Incremental decoder: ``feed(chunk)`` returns the complete messages found so far.

    Counters (for the run report and the flight log): ``bad_headers`` headers refused (wrong
    version, kind, length beyond ``max_payload_bytes`` or checksum); ``skipped_bytes`` bytes
    discarded while resynchronising; ``rejected`` messages whose header was sound but whose content
    was not (size mismatch, non-finite values); ``stalls`` partial messages dropped by
    :meth:`drop_partial` (the sender stopped mid-message). ``on_event(kind, detail)`` is told of
    each bad header and stall (the camera source logs them).
    """

    def __init__(self, *, max_payload_bytes: int = MAX_PAYLOAD_BYTES) -> None:
        self.max_payload_bytes = max(_POSE.size, max_payload_bytes)
        self._buf = bytearray()
        self._need = 0  # bytes of the message under way (0: looking for a header)
        self.skipped_bytes = 0
        self.rejected = 0
        self.bad_headers = 0
        self.stalls = 0
        self.events: list[tuple[str, str]] = []  # (kind, detail) since the last take_events()

    @property
    def pending_bytes(self) -> int:
        """Bytes held of a message not yet complete (0 between messages)."""
        return len(self._buf) if self._need else 0

    def reset(self) -> None:
        """Forget any partial message (a new connection starts clean)."""
        self._buf.clear()
        self._need = 0

    def drop_partial(self, reason: str) -> None:
        """Drop the message under way (its sender stalled) and resynchronise on the next header."""
        if not self._need:
            return
        self.stalls += 1
        self.skipped_bytes += len(self._buf)
        self.events.append(("stall", f"{reason}: dropped {len(self._buf)} of {self._need} bytes"))
        self.reset()

    def take_events(self) -> list[tuple[str, str]]:
        """The bad-header and stall events since the last call, oldest first."""
        out, self.events = self.events, []
        return out

    def _check_header(self) -> tuple[int, int, int, float, int, int, int] | str:
        """The header at the buffer's start as (kind, enc, seq, t_s, w, h, n), or why it is bad."""
        _, version, kind, enc, _, seq, t_s, w, h, n, _ = _HEAD.unpack_from(self._buf)
        (crc,) = _CRC.unpack_from(self._buf, _HEAD.size)
        if crc != zlib.crc32(bytes(self._buf[: _HEAD.size])):
            return "header checksum mismatch"
        if version != VERSION:
            return f"version {version} (expected {VERSION})"
        if kind not in (KIND_IMAGE, KIND_POSE):
            return f"unknown kind {kind}"
        if n > self.max_payload_bytes:
            return f"payload {n} bytes exceeds the camera's largest frame ({self.max_payload_bytes})"
        return kind, enc, seq, t_s, w, h, n

    def feed(self, chunk: bytes) -> list[CameraImage | PadPoseInCamera]:
        self._buf.extend(chunk)
        out: list[CameraImage | PadPoseInCamera] = []
        while True:
            if not self._need:
                start = self._buf.find(MAGIC)
                if start < 0:
                    keep = len(MAGIC) - 1  # a magic may straddle the next chunk
                    drop = max(0, len(self._buf) - keep)
                    self.skipped_bytes += drop
                    del self._buf[:drop]
                    return out
                if start > 0:
                    self.skipped_bytes += start
                    del self._buf[:start]
                if len(self._buf) < HEADER_BYTES:
                    return out
                header = self._check_header()
                if isinstance(header, str):
                    self.bad_headers += 1
                    self.skipped_bytes += 1
                    self.events.append(("bad_header", header))
                    del self._buf[:1]  # not a header we trust: look for the next magic
                    continue
                self._need = HEADER_BYTES + header[-1]
            if len(self._buf) < self._need:
                return out
            _, _, kind, enc, _, seq, t_s, w, h, _, _ = _HEAD.unpack_from(self._buf)
            payload = bytes(self._buf[HEADER_BYTES : self._need])
            del self._buf[: self._need]
            self._need = 0
            msg = _decode(kind, enc, seq, t_s, w, h, payload)
            if msg is None:
                self.rejected += 1
            else:
                out.append(msg)


def _decode(
    kind: int, enc: int, seq: int, t_s: float, w: int, h: int, payload: bytes
) -> CameraImage | PadPoseInCamera | None:
    if not math.isfinite(t_s):
        return None
    if kind == KIND_IMAGE:
        channels = _CHANNELS.get(enc)
        if channels is None or w == 0 or h == 0 or len(payload) != w * h * channels:
            return None
        arr = np.frombuffer(payload, dtype=np.uint8)
        shape = (h, w) if channels == 1 else (h, w, 3)
        return CameraImage(seq=seq, t_capture_s=t_s, image=arr.reshape(shape))
    if len(payload) != _POSE.size:
        return None
    *vals, n_tags = _POSE.unpack(payload)
    try:
        return PadPoseInCamera(
            t_s=t_s,
            t_cam_pad_m=(vals[0], vals[1], vals[2]),
            rvec_cam_pad=(vals[3], vals[4], vals[5]),
            reproj_err_px=vals[6],
            n_tags=n_tags,
        )
    except ValueError:
        return None
