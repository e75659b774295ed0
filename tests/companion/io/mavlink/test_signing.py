"""MAVLink 2 signing shared by companion and SITL: keys, key files, timestamps, the one check."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as m

from companion.io.errors import SigningKeyError
from companion.io.mavlink.signing import (
    NEW_STREAM_SLACK_TICKS,
    SIGNING_EPOCH_UNIX_S,
    SignatureVerdict,
    SigningKey,
    SigningState,
    load_signing_key,
    read_key_file,
    signing_timestamp,
    write_key_file,
)

SECRET = bytes(range(32))
NOW_UNIX_S = 1_790_000_000.0


def _signed_frame(secret: bytes, timestamp: int, *, link_id: int = 0, sysid: int = 1) -> bytes:
    mav = m.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.signing.secret_key = secret
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    return bytes(mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav))


def test_timestamps_count_10_us_ticks_from_2015() -> None:
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S) == 0
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S + 1.5) == 150_000
    assert signing_timestamp(0.0) == 0


def test_outgoing_timestamps_never_go_back_with_the_clock_or_a_restart() -> None:
    clock = [NOW_UNIX_S]
    state = SigningState(SigningKey(secret=SECRET), unix_time=lambda: clock[0])
    first = state.next_outgoing()
    assert first == signing_timestamp(NOW_UNIX_S)
    assert state.next_outgoing() == first + 1  # faster than the clock ticks: still strictly up
    clock[0] -= 3600.0  # the clock steps back an hour
    assert state.next_outgoing() == first + 2
    # a restart with the clock still behind starts from the stored timestamp
    again = SigningState(SigningKey(secret=SECRET, timestamp=state.timestamp), unix_time=lambda: clock[0])
    assert again.next_outgoing() > first + 2


def test_verify_rejects_replays_and_stale_new_streams_and_forgeries_move_nothing() -> None:
    state = SigningState(SigningKey(secret=SECRET), unix_time=lambda: NOW_UNIX_S)
    now = signing_timestamp(NOW_UNIX_S)
    good = _signed_frame(SECRET, now + 10)
    assert state.verify(good, 1, 1) is SignatureVerdict.OK
    assert state.verify(good, 1, 1) is SignatureVerdict.REPLAY
    forged = _signed_frame(bytes(32), now + 10**9)  # wrong key, far-future timestamp
    assert state.verify(forged, 1, 1) is SignatureVerdict.BAD_HASH
    assert state.verify(_signed_frame(SECRET, now + 11), 1, 1) is SignatureVerdict.OK  # not locked out
    old = _signed_frame(SECRET, now - NEW_STREAM_SLACK_TICKS - 100, link_id=7)
    assert state.verify(old, 1, 1) is SignatureVerdict.STALE_STREAM
    recent = _signed_frame(SECRET, now - NEW_STREAM_SLACK_TICKS + 100, link_id=8)
    assert state.verify(recent, 1, 1) is SignatureVerdict.OK  # another link id is its own stream
    tampered = bytearray(_signed_frame(SECRET, now + 20))
    tampered[12] ^= 0x01  # a payload byte
    assert state.verify(bytes(tampered), 1, 1) is SignatureVerdict.BAD_HASH
    assert state.verify(b"\xfd\x01", 1, 1) is SignatureVerdict.BAD_HASH


def test_key_file_round_trips_in_px4s_40_byte_layout(tmp_path: Path) -> None:
    path = tmp_path / "mavlink-signing-key.bin"
    write_key_file(path, SigningKey(secret=SECRET, timestamp=123_456_789))
    data = path.read_bytes()
    assert data == SECRET + (123_456_789).to_bytes(8, "little")
    assert path.stat().st_mode & 0o777 == 0o600
    key = read_key_file(path)
    assert (key.secret, key.timestamp) == (SECRET, 123_456_789)
    assert SECRET.hex() not in repr(key)
    assert load_signing_key(key_hex="", key_file=str(path)) == key
    assert load_signing_key(key_hex="", key_file="") is None
    assert load_signing_key(key_hex=SECRET.hex(), key_file="") == SigningKey(secret=SECRET)


@pytest.mark.parametrize(
    ("content", "match"),
    [(b"\x01" * 39, "39 bytes"), (bytes(40), "all-zero"), (None, "cannot read")],
)
def test_bad_key_files_name_the_file_and_the_problem(
    tmp_path: Path, content: bytes | None, match: str
) -> None:
    path = tmp_path / "key.bin"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(SigningKeyError, match=match):
        read_key_file(path)
    with pytest.raises(SigningKeyError, match="not both"):
        load_signing_key(key_hex=SECRET.hex(), key_file=str(path))
