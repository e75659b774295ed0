"""The shared codec: MAVLink 1 dropped, PX4's unsigned allow-list, signed frames only through the check."""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as m

from companion.io.mavlink import PX4_UNSIGNED_ALLOWED, MavlinkCodec, SigningKey, signing_timestamp

SECRET = bytes(range(32))


def _codec(**kw: object) -> tuple[MavlinkCodec, list[bytes]]:
    sent: list[bytes] = []
    return MavlinkCodec(system_id=1, component_id=1, write=sent.append, **kw), sent  # type: ignore[arg-type]


def _peer(*, secret: bytes | None = None, timestamp: int | None = None) -> m.MAVLink:
    mav = m.MAVLink(None, srcSystem=1, srcComponent=191)
    if secret is not None:
        mav.signing.secret_key = secret
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = signing_timestamp(time.time()) if timestamp is None else timestamp
    return mav


def _pack(mav: m.MAVLink, msg: m.MAVLink_message, *, v1: bool = False) -> bytes:
    data = bytes(msg.pack(mav, force_mavlink1=v1))
    mav.seq = (mav.seq + 1) % 256
    return data


def test_mavlink1_frames_are_dropped_and_counted() -> None:
    codec, _ = _codec()
    peer = _peer()
    v1 = _pack(peer, peer.heartbeat_encode(2, 12, 0, 4 << 16, 4), v1=True)
    v2 = _pack(peer, peer.heartbeat_encode(2, 12, 0, 4 << 16, 4))
    assert v1[0] == m.PROTOCOL_MARKER_V1
    assert [x.get_type() for x in codec.decode(v1 + v2, end_of_packet=True)] == ["HEARTBEAT"]
    assert codec.counters.mavlink1 == 1


def test_signed_link_takes_only_the_allow_list_unsigned_and_never_a_bad_signature() -> None:
    codec, _ = _codec(signing_key=SigningKey(secret=SECRET), unsigned_allowed=PX4_UNSIGNED_ALLOWED)
    plain = _peer()
    hb = _pack(plain, plain.heartbeat_encode(6, 8, 0, 0, 4))
    arm = _pack(plain, plain.command_long_encode(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0))
    assert [x.get_type() for x in codec.decode(hb + arm, end_of_packet=True)] == ["HEARTBEAT"]
    assert codec.counters.unsigned == 1
    wrong = _peer(secret=bytes(32))
    bad_hb = _pack(wrong, wrong.heartbeat_encode(6, 8, 0, 0, 4))
    assert codec.decode(bad_hb, end_of_packet=True) == []  # allow-listed id, but a failed signature
    assert codec.counters.bad_signature == 1
    good = _peer(secret=SECRET)
    frame = _pack(good, good.command_long_encode(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0))
    assert [x.get_type() for x in codec.decode(frame, end_of_packet=True)] == ["COMMAND_LONG"]
    assert codec.decode(frame, end_of_packet=True) == []  # the same bytes again: a replay
    assert codec.counters.replayed == 1


def test_outgoing_packets_carry_fresh_timestamps_a_peer_accepts() -> None:
    codec, sent = _codec(signing_key=SigningKey(secret=SECRET), signing_link_id=3)
    for _ in range(3):
        codec.send(codec.mav.heartbeat_encode(2, 12, 0, 0, 4))
    receiver, _ = _codec(signing_key=SigningKey(secret=SECRET))
    got = [receiver.decode(p, end_of_packet=True) for p in sent]
    assert [len(g) for g in got] == [1, 1, 1]
    stamps = [int.from_bytes(p[-12:-6], "little") for p in sent]
    assert stamps == sorted(set(stamps))
    assert abs(stamps[0] - signing_timestamp(time.time())) < 5 * 100_000  # within 5 s of the wall clock
    assert all(p[-13] == 3 for p in sent)
    assert codec.forward(got[0][0]) == sent[0]
