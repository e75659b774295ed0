from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.records import PadPoseInCamera
from companion.io.frame_wire import (
    HEADER_BYTES,
    CameraImage,
    FrameDecoder,
    FrameWireError,
    encode_image,
    encode_pose,
    largest_image_bytes,
)

POSE = PadPoseInCamera(
    t_s=12.5, t_cam_pad_m=(0.1, -0.2, 3.0), rvec_cam_pad=(0.01, 0.02, 3.1), n_tags=2, reproj_err_px=0.4
)


def test_image_round_trip_in_small_chunks() -> None:
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, size=(48, 64), dtype=np.uint8)
    color = rng.integers(0, 255, size=(8, 8, 3), dtype=np.uint8)
    data = encode_image(7, 1.25, img) + encode_pose(8, POSE) + encode_image(9, 1.3, color)
    dec = FrameDecoder()
    out: list[object] = []
    for i in range(0, len(data), 97):
        out.extend(dec.feed(data[i : i + 97]))
    assert len(out) == 3
    first, pose, third = out
    assert isinstance(first, CameraImage)
    assert first.seq == 7
    assert first.t_capture_s == 1.25
    np.testing.assert_array_equal(first.image, img)
    assert pose == POSE
    assert isinstance(third, CameraImage)
    np.testing.assert_array_equal(third.image, color)
    assert dec.skipped_bytes == 0


def test_garbage_between_messages_is_skipped_and_counted() -> None:
    img = np.zeros((4, 4), dtype=np.uint8)
    dec = FrameDecoder()
    out = dec.feed(b"\x00junkZTF" + encode_image(1, 0.0, img) + b"more junk" + encode_image(2, 0.1, img))
    assert [m.seq for m in out if isinstance(m, CameraImage)] == [1, 2]
    assert dec.skipped_bytes == len(b"\x00junkZTF") + len(b"more junk")


def _head(kind: int, enc: int, seq: int, t_s: float, w: int, h: int, n: int, *, version: int = 2) -> bytes:
    head = struct.pack("<4sBBBBIdIIII", b"ZTFW", version, kind, enc, 0, seq, t_s, w, h, n, 0)
    return head + struct.pack("<I", zlib.crc32(head))


def test_inconsistent_payload_is_rejected_not_raised() -> None:
    head = _head(1, 1, 3, 0.5, 10, 10, 4)
    dec = FrameDecoder()
    assert dec.feed(head + b"abcd") == []
    assert dec.rejected == 1


def test_nan_pose_is_rejected() -> None:
    head = _head(2, 0, 3, 0.5, 0, 0, 60)
    payload = struct.pack("<7dI", float("nan"), 0, 0, 0, 0, 0, 0, 1)
    dec = FrameDecoder()
    assert dec.feed(head + payload) == []
    assert dec.rejected == 1


def test_encode_refuses_bad_images() -> None:
    with pytest.raises(FrameWireError, match="uint8"):
        encode_image(0, 0.0, np.zeros((2, 2), dtype=np.float32))  # type: ignore[arg-type]
    with pytest.raises(FrameWireError, match="shape"):
        encode_image(0, 0.0, np.zeros((2, 2, 2), dtype=np.uint8))
    with pytest.raises(FrameWireError, match="finite"):
        encode_image(0, float("nan"), np.zeros((2, 2), dtype=np.uint8))


@settings(max_examples=200)
@given(st.binary(max_size=400))
def test_decoder_never_raises_on_random_bytes(blob: bytes) -> None:
    dec = FrameDecoder()
    dec.feed(blob)
    # a valid message after garbage is still found
    out = dec.feed(encode_pose(1, POSE))
    assert POSE in out


def test_a_header_announcing_more_than_the_cameras_largest_frame_is_skipped() -> None:
    """The 201 MB header with no payload: refused at once, the next frame decodes."""
    img = np.zeros((4, 4), dtype=np.uint8)
    dec = FrameDecoder(max_payload_bytes=largest_image_bytes(64, 48))
    out = dec.feed(_head(1, 1, 1, 0.0, 8192, 8192, 201_000_000) + encode_image(2, 0.1, img))
    assert [m.seq for m in out if isinstance(m, CameraImage)] == [2]
    assert dec.bad_headers == 1
    assert dec.take_events()[0][0] == "bad_header"
    assert dec.pending_bytes == 0


@pytest.mark.parametrize("byte", range(4, HEADER_BYTES))
def test_any_corrupted_header_byte_is_caught_by_the_checksum(byte: int) -> None:
    img = np.full((4, 4), 7, dtype=np.uint8)
    bad = bytearray(encode_image(1, 0.0, img))
    bad[byte] ^= 0x40
    dec = FrameDecoder()
    out = dec.feed(bytes(bad) + encode_image(2, 0.1, img))
    assert [m.seq for m in out if isinstance(m, CameraImage)] == [2]
    assert dec.bad_headers >= 1


def test_another_version_is_refused() -> None:
    dec = FrameDecoder()
    assert dec.feed(_head(2, 0, 3, 0.5, 0, 0, 60, version=1) + bytes(60)) == []
    assert "version 1" in dec.take_events()[0][1]


def test_a_stalled_message_is_dropped_and_the_stream_resynchronises() -> None:
    img = np.zeros((8, 8), dtype=np.uint8)
    msg = encode_image(1, 0.0, img)
    dec = FrameDecoder()
    assert dec.feed(msg[:50]) == []
    assert dec.pending_bytes == 50
    dec.drop_partial("stalled")
    assert (dec.stalls, dec.pending_bytes) == (1, 0)
    out = dec.feed(encode_image(2, 0.1, img))
    assert [m.seq for m in out if isinstance(m, CameraImage)] == [2]
