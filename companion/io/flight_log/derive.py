"""The ``zerotilt_msgs`` definitions and their codec, derived from the record dataclasses.

A record's message is its dataclass fields in order, one ``.msg`` line each, after a
``std_msgs/Header``. How a field's type maps to the wire:

==========================================  ==============================================
record field                                message field(s)
==========================================  ==============================================
``float`` / ``int`` / ``bool`` / ``str``    ``float64`` / ``int64`` / ``bool`` / ``string``
an ``enum.Enum`` with ``str`` values        ``string`` (the value)
``tuple[float, float, float]``              ``float64[3]``
``tuple[float, ...]``, a float64 ndarray    ``float64[]``
``int | None`` (a count)                    ``int64``, -1 for None
``bool | None``                             ``int8``: -1 None, 0 False, 1 True
``float | None``                            ``bool has_<name>`` then ``float64 <name>``
a nested record                             its fields, names prefixed ``<name>_``
a nested ``record | None``                  ``bool has_<name>`` then its fields (zeros for None)
``tuple[record, ...]``                      one array per field of the record (``axis[]``...)
==========================================  ==============================================

A :class:`MessageSpec` names the message and topic and may inline a nested record without a
prefix or rename a presence flag (to keep a field name the wire already had). Adding a field to a
logged record is that one edit: its message line, encoder and decoder follow.

Decoding goes by field name, so a log written with an older definition of a message (fields
missing, reordered or of another integer width; the definition is read from the log itself)
decodes too: a field the old message lacks takes the record's default, a missing presence flag
means present.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["MessageSpec", "OwnCodec", "WireField"]

_SCALARS: dict[type, str] = {float: "float64", int: "int64", bool: "bool", str: "string"}


@dataclass(frozen=True, kw_only=True)
class MessageSpec:
    """How one record type becomes one ``zerotilt_msgs`` message.

    ``inline``: dotted paths of nested records whose fields go in without a prefix;
    ``flags``: dotted path of an optional field -> the name of its presence flag (default
    ``has_<name>``); ``frame_id``: the header's frame; ``stamp``: the record's time for the
    header (default its ``t_s``).
    """

    record: type
    name: str
    topic: str
    frame_id: str = ""
    inline: frozenset[str] = frozenset()
    flags: Mapping[str, str] = field(default_factory=dict)
    stamp: Callable[[Any], float] | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class WireField:
    """One message field: its ``.msg`` type and name, and what it carries.

    ``kind``: "value" (a scalar or fixed/variable array), "count" (``int | None``), "tri"
    (``bool | None``), "flag" (presence of the optional value or group ``target``), "soa" (one
    field ``member`` of a tuple of records).
    """

    msg_type: str
    name: str
    kind: str
    py_type: Any = None
    target: str = ""
    member: str = ""


@dataclass(frozen=True, kw_only=True, slots=True)
class _Node:
    """A record field in the derived layout: a leaf (wire fields) or a nested group."""

    attr: str
    path: str
    leaf: tuple[WireField, ...] = ()
    group: _Group | None = None
    optional: bool = False
    flag: str = ""


@dataclass(frozen=True, kw_only=True, slots=True)
class _Group:
    cls: type
    nodes: tuple[_Node, ...]


def _optional_inner(tp: Any) -> tuple[Any, bool]:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0], True
    return tp, False


def _is_record(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _array_type(tp: Any) -> str | None:
    """The ``.msg`` type of a tuple or ndarray field, None when ``tp`` is not one."""
    origin = typing.get_origin(tp)
    if origin is np.ndarray:
        return "float64[]"
    if origin is not tuple:
        return None
    args = typing.get_args(tp)
    if len(args) == 2 and args[1] is Ellipsis and args[0] in _SCALARS:
        return f"{_SCALARS[args[0]]}[]"
    if args and all(a is float for a in args):
        return f"float64[{len(args)}]"
    return None


def _scalar_type(tp: Any) -> str | None:
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return "string"
    return _SCALARS.get(tp) if isinstance(tp, type) else None


def _layout(cls: type, spec: MessageSpec, prefix: str, path: str) -> _Group:
    hints = typing.get_type_hints(cls)
    nodes: list[_Node] = []
    for f in dataclasses.fields(cls):
        tp, optional = _optional_inner(hints[f.name])
        dotted = f"{path}{f.name}"
        name = f"{prefix}{f.name}"
        flag = spec.flags.get(dotted, f"has_{name}")
        if _is_record(tp):
            inner = prefix if dotted in spec.inline else f"{name}_"
            group = _layout(tp, spec, inner, f"{dotted}.")
            nodes.append(_Node(attr=f.name, path=dotted, group=group, optional=optional, flag=flag))
            continue
        args = typing.get_args(tp)
        if typing.get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis and _is_record(args[0]):
            inner = prefix if dotted in spec.inline else f"{name}_"
            leaf = tuple(
                WireField(
                    msg_type=f"{_leaf_type(mh)}[]",
                    name=f"{inner}{m.name}",
                    kind="soa",
                    py_type=mh,
                    member=m.name,
                )
                for m, mh in _record_fields(args[0])
            )
            nodes.append(_Node(attr=f.name, path=dotted, leaf=leaf, group=_Group(cls=args[0], nodes=())))
            continue
        wire = _leaf_type(tp)
        if optional and tp is int:
            leaf = (WireField(msg_type="int64", name=name, kind="count", py_type=int),)
        elif optional and tp is bool:
            leaf = (WireField(msg_type="int8", name=name, kind="tri", py_type=bool),)
        elif optional:
            leaf = (
                WireField(msg_type="bool", name=flag, kind="flag", target=name),
                WireField(msg_type=wire, name=name, kind="value", py_type=tp),
            )
        else:
            leaf = (WireField(msg_type=wire, name=name, kind="value", py_type=tp),)
        nodes.append(_Node(attr=f.name, path=dotted, leaf=leaf, optional=optional, flag=flag))
    return _Group(cls=cls, nodes=tuple(nodes))


def _record_fields(cls: type) -> list[tuple[dataclasses.Field[Any], Any]]:
    hints = typing.get_type_hints(cls)
    return [(f, hints[f.name]) for f in dataclasses.fields(cls)]


def _leaf_type(tp: Any) -> str:
    wire = _scalar_type(tp) or _array_type(tp)
    if wire is None:
        raise TypeError(f"no message field type for a record field of type {tp!r}")
    return wire


def _wire_fields(group: _Group) -> list[WireField]:
    out: list[WireField] = []
    for node in group.nodes:
        if node.group is not None and not node.leaf:
            if node.optional:
                out.append(WireField(msg_type="bool", name=node.flag, kind="flag", target=node.path))
            out += _wire_fields(node.group)
        else:
            out += node.leaf
    return out


_ZERO: dict[str, Any] = {"float64": 0.0, "int64": 0, "int8": 0, "bool": False, "string": ""}


def _zero_of(msg_type: str) -> Any:
    if msg_type.endswith("[]"):
        return [] if msg_type == "string[]" else np.zeros(0)
    if msg_type.startswith("float64["):
        return np.zeros(int(msg_type[8:-1]))
    return _ZERO[msg_type]


def _wire_value(wf: WireField, value: Any) -> Any:
    if wf.kind == "count":
        return -1 if value is None else int(value)
    if wf.kind == "tri":
        return -1 if value is None else int(bool(value))
    if isinstance(value, enum.Enum):
        return value.value
    if wf.msg_type == "string[]":
        return [str(v) for v in value]
    if "[" in wf.msg_type:
        return np.asarray(value, dtype=np.float64)
    return value


def _py_value(wf: WireField, raw: Any) -> Any:
    tp = wf.py_type
    if wf.kind == "count":
        return None if int(raw) < 0 else int(raw)
    if wf.kind == "tri":
        n = int(raw)
        if n not in (-1, 0, 1):
            raise ValueError(f"{wf.name} must be -1, 0 or 1, got {n}")
        return None if n < 0 else bool(n)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return tp(str(raw))
    if typing.get_origin(tp) is np.ndarray:
        return np.asarray(raw, dtype=np.float64)
    if typing.get_origin(tp) is tuple:
        elem = typing.get_args(tp)[0]
        return tuple(elem(v) for v in raw)
    return tp(raw)


class OwnCodec:
    """The derived definition, encoder and decoder of one record type's message."""

    def __init__(self, spec: MessageSpec) -> None:
        self.spec = spec
        self.typename = f"zerotilt_msgs/msg/{spec.name}"
        self._root = _layout(spec.record, spec, "", "")
        self.fields = tuple(_wire_fields(self._root))
        names = [f.name for f in self.fields]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup or "header" in names:
            raise TypeError(f"{spec.name}: message field names collide: {dup or ['header']}")

    @functools.cached_property
    def msg_text(self) -> str:
        """The ``.msg`` definition."""
        return "std_msgs/Header header\n" + "".join(f"{f.msg_type} {f.name}\n" for f in self.fields)

    def stamp_s(self, record: Any) -> float:
        """The header time of ``record``."""
        return float(self.spec.stamp(record) if self.spec.stamp is not None else record.t_s)

    def values(self, record: Any) -> dict[str, Any]:
        """The message's fields (without the header) for ``record``."""
        out: dict[str, Any] = {}
        self._put(self._root, record, out)
        return out

    def _put(self, group: _Group, obj: Any, out: dict[str, Any]) -> None:
        for node in group.nodes:
            value = None if obj is None else getattr(obj, node.attr)
            if node.leaf and node.group is not None:  # tuple of records: one array per member
                for wf in node.leaf:
                    out[wf.name] = _wire_value(wf, [getattr(v, wf.member) for v in value or ()])
            elif node.group is not None:
                if node.optional:
                    out[node.flag] = value is not None
                self._put(node.group, value, out)
            else:
                for wf in node.leaf:
                    if wf.kind == "flag":
                        out[wf.name] = value is not None
                    elif obj is None or (value is None and wf.kind == "value"):
                        out[wf.name] = _zero_of(wf.msg_type)
                    else:
                        out[wf.name] = _wire_value(wf, value)

    def record(self, msg: Any) -> Any:
        """The record a message carries (fields the message lacks take the record's defaults)."""
        return self._get(self._root, msg)

    def _get(self, group: _Group, msg: Any) -> Any:
        kwargs: dict[str, Any] = {}
        for node in group.nodes:
            if node.leaf and node.group is not None:
                if not all(hasattr(msg, wf.name) for wf in node.leaf):
                    continue  # an older message without this tuple: the record's default
                cols = [(wf, getattr(msg, wf.name)) for wf in node.leaf]
                n = len(cols[0][1])
                if any(len(raw) != n for _, raw in cols):
                    raise ValueError(f"{self.spec.name}.{node.attr}: member arrays differ in length")
                kwargs[node.attr] = tuple(
                    node.group.cls(**{wf.member: _py_value(wf, raw[i]) for wf, raw in cols}) for i in range(n)
                )
            elif node.group is not None:
                if node.optional and not bool(getattr(msg, node.flag, True)):
                    kwargs[node.attr] = None
                else:
                    kwargs[node.attr] = self._get(node.group, msg)
            else:
                value = self._leaf_value(node, msg)
                if value is not _MISSING:
                    kwargs[node.attr] = value
        return group.cls(**kwargs)

    def _leaf_value(self, node: _Node, msg: Any) -> Any:
        wf = node.leaf[-1]
        if not hasattr(msg, wf.name):
            return _MISSING
        if len(node.leaf) == 2 and not bool(getattr(msg, node.leaf[0].name, True)):
            return None
        return _py_value(wf, getattr(msg, wf.name))


_MISSING = object()
