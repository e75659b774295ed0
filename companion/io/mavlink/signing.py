"""MAVLink 2 message signing, one implementation for the companion and the SITL.

- Keys: 32 bytes, from 64 hex digits (config) or from a key file in PX4's SD-card layout
  (``/mavlink/mavlink-signing-key.bin``: the 32-byte secret, then the 8-byte little-endian
  timestamp it last used, 40 bytes).
- Timestamps: units of 10 us since the signing epoch 2015-01-01T00:00:00Z. Ours never go back:
  each packet gets max(the wall clock, the last one + 1, the key file's timestamp), so a restart
  after a clock step or a burst of packets faster than 100 kHz still counts up; :meth:`SigningState.timestamp`
  is what to store back.
- Verification (:meth:`SigningState.verify`): the hash first, in constant time, and only then the
  replay state, so a forged packet cannot move a stream's timestamp and lock the real sender out.
  A stream is (link id, system, component); its timestamps must increase; a stream not seen before
  is accepted only within a minute of our own timestamp (the spec's rule), and our timestamp follows
  the newest accepted one.
"""

from __future__ import annotations

import contextlib
import enum
import hashlib
import hmac
import os
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from companion.io.errors import SigningKeyError

__all__ = [
    "KEY_BYTES",
    "KEY_FILE_BYTES",
    "NEW_STREAM_SLACK_TICKS",
    "PX4_UNSIGNED_ALLOWED",
    "SIGNING_EPOCH_UNIX_S",
    "SIGNING_TICKS_PER_S",
    "SignatureVerdict",
    "SigningKey",
    "SigningState",
    "load_signing_key",
    "parse_signing_key",
    "read_key_file",
    "signing_timestamp",
    "write_key_file",
]

SIGNING_EPOCH_UNIX_S = 1420070400.0  # 2015-01-01T00:00:00Z
SIGNING_TICKS_PER_S = 100_000  # one tick = 10 us
NEW_STREAM_SLACK_TICKS = 60 * SIGNING_TICKS_PER_S
KEY_BYTES = 32
KEY_FILE_BYTES = 40
_MAX_STREAMS = 256
_SIGNATURE_TRAILER = 13  # link id (1) + timestamp (6) + hash (6)
# message ids PX4 accepts unsigned on a signed link: HEARTBEAT, RADIO_STATUS, ADSB_VEHICLE, COLLISION
PX4_UNSIGNED_ALLOWED = frozenset({0, 109, 246, 247})


def signing_timestamp(unix_s: float) -> int:
    """The signing timestamp (10 us ticks since 2015-01-01) of a UNIX time; 0 before the epoch."""
    return max(0, int((unix_s - SIGNING_EPOCH_UNIX_S) * SIGNING_TICKS_PER_S))


@dataclass(frozen=True, kw_only=True, slots=True)
class SigningKey:
    """A secret and the lowest timestamp it may sign with next (0 when unknown)."""

    secret: bytes
    timestamp: int = 0

    def __post_init__(self) -> None:
        if len(self.secret) != KEY_BYTES:
            raise SigningKeyError(f"signing key must be {KEY_BYTES} bytes, got {len(self.secret)}")

    def __repr__(self) -> str:  # never print the secret
        return f"SigningKey(secret=<{KEY_BYTES} bytes>, timestamp={self.timestamp})"


def parse_signing_key(key_hex: str) -> bytes | None:
    """The 32-byte secret from 64 hex digits; None for the empty string (signing off)."""
    if not key_hex:
        return None
    try:
        key = bytes.fromhex(key_hex)
    except ValueError as err:
        raise SigningKeyError(f"signing key is not hex: {len(key_hex)} characters given") from err
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"signing key must be 32 bytes (64 hex digits), got {len(key)} bytes")
    return key


def read_key_file(path: str | Path) -> SigningKey:
    """A key file in PX4's layout (40 bytes: secret, then uint64 LE timestamp; 32 bytes: secret)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as err:
        raise SigningKeyError(f"cannot read signing key file {str(p)!r}: {err.strerror or err}") from err
    if len(data) not in (KEY_BYTES, KEY_FILE_BYTES):
        raise SigningKeyError(
            f"signing key file {str(p)!r} has {len(data)} bytes; PX4's layout is 40 (key + timestamp) or 32"
        )
    secret = data[:KEY_BYTES]
    if secret == bytes(KEY_BYTES):
        raise SigningKeyError(f"signing key file {str(p)!r} holds the all-zero key (PX4: signing disabled)")
    timestamp = int.from_bytes(data[KEY_BYTES:], "little") if len(data) == KEY_FILE_BYTES else 0
    return SigningKey(secret=secret, timestamp=timestamp)


def write_key_file(path: str | Path, key: SigningKey) -> None:
    """Write ``key`` in PX4's 40-byte layout, owner-only (0600), replacing the file atomically."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    data = key.secret + key.timestamp.to_bytes(8, "little")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        tmp.replace(p)
    except OSError as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise SigningKeyError(f"cannot write signing key file {str(p)!r}: {err.strerror or err}") from err


def load_signing_key(*, key_hex: str, key_file: str) -> SigningKey | None:
    """The configured key: from ``key_file`` or ``key_hex`` (not both); None when neither is set."""
    if key_hex and key_file:
        raise SigningKeyError("give the signing key as hex or as a key file, not both")
    if key_file:
        return read_key_file(key_file)
    secret = parse_signing_key(key_hex)
    return None if secret is None else SigningKey(secret=secret)


class SignatureVerdict(enum.Enum):
    """Why a signed frame was accepted or not."""

    OK = "ok"
    BAD_HASH = "bad hash"  # wrong key, tampered, or not a signed frame
    REPLAY = "replay"  # timestamp not newer than the stream's last
    STALE_STREAM = "stale stream"  # a new stream more than a minute behind us


class SigningState:
    """One link's signing: its key, link id, outgoing timestamp and the incoming streams.

    ``unix_time`` (UNIX seconds) is injectable for tests; the SITL passes the wall clock too, as
    PX4 uses its real-time clock.
    """

    def __init__(
        self,
        key: SigningKey,
        *,
        link_id: int = 0,
        unix_time: Callable[[], float] = time.time,
    ) -> None:
        if not 0 <= link_id <= 255:
            raise SigningKeyError(f"signing link id {link_id} outside 0..255")
        self.secret = key.secret
        self.link_id = link_id
        self._unix_time = unix_time
        self._last_tx = max(key.timestamp - 1, 0)
        self._local = max(key.timestamp, signing_timestamp(unix_time()))
        self._streams: OrderedDict[tuple[int, int, int], int] = OrderedDict()
        self.verdicts: dict[SignatureVerdict, int] = dict.fromkeys(SignatureVerdict, 0)

    @property
    def timestamp(self) -> int:
        """The next timestamp we may use (store it back into the key file on exit)."""
        return max(self._last_tx + 1, self._local)

    def next_outgoing(self) -> int:
        """The timestamp for the next packet we sign: strictly above every one used before."""
        now = signing_timestamp(self._unix_time())
        self._last_tx = max(now, self._last_tx + 1, self._local)
        self._local = max(self._local, self._last_tx)
        return self._last_tx

    def verify(self, frame: bytes | bytearray, src_system: int, src_component: int) -> SignatureVerdict:
        """Check a whole signed MAVLink 2 frame (its last 13 bytes are the signature block)."""
        verdict = self._verify(bytes(frame), src_system, src_component)
        self.verdicts[verdict] += 1
        return verdict

    def _verify(self, frame: bytes, src_system: int, src_component: int) -> SignatureVerdict:
        if len(frame) < _SIGNATURE_TRAILER + 12:
            return SignatureVerdict.BAD_HASH
        digest = hashlib.sha256(self.secret + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(digest, frame[-6:]):
            return SignatureVerdict.BAD_HASH
        link_id = frame[-_SIGNATURE_TRAILER]
        stamp = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, src_system, src_component)
        last = self._streams.get(stream)
        now = max(self._local, signing_timestamp(self._unix_time()))
        if last is not None and stamp <= last:
            return SignatureVerdict.REPLAY
        if last is None and stamp + NEW_STREAM_SLACK_TICKS < now:
            return SignatureVerdict.STALE_STREAM
        self._streams[stream] = stamp
        self._streams.move_to_end(stream)
        if len(self._streams) > _MAX_STREAMS:
            self._streams.popitem(last=False)
        self._local = max(now, stamp)
        return SignatureVerdict.OK
