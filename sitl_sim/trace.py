"""Recorded decks: deck motion played from a file, resampled smoothly.

``--scenario trace:FILE`` flies on a recording instead of a generated sea. Two kinds of file:

* **CSV** with a header naming each column and its unit: ``t [s], roll [deg], pitch [deg],
  heave [m]`` (units in brackets or parentheses; ``t``/``time``, ``roll``, ``pitch`` and one of
  ``heave`` (up positive) or ``z``/``z_ned`` (down positive); time in s or ms, angles in rad or
  deg, heave in m, cm or mm; other columns are ignored). Roll and pitch are the deck's Z-Y-X Euler
  angles relative to NED (roll starboard down, pitch bow up), as the rest of the simulator uses.
* **MCAP or ROS bag** (read with rosbags): a ``geometry_msgs/msg/PoseStamped``,
  ``PoseWithCovarianceStamped`` or ``nav_msgs/msg/Odometry`` topic, ``trace:FILE@/topic`` (the
  first topic of those types when none is named). ROS poses are ENU / FLU (REP 103): the deck's
  NED roll is the ROS roll, its NED pitch the negated ROS pitch, its NED z the negated ROS z.

The samples (which may be uneven) are interpolated by a cubic spline through the record, so the
deck has continuous rates. Heave is taken about the record's mean (the boat's configured position
is the mean deck). Beyond the record the motion is played backwards, then forwards again (a
reflection: continuous, with the record's own spectrum), so an episode longer than the recording
never meets a jump or a frozen deck.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from companion.core.touchdown import deck_tilt_rad

__all__ = ["TraceDeck", "TraceError", "load_trace"]

FloatArray = npt.NDArray[np.float64]

_TIME_UNITS = {"s": 1.0, "ms": 1e-3}
_ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
_LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
_POSE_TYPES = (
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/Odometry",
)
_MIN_SAMPLES = 4
_MAX_ANGLE_RAD = 0.5 * math.pi


class TraceError(ValueError):
    """A deck recording that cannot be played: missing, malformed, too short, non-finite."""


@dataclass(frozen=True, kw_only=True)
class TraceDeck:
    """A recorded deck: ``sample(t)`` as :class:`sitl_sim.seas.DeckMotion` gives it, t = 0 at the
    record's first sample. ``scenario`` is ``trace:<file name>``."""

    scenario: str
    seed: int
    t_s: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    z_ned_m: FloatArray
    z_mean_ned_m: float = 0.0

    def __post_init__(self) -> None:
        arrays = [
            np.asarray(getattr(self, n), dtype=np.float64)
            for n in ("t_s", "roll_rad", "pitch_rad", "z_ned_m")
        ]
        n = arrays[0].size
        if any(a.ndim != 1 or a.size != n for a in arrays):
            raise TraceError("trace arrays must be 1-D and of one length")
        if n < _MIN_SAMPLES:
            raise TraceError(f"a trace needs at least {_MIN_SAMPLES} samples, got {n}")
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise TraceError("trace contains non-finite values")
        if np.any(np.diff(arrays[0]) <= 0.0):
            raise TraceError("trace times must be strictly increasing")
        if np.any(np.abs(arrays[1]) > _MAX_ANGLE_RAD) or np.any(np.abs(arrays[2]) > _MAX_ANGLE_RAD):
            raise TraceError("trace roll/pitch beyond 90 deg: are the angles in the unit the header says?")
        for name, arr in zip(("t_s", "roll_rad", "pitch_rad", "z_ned_m"), arrays, strict=True):
            frozen = arr.copy()
            frozen.flags.writeable = False
            object.__setattr__(self, name, frozen)
        t = self.t_s - self.t_s[0]
        z = self.z_ned_m - float(np.mean(self.z_ned_m))
        object.__setattr__(
            self, "_splines", tuple(CubicSpline(t, v) for v in (self.roll_rad, self.pitch_rad, z))
        )

    @property
    def duration_s(self) -> float:
        """Length of the record."""
        return float(self.t_s[-1] - self.t_s[0])

    def _fold(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Time inside the record for ``t`` (reflected beyond it) and d(folded)/dt (+1 or -1)."""
        d = self.duration_s
        u = np.mod(np.maximum(t, -t), 2.0 * d)  # before the start: the mirror image
        back = u > d
        return np.where(back, 2.0 * d - u, u), np.where(back, -1.0, 1.0) * np.where(t < 0.0, -1.0, 1.0)

    def sample(self, t_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(roll_rad, pitch_rad, z_ned_m)`` at ``t_s``, each shaped like ``t_s``."""
        t = np.asarray(t_s, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise TraceError("TraceDeck.sample needs finite times")
        u, _ = self._fold(t)
        r, p, z = (np.asarray(s(u), dtype=np.float64) for s in self._splines_())
        return r, p, self.z_mean_ned_m + z

    def rates(self, t_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(roll_rate_rad_s, pitch_rate_rad_s, z_rate_ned_m_s)`` at ``t_s``."""
        t = np.asarray(t_s, dtype=np.float64)
        u, sign = self._fold(t)
        r, p, z = (np.asarray(s(u, 1), dtype=np.float64) * sign for s in self._splines_())
        return r, p, z

    def tilt_rad(self, t_s: npt.ArrayLike) -> FloatArray:
        """Angle between the deck normal and the vertical, ``arccos(cos(roll) cos(pitch))``."""
        r, p, _ = self.sample(t_s)
        return deck_tilt_rad(r, p)

    def _splines_(self) -> tuple[CubicSpline, CubicSpline, CubicSpline]:
        splines: tuple[CubicSpline, CubicSpline, CubicSpline] = object.__getattribute__(self, "_splines")
        return splines


_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:[\[(]\s*([A-Za-z]+)\s*[\])])?\s*$")


def _column(header: list[str], names: tuple[str, ...]) -> tuple[int, str | None] | None:
    for i, h in enumerate(header):
        m = _HEADER.match(h)
        if m is None:
            continue
        if m.group(1).lower() in names:
            return i, (m.group(2).lower() if m.group(2) else None)
    return None


def _unit(kind: str, unit: str | None, table: dict[str, float], column: str) -> float:
    if unit is None:
        raise TraceError(f"CSV column {column!r} has no unit; write it as '{column} [{next(iter(table))}]'")
    if unit not in table:
        raise TraceError(
            f"CSV column {column!r}: unknown {kind} unit {unit!r}; use one of {', '.join(table)}"
        )
    return table[unit]


def _load_csv(path: Path) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    with path.open(newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise TraceError(f"{path}: empty CSV")
    header = rows[0]
    cols = {
        "t": _column(header, ("t", "time")),
        "roll": _column(header, ("roll",)),
        "pitch": _column(header, ("pitch",)),
        "heave": _column(header, ("heave",)),
        "z": _column(header, ("z", "z_ned")),
    }
    for need in ("t", "roll", "pitch"):
        if cols[need] is None:
            raise TraceError(f"{path}: no {need!r} column in the header {header!r}")
    if cols["heave"] is None and cols["z"] is None:
        raise TraceError(f"{path}: no 'heave' (up) or 'z' (NED, down) column in the header {header!r}")
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:]], dtype=np.float64)
    except ValueError as err:
        raise TraceError(f"{path}: a value is not a number ({err})") from err
    if data.ndim != 2 or data.shape[0] < _MIN_SAMPLES or data.shape[1] < len(header):
        raise TraceError(f"{path}: need at least {_MIN_SAMPLES} complete rows of {len(header)} columns")

    def col(key: str, kind: str, table: dict[str, float]) -> FloatArray:
        c = cols[key]
        assert c is not None
        return np.asarray(data[:, c[0]] * _unit(kind, c[1], table, key), dtype=np.float64)

    t = col("t", "time", _TIME_UNITS)
    roll = col("roll", "angle", _ANGLE_UNITS)
    pitch = col("pitch", "angle", _ANGLE_UNITS)
    z = col("z", "length", _LENGTH_UNITS) if cols["z"] is not None else -col("heave", "length", _LENGTH_UNITS)
    return t, roll, pitch, z


def _euler_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float]:
    """Z-Y-X roll and pitch of a unit quaternion."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


def _load_bag(path: Path, topic: str | None) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    rows: list[tuple[float, float, float, float]] = []
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            conns = [c for c in reader.connections if c.msgtype in _POSE_TYPES]
            if topic is not None:
                conns = [c for c in conns if c.topic == topic]
            if not conns:
                have = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
                want = f"topic {topic!r}" if topic else "a pose topic"
                raise TraceError(f"{path}: no {want} of type {', '.join(_POSE_TYPES)}; it has {have}")
            conn = conns[0]
            for c, t_ns, raw in reader.messages(connections=[conn]):
                msg: Any = reader.deserialize(raw, c.msgtype)
                pose = msg.pose.pose if c.msgtype != "geometry_msgs/msg/PoseStamped" else msg.pose
                stamp = msg.header.stamp
                t = stamp.sec + 1e-9 * stamp.nanosec if stamp.sec or stamp.nanosec else 1e-9 * t_ns
                q = pose.orientation
                r_enu, p_enu = _euler_from_quaternion(q.x, q.y, q.z, q.w)
                rows.append((t, r_enu, -p_enu, -pose.position.z))
    except (AnyReaderError, KeyError, AttributeError, ValueError) as err:
        if isinstance(err, TraceError):
            raise
        raise TraceError(f"{path}: cannot read the bag: {err}") from err
    rows.sort()
    arr = np.array(rows, dtype=np.float64).reshape(-1, 4)
    keep = np.concatenate(([True], np.diff(arr[:, 0]) > 0.0)) if arr.shape[0] else np.zeros(0, dtype=bool)
    arr = arr[keep]
    return arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]


def load_trace(spec: str, *, seed: int = 0) -> TraceDeck:
    """The deck of ``spec`` = ``FILE`` or ``FILE@/topic`` (the part after ``trace:``).

    Raises :class:`TraceError` with the reason for a missing, malformed or unusable file."""
    file_part, _, topic = spec.partition("@")
    path = Path(file_part).expanduser()
    if not file_part or not path.exists():
        raise TraceError(f"deck recording {file_part!r} not found")
    if path.suffix.lower() == ".csv":
        t, roll, pitch, z = _load_csv(path)
    else:
        t, roll, pitch, z = _load_bag(path, topic or None)
    return TraceDeck(
        scenario=f"trace:{path.name}", seed=seed, t_s=t, roll_rad=roll, pitch_rad=pitch, z_ned_m=z
    )
