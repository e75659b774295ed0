"""Wire format for camera frames (and pose-noise pad poses) on a local stream socket.

Used between the SITL camera and the companion's socket camera source; pure encode/decode, no
sockets here. Every message is ``header + payload``:

    header (little-endian, 40 bytes): magic b"ZTF1", kind u8, encoding u8, reserved u16,
    seq u32, t_capture_s f64, width u32, height u32, payload_len u32, reserved u32

``kind`` 1 = image (``encoding`` 1 = mono8, 3 = bgr8; payload = height*width*channels bytes,
row-major), 2 = pad pose (payload = 7 little-endian f64: t_cam_pad_m[3], rvec_cam_pad[3],
reproj_err_px, then n_tags as u32). ``t_capture_s`` is the capture time in the sender's
vehicle time base (for the SITL: the autopilot's boot time, the base of MAVLink time_boot_ms).

:class:`FrameDecoder` accepts arbitrary chunks of a byte stream; a corrupt header makes it skip
to the next magic and count the skipped bytes, never raise.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.records import PadPoseInCamera

__all__ = [
    "MAX_PAYLOAD_BYTES",
    "FrameDecoder",
    "FrameWireError",
    "WireImage",
    "encode_image",
    "encode_pose",
]

MAGIC = b"ZTF1"
_HEADER = struct.Struct("<4sBBHIdIIII")
HEADER_BYTES = _HEADER.size
KIND_IMAGE = 1
KIND_POSE = 2
ENC_MONO8 = 1
ENC_BGR8 = 3
_POSE = struct.Struct("<7dI")
MAX_PAYLOAD_BYTES = 8192 * 8192 * 3


class FrameWireError(ValueError):
    """A frame that cannot be encoded (wrong dtype or shape, non-finite time)."""


@dataclass(frozen=True, kw_only=True)
class WireImage:
    """A decoded image message. ``image`` has shape (height, width) or (height, width, 3), uint8."""

    seq: int
    t_capture_s: float
    image: npt.NDArray[np.uint8]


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
    head = _HEADER.pack(MAGIC, KIND_IMAGE, enc, 0, seq & 0xFFFFFFFF, t_capture_s, w, h, len(payload), 0)
    return head + payload


def encode_pose(seq: int, pose: PadPoseInCamera) -> bytes:
    """One pad-pose message (the SITL's pose-noise camera)."""
    payload = _POSE.pack(*pose.t_cam_pad_m, *pose.rvec_cam_pad, pose.reproj_err_px, pose.n_tags)
    head = _HEADER.pack(MAGIC, KIND_POSE, 0, 0, seq & 0xFFFFFFFF, pose.t_s, 0, 0, len(payload), 0)
    return head + payload


class FrameDecoder:
    """Incremental decoder: ``feed(chunk)`` returns the complete messages found so far.

    ``skipped_bytes`` counts bytes discarded while resynchronising; ``rejected`` counts messages
    whose header was well-formed but whose content was not (size mismatch, non-finite values).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.skipped_bytes = 0
        self.rejected = 0

    def feed(self, chunk: bytes) -> list[WireImage | PadPoseInCamera]:
        self._buf.extend(chunk)
        out: list[WireImage | PadPoseInCamera] = []
        while True:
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
            _, kind, enc, _, seq, t_s, w, h, n, _ = _HEADER.unpack_from(self._buf)
            if kind not in (KIND_IMAGE, KIND_POSE) or n > MAX_PAYLOAD_BYTES:
                self.skipped_bytes += 1
                del self._buf[:1]  # not a real header: look for the next magic
                continue
            if len(self._buf) < HEADER_BYTES + n:
                return out
            payload = bytes(self._buf[HEADER_BYTES : HEADER_BYTES + n])
            del self._buf[: HEADER_BYTES + n]
            msg = self._decode(kind, enc, seq, t_s, w, h, payload)
            if msg is None:
                self.rejected += 1
            else:
                out.append(msg)

    @staticmethod
    def _decode(
        kind: int, enc: int, seq: int, t_s: float, w: int, h: int, payload: bytes
    ) -> WireImage | PadPoseInCamera | None:
        if not math.isfinite(t_s):
            return None
        if kind == KIND_IMAGE:
            channels = {ENC_MONO8: 1, ENC_BGR8: 3}.get(enc)
            if channels is None or w == 0 or h == 0 or len(payload) != w * h * channels:
                return None
            arr = np.frombuffer(payload, dtype=np.uint8)
            shape = (h, w) if channels == 1 else (h, w, 3)
            return WireImage(seq=seq, t_capture_s=t_s, image=arr.reshape(shape))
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
