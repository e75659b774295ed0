"""Foreign data in: the deck's pose from ROS 1 ``.bag`` files and ROS 2 bags of other systems.

Supported message types on the chosen topic: ``geometry_msgs/msg/PoseStamped``,
``nav_msgs/msg/Odometry`` (its pose) and ``sensor_msgs/msg/Imu`` (orientation only; position
zero). ROS bags are ENU/FLU (REP 103); ``frame="ned"`` reads bags that already carry NED/FRD
poses. Times are the header stamps (the log time when a stamp is zero), relative to the first
message. Each pose becomes a :class:`~companion.core.records.DeckObservation`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import ReaderError as Reader1Error
from rosbags.rosbag2 import ReaderError as Reader2Error
from rosbags.serde import SerdeError

from companion.core.frames import Vec3, ned_from_enu
from companion.core.records import DeckObservation, RecordError
from companion.io.flight_log.errors import ForeignBagError
from companion.io.flight_log.mcap_scan import McapScan
from companion.io.flight_log.messages import build_typestore, euler_ned_frd_from_quat_enu_flu

__all__ = ["POSE_TYPES", "ForeignDeck", "read_foreign_deck"]

POSE_TYPES: tuple[str, ...] = (
    "geometry_msgs/msg/PoseStamped",
    "nav_msgs/msg/Odometry",
    "sensor_msgs/msg/Imu",
)
_PREFERRED_WORDS = ("deck", "pad", "boat", "ship", "vessel")


@dataclass(frozen=True, kw_only=True)
class ForeignDeck:
    """Deck observations read from a foreign bag, and what could not be read."""

    path: Path
    topic: str
    msgtype: str
    observations: tuple[DeckObservation, ...]
    problems: tuple[str, ...]


def _norm_type(msgtype: str) -> str:
    # ROS 1 names have no "/msg/" part: geometry_msgs/PoseStamped
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else msgtype


def _pick_topic(path: Path, topics: dict[str, str], topic: str | None) -> tuple[str, list[str]]:
    notes: list[str] = []
    usable = {t: ty for t, ty in topics.items() if _norm_type(ty) in POSE_TYPES}
    listing = ", ".join(f"{t} ({ty})" for t, ty in sorted(topics.items())) or "none"
    if topic is not None:
        if topic not in topics:
            raise ForeignBagError(f"{path}: no topic {topic!r} in the bag; topics: {listing}")
        if topic not in usable:
            raise ForeignBagError(
                f"{path}: topic {topic!r} has type {topics[topic]}, not one of {', '.join(POSE_TYPES)}"
            )
        return topic, notes
    if not usable:
        raise ForeignBagError(
            f"{path}: no deck-pose topic (types {', '.join(POSE_TYPES)}); topics: {listing}"
        )
    ranked = sorted(usable, key=lambda t: (not any(w in t.lower() for w in _PREFERRED_WORDS), t))
    if len(ranked) > 1:
        notes.append(
            f"{path}: several pose topics ({', '.join(ranked)}); using {ranked[0]} (choose with --topic)"
        )
    return ranked[0], notes


def _pose_of(msg: Any, msgtype: str) -> tuple[Vec3, tuple[float, float, float, float]]:
    if msgtype == "sensor_msgs/msg/Imu":
        q = msg.orientation
        return (0.0, 0.0, 0.0), (q.x, q.y, q.z, q.w)
    pose = msg.pose.pose if msgtype == "nav_msgs/msg/Odometry" else msg.pose
    p, q = pose.position, pose.orientation
    return (float(p.x), float(p.y), float(p.z)), (float(q.x), float(q.y), float(q.z), float(q.w))


def _euler_ned_direct(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n < 1e-9:
        raise ValueError(f"orientation quaternion must be finite and non-zero, got {(x, y, z, w)!r}")
    x, y, z, w = x / n, y / n, z / n, w / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def read_foreign_deck(
    path: Path | str,
    *,
    topic: str | None = None,
    frame: str = "enu",
    tilt_noise_rad: float = 0.01,
    pos_noise_m: float = 0.05,
) -> ForeignDeck:
    """Read the deck pose from a ROS 1 ``.bag``, a ROS 2 bag directory, or a bare ROS 2 ``.mcap``.

    ``topic`` None picks the pose topic (preferring names with deck/pad/boat/ship). Raises
    :class:`ForeignBagError` naming the file when the bag cannot be opened or has no such topic;
    unreadable messages are skipped and counted in ``problems``.
    """
    path = Path(path)
    if frame not in ("enu", "ned"):
        raise ForeignBagError(f"{path}: frame must be 'enu' or 'ned', got {frame!r}")
    if not path.exists():
        raise ForeignBagError(f"{path}: no such file or directory")
    if path.is_file() and path.suffix == ".mcap":
        raw, topics, problems = _scan_mcap(path, topic)
    else:
        raw, topics, problems = _any_reader(path, topic)
    chosen, msgtype, items = raw
    observations: list[DeckObservation] = []
    first_ns: int | None = None
    bad = 0
    for stamp, msg in items:
        try:
            pos, quat = _pose_of(msg, msgtype)
            if frame == "enu":
                roll, pitch, yaw = euler_ned_frd_from_quat_enu_flu(*quat)
                pos_ned = ned_from_enu(pos)
            else:
                roll, pitch, yaw = _euler_ned_direct(*quat)
                pos_ned = pos
            first_ns = stamp if first_ns is None else first_ns
            observations.append(
                DeckObservation(
                    t_s=(stamp - first_ns) / 1e9,
                    pos_ned_m=pos_ned,
                    roll_rad=roll,
                    pitch_rad=pitch,
                    yaw_rad=yaw,
                    tilt_noise_rad=tilt_noise_rad,
                    pos_noise_m=pos_noise_m,
                )
            )
        except (ValueError, RecordError, AttributeError):
            bad += 1
    if bad:
        problems.append(f"{path}: {bad} messages on {chosen} had non-finite or malformed poses; skipped")
    observations.sort(key=lambda o: o.t_s)
    if not observations:
        raise ForeignBagError(f"{path}: topic {chosen} holds no readable pose")
    _ = topics
    return ForeignDeck(
        path=path, topic=chosen, msgtype=msgtype, observations=tuple(observations), problems=tuple(problems)
    )


_Raw = tuple[str, str, list[tuple[int, Any]]]


def _stamp_or(msg: Any, log_ns: int) -> int:
    header = getattr(msg, "header", None)
    if header is None:
        return log_ns
    ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return ns if ns > 0 else log_ns


def _any_reader(path: Path, topic: str | None) -> tuple[_Raw, dict[str, str], list[str]]:
    problems: list[str] = []
    try:
        with AnyReader([path], default_typestore=build_typestore()) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            chosen, notes = _pick_topic(path, topics, topic)
            problems += notes
            msgtype = _norm_type(topics[chosen])
            conns = [c for c in reader.connections if c.topic == chosen]
            items: list[tuple[int, Any]] = []
            bad = 0
            it: Iterator[tuple[Any, int, bytes]] = reader.messages(connections=conns)
            while True:
                try:
                    conn, log_ns, data = next(it)
                except StopIteration:
                    break
                except (Reader1Error, Reader2Error, AnyReaderError, OSError, ValueError) as err:
                    problems.append(f"{path}: reading stopped early: {err}")
                    break
                try:
                    msg = reader.deserialize(data, conn.msgtype)
                except (AnyReaderError, SerdeError, ValueError) as err:
                    bad += 1
                    if bad == 1:
                        problems.append(f"{path}: a message on {chosen} does not decode: {err}")
                    continue
                items.append((_stamp_or(msg, log_ns), msg))
            if bad > 1:
                problems.append(f"{path}: {bad} messages on {chosen} did not decode")
    except (AnyReaderError, Reader1Error, Reader2Error, FileNotFoundError, IsADirectoryError) as err:
        kind = "ROS 1 bag" if path.suffix == ".bag" else "ROS 2 bag directory"
        raise ForeignBagError(f"{path}: cannot be read as a {kind}: {err}") from err
    return (chosen, msgtype, items), topics, problems


def _scan_mcap(path: Path, topic: str | None) -> tuple[_Raw, dict[str, str], list[str]]:
    store = build_typestore()
    scan = McapScan(path)
    by_topic: dict[str, list[tuple[int, bytes]]] = {}
    topics: dict[str, str] = {}
    for m in scan.messages():
        topics[m.channel.topic] = m.channel.schema_name
        by_topic.setdefault(m.channel.topic, []).append((m.log_time_ns, m.data))
    for ch in scan.channels.values():
        topics.setdefault(ch.topic, ch.schema_name)
    problems: list[str] = []
    if scan.problem is not None:
        if not topics:
            raise ForeignBagError(f"{path}: cannot be read as MCAP: {scan.problem}")
        problems.append(f"{path}: {scan.problem}")
    chosen, notes = _pick_topic(path, topics, topic)
    problems += notes
    msgtype = _norm_type(topics[chosen])
    items: list[tuple[int, Any]] = []
    bad = 0
    for log_ns, data in by_topic.get(chosen, []):
        try:
            msg = store.deserialize_cdr(data, msgtype)
        except (SerdeError, ValueError, IndexError) as err:
            bad += 1
            if bad == 1:
                problems.append(f"{path}: a message on {chosen} does not decode: {err}")
            continue
        items.append((_stamp_or(msg, log_ns), msg))
    return (chosen, msgtype, items), topics, problems
