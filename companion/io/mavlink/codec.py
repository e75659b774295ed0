"""MAVLink 2 encode/decode over pymavlink's generated ``common`` dialect, hardened for hostile input.

pymavlink is used only to pack and parse (``parse_char`` on received bytes, ``<msg>_encode`` and
``send`` into a sink); no ``mavutil``, no blocking receive. :class:`MavlinkCodec`

- never raises on input: a frame failing its length or CRC check costs one byte, not the frame;
  with ``end_of_packet`` (one UDP datagram) an incomplete tail is rescanned and then dropped;
- drops MAVLink 1 frames (a MAVLink 2 link has no use for them, and they cannot be signed);
- with a key: signs every packet with a timestamp that never goes back and accepts a signed
  frame only through :meth:`SigningState.verify`; unsigned frames only for the message ids in
  ``unsigned_allowed`` (PX4: :data:`~companion.io.mavlink.signing.PX4_UNSIGNED_ALLOWED`) or all
  of them with ``accept_unsigned``. A signed frame that fails its check is never let through.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from struct import error as struct_error
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from companion.io.mavlink.signing import SignatureVerdict, SigningKey, SigningState

__all__ = ["CodecCounters", "MavlinkCodec"]

_log = logging.getLogger(__name__)


@dataclass(slots=True)
class CodecCounters:
    """What the decoder dropped, one reason each."""

    malformed: int = 0
    bad_signature: int = 0  # wrong key or tampered
    replayed: int = 0  # a timestamp not newer than its stream's, or a stale new stream
    unsigned: int = 0  # unsigned on a signed link and not allowed
    mavlink1: int = 0


class _Sink:
    """The file-like object pymavlink's encoder writes packed packets into."""

    def __init__(self, write: Callable[[bytes], None]) -> None:
        self.write = write


class _MAVLink(mavlink2.MAVLink):  # type: ignore[misc]
    """pymavlink's parser with the signature decision taken by :class:`SigningState`."""

    zt_signing: SigningState | None = None
    zt_counters: CodecCounters
    zt_unsigned_allowed: Callable[[int], bool]
    zt_signed_frame_failed = False

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        state = self.zt_signing
        if state is None:
            return False
        verdict = state.verify(msgbuf, srcSystem, srcComponent)
        if verdict is SignatureVerdict.OK:
            return True
        if verdict is SignatureVerdict.BAD_HASH:
            self.zt_counters.bad_signature += 1
        else:
            self.zt_counters.replayed += 1
        self.zt_signed_frame_failed = True  # read by the unsigned-frame callback that pymavlink calls next
        return False


def _any_message(_msg_id: int) -> bool:
    return True


def _unsigned_callback(mav: _MAVLink, msg_id: int) -> bool:
    if mav.zt_signed_frame_failed:  # a signed frame that failed: never accepted as "unsigned"
        mav.zt_signed_frame_failed = False
        return False
    if mav.zt_unsigned_allowed(msg_id):
        return True
    mav.zt_counters.unsigned += 1
    return False


class MavlinkCodec:
    """MAVLink 2 encode/decode for one endpoint (system/component id); optional signing.

    ``write`` receives each packed packet. ``decode`` returns the valid messages of the bytes given.
    """

    def __init__(
        self,
        *,
        system_id: int,
        component_id: int,
        write: Callable[[bytes], None],
        signing_key: SigningKey | None = None,
        signing_link_id: int = 0,
        accept_unsigned: bool = False,
        unsigned_allowed: frozenset[int] = frozenset(),
        unix_time: Callable[[], float] = time.time,
    ) -> None:
        self._mav = _MAVLink(_Sink(write), srcSystem=system_id, srcComponent=component_id)
        self._mav.robust_parsing = True
        self.counters = CodecCounters()
        self._mav.zt_counters = self.counters
        self.signing: SigningState | None = None
        if signing_key is not None:
            self.signing = SigningState(signing_key, link_id=signing_link_id, unix_time=unix_time)
            self._mav.zt_signing = self.signing
            allowed = _any_message if accept_unsigned else unsigned_allowed.__contains__
            self._mav.zt_unsigned_allowed = allowed
            signing = self._mav.signing
            signing.secret_key = signing_key.secret
            signing.link_id = signing_link_id
            signing.sign_outgoing = True
            signing.allow_unsigned_callback = _unsigned_callback

    @property
    def mav(self) -> Any:
        """The pymavlink encoder (``.<message>_encode(...)`` builds messages)."""
        return self._mav

    @property
    def malformed(self) -> int:
        return self.counters.malformed

    @property
    def bad_signature(self) -> int:
        """Every signed-link rejection: bad hash, replay, unsigned."""
        c = self.counters
        return c.bad_signature + c.replayed + c.unsigned

    def send(self, msg: Any) -> None:
        """Pack ``msg`` (signed with a fresh timestamp when signing is on) into ``write``."""
        if self.signing is not None:
            self._mav.signing.timestamp = self.signing.next_outgoing()
        self._mav.send(msg)

    def forward(self, msg: Any) -> bytes:
        """The bytes of a received message exactly as they came (signature included), to relay."""
        return bytes(msg.get_msgbuf())

    def decode(self, data: bytes, *, end_of_packet: bool) -> list[Any]:
        """Every complete, valid MAVLink 2 message in ``data`` (after what earlier calls left buffered).

        A frame that fails its length or CRC check costs one byte, not the frame: parsing resumes
        at the byte after its start marker, so a stray 0xFD cannot swallow the packets behind it.
        With ``end_of_packet`` (one UDP datagram) an incomplete tail is rescanned the same way and
        then dropped.
        """
        out: list[Any] = []
        pending = data
        while True:
            self._parse_into(pending, out)
            pending = b""
            if not (end_of_packet and self._mav.buf_len() > 0):
                return out
            self.counters.malformed += 1  # an unfinished frame at the end of a datagram
            pending = bytes(self._mav.buf[self._mav.buf_index + 1 :])
            self._reset_parser()

    def _parse_into(self, data: bytes, out: list[Any]) -> None:
        chunk = data
        while True:
            self._mav.zt_signed_frame_failed = False
            try:
                msg = self._mav.parse_char(chunk)
            except (mavlink2.MAVError, IndexError, struct_error, ValueError, AssertionError) as err:
                # robust_parsing turns decode errors into BAD_DATA; this is the belt to those braces
                self.counters.malformed += 1
                _log.debug("mavlink parser error", extra={"error": str(err)})
                self._reset_parser()
                return
            chunk = b""
            if msg is None:
                return
            if msg.get_type() != "BAD_DATA":
                if msg.get_msgbuf()[0] == mavlink2.PROTOCOL_MARKER_V1:
                    self.counters.mavlink1 += 1
                    continue
                out.append(msg)
                continue
            reason = str(getattr(msg, "reason", ""))
            if "signature" in reason:
                continue  # counted by the signature check or the unsigned callback
            self.counters.malformed += 1
            if reason != "Bad prefix" and len(msg.data) > 1:
                tail = bytes(self._mav.buf[self._mav.buf_index :])
                self._reset_parser()
                chunk = bytes(msg.data[1:]) + tail

    def _reset_parser(self) -> None:
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
        self._mav.have_prefix_error = False
