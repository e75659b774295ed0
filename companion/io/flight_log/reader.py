"""Reading a zerotilt flight log back into our records, in the order the app wrote them.

Messages of our own types decode with the definitions the log itself carries (its MCAP schemas), so
a log written before a message gained, lost or reordered fields still reads.

A closed log and a log whose writer was killed read the same way: a forward scan of the MCAP file
(:mod:`.mcap_scan`), stopping at the first damaged record. What could not be read is listed in
``FlightLog.problems`` (each naming the file), never silently skipped.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from rosbags.serde import SerdeError
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore

from companion.core.records import RecordError
from companion.io.flight_log.errors import LogReadError, NotAZerotiltLogError
from companion.io.flight_log.mcap_scan import McapScan
from companion.io.flight_log.messages import OWN_CODECS, TOPIC_TYPES, Topic, decode
from companion.io.flight_log.records import LogRecord, RunInfo, TextLog

__all__ = ["FlightLog", "find_mcap", "read_flight_log", "read_run_info"]

_log = logging.getLogger(__name__)

R = TypeVar("R")


@dataclass(frozen=True, kw_only=True)
class FlightLog:
    """A log as read: records in write order, the run information, the text log (/rosout, kept
    apart from the records the app logged), and what went wrong."""

    path: Path
    run_info: RunInfo | None
    records: tuple[LogRecord, ...]
    topic_counts: dict[str, int]
    problems: tuple[str, ...]
    complete: bool
    text_log: tuple[TextLog, ...] = ()

    def of_type(self, cls: type[R]) -> list[R]:
        """The records of one type, in write order."""
        return [r for r in self.records if isinstance(r, cls)]


def find_mcap(path: Path | str) -> Path:
    """The MCAP file of a log given as its directory or as the file itself."""
    path = Path(path)
    if path.is_dir():
        own = path / f"{path.name}.mcap"
        if own.is_file():
            return own
        found = sorted(path.glob("*.mcap"))
        if not found:
            raise NotAZerotiltLogError(f"{path}: directory holds no .mcap file")
        return found[0]
    if not path.exists():
        raise LogReadError(f"{path}: no such file or directory")
    return path


_CURRENT = {c.typename: c.msg_text for c in OWN_CODECS.values()}
_OWN_TYPENAMES = frozenset(_CURRENT)


class _LogTypes:
    """A typestore holding the log's own definitions of our message types, each registered at its
    first message (the current definition when the log carries none). A log declares each type
    once; should one declare a type twice differently, the store is rebuilt for the newer."""

    def __init__(self) -> None:
        self._own: dict[str, str] = {}
        self.store = get_typestore(Stores.ROS2_HUMBLE)

    def use(self, typename: str, schema_text: str) -> None:
        if typename not in _OWN_TYPENAMES:
            return
        text = schema_text.split("\n====", 1)[0].strip() + "\n" if schema_text else _CURRENT[typename]
        known = self._own.get(typename)
        if known == text:
            return
        if known is not None:
            self.store = get_typestore(Stores.ROS2_HUMBLE)
            self.store.register(
                {k: v for t, d in self._own.items() if t != typename for k, v in _parse(d, t).items()}
            )
        self._own[typename] = text
        self.store.register(_parse(text, typename))


def _parse(text: str, typename: str) -> dict[str, Any]:
    return dict(get_types_from_msg(text, typename))


def _decode_all(
    mcap: Path, scan: McapScan, *, images: bool
) -> tuple[RunInfo | None, list[LogRecord], list[TextLog], Counter[str], list[str]]:
    types = _LogTypes()
    text: list[TextLog] = []
    records: list[LogRecord] = []
    counts: Counter[str] = Counter()
    problems: list[str] = []
    run_info: RunInfo | None = None
    offset_ns = 0
    undecodable: Counter[str] = Counter()
    for msg in scan.messages():
        topic = msg.channel.topic
        counts[topic] += 1
        expected = TOPIC_TYPES.get(topic)
        if expected is None or msg.channel.schema_name != expected:
            continue
        if topic == Topic.CAMERA_IMAGE and not images:
            continue
        try:
            types.use(expected, msg.channel.schema_text)
            decoded = decode(topic, types.store.deserialize_cdr(msg.data, expected), offset_ns)
        except (SerdeError, TypesysError, RecordError, ValueError, TypeError, IndexError, KeyError) as err:
            if not undecodable[topic]:
                problems.append(f"{mcap}: message on {topic} at {msg.log_time_ns} ns does not decode: {err}")
            undecodable[topic] += 1
            continue
        for rec in decoded:
            if isinstance(rec, RunInfo):
                run_info = run_info or rec
                offset_ns = run_info.epoch_offset_ns
            elif isinstance(rec, TextLog):
                text.append(rec)
            else:
                records.append(rec)
    problems += [f"{mcap}: {n} messages on {t} did not decode" for t, n in undecodable.items() if n > 1]
    return run_info, records, text, counts, problems


def read_flight_log(path: Path | str, *, images: bool = False) -> FlightLog:
    """Read a zerotilt log (directory or ``.mcap``). ``images=False`` skips camera frames.

    Raises :class:`LogReadError` when nothing can be read (not MCAP, not a zerotilt log); a damaged
    or truncated file yields what precedes the damage, with the damage in ``problems``.
    """
    mcap = find_mcap(path)
    scan = McapScan(mcap)
    run_info, records, text, counts, problems = _decode_all(mcap, scan, images=images)
    if scan.problem is not None:
        if not counts:
            raise LogReadError(f"{mcap}: {scan.problem}")
        problems.append(f"{mcap}: {scan.problem}; read {sum(counts.values())} messages before it")
    if run_info is None and not any(t in TOPIC_TYPES for t in counts):
        raise NotAZerotiltLogError(
            f"{mcap}: not a zerotilt flight log (no /zerotilt topics; topics: {', '.join(sorted(counts))}); "
            "read it as a foreign bag"
        )
    if run_info is None:
        problems.append(f"{mcap}: no {Topic.RUN_INFO} message: config and version unknown")
    for p in problems:
        _log.warning("flight log problem", extra={"problem": p})
    return FlightLog(
        path=mcap,
        run_info=run_info,
        records=tuple(records),
        topic_counts=dict(counts),
        problems=tuple(problems),
        complete=scan.complete,
        text_log=tuple(text),
    )


def read_run_info(path: Path | str) -> RunInfo | None:
    """The run information of a log (its first message) without reading the rest; None when the
    log cannot be read or does not start with it."""
    try:
        mcap = find_mcap(path)
    except LogReadError:
        return None
    types = _LogTypes()
    for msg in McapScan(mcap).messages():
        if msg.channel.topic != Topic.RUN_INFO:
            return None
        try:
            types.use(TOPIC_TYPES[Topic.RUN_INFO], msg.channel.schema_text)
            (info,) = decode(
                Topic.RUN_INFO, types.store.deserialize_cdr(msg.data, TOPIC_TYPES[Topic.RUN_INFO]), 0
            )
        except (SerdeError, TypesysError, RecordError, ValueError, TypeError, IndexError, KeyError):
            return None
        return info if isinstance(info, RunInfo) else None
    return None
