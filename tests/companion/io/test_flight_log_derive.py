"""The zerotilt_msgs codec derived from record dataclasses: definition, encoding, decoding."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from companion.io.flight_log.derive import MessageSpec, OwnCodec


class Colour(enum.Enum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True, kw_only=True)
class Inner:
    speed_m_s: float
    vel_ned_m_s: tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class Mode:
    axis: str
    amplitude: float


@dataclass(frozen=True, kw_only=True)
class Everything:
    t_s: float
    n: int
    ok: bool
    name: str
    colour: Colour
    pos_ned_m: tuple[float, float, float]
    plan_m: tuple[float, ...]
    count: int | None
    wish: bool | None
    maybe_s: float | None
    inner: Inner
    other: Inner | None
    modes: tuple[Mode, ...]
    added_later: float = 2.5


CODEC = OwnCodec(MessageSpec(record=Everything, name="Everything", topic="/t", inline=frozenset({"inner"})))

DEFINITION = """std_msgs/Header header
float64 t_s
int64 n
bool ok
string name
string colour
float64[3] pos_ned_m
float64[] plan_m
int64 count
int8 wish
bool has_maybe_s
float64 maybe_s
float64 speed_m_s
float64[3] vel_ned_m_s
bool has_other
float64 other_speed_m_s
float64[3] other_vel_ned_m_s
string[] modes_axis
float64[] modes_amplitude
float64 added_later
"""


def store_with(text: str) -> Typestore:
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(text, CODEC.typename))
    return store


def through_cdr(store: Typestore, rec: Everything, text: str | None = None) -> Any:
    """``rec`` encoded with today's definition, or, with ``text``, as a log of that definition holds it."""
    values = CODEC.values(rec)
    if text is not None:
        names = {line.split()[1] for line in text.splitlines()[1:]}
        values = {k: v for k, v in values.items() if k in names}
    t = store.types
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id="")
    msg = t[CODEC.typename](header=header, **values)
    return store.deserialize_cdr(store.serialize_cdr(msg, CODEC.typename), CODEC.typename)


def example(*, empty: bool) -> Everything:
    return Everything(
        t_s=12.25,
        n=-3,
        ok=True,
        name="ä name",
        colour=Colour.BLUE,
        pos_ned_m=(1.0, -2.0, math.inf),
        plan_m=() if empty else (0.5, 0.25),
        count=None if empty else 7,
        wish=None if empty else False,
        maybe_s=None if empty else -0.0,
        inner=Inner(speed_m_s=1.5, vel_ned_m_s=(0.1, 0.2, 0.3)),
        other=None if empty else Inner(speed_m_s=2.0, vel_ned_m_s=(3.0, 2.0, 1.0)),
        modes=() if empty else (Mode(axis="roll", amplitude=0.1), Mode(axis="heave", amplitude=0.4)),
        added_later=9.0,
    )


def test_the_definition_is_the_fields_in_order_flattened() -> None:
    assert CODEC.msg_text == DEFINITION


@pytest.mark.parametrize("empty", [True, False])
def test_records_round_trip_through_cdr_exactly(empty: bool) -> None:
    rec = example(empty=empty)
    assert CODEC.record(through_cdr(store_with(DEFINITION), rec)) == rec


def test_a_message_of_an_older_definition_decodes_with_the_records_defaults() -> None:
    """Older: no ``added_later``, no presence flag for ``maybe_s``, ``n`` an int32, fields reordered."""
    lines = DEFINITION.splitlines()
    old = [line.replace("int64 n", "int32 n") for line in lines if "added_later" not in line]
    old.remove("bool has_maybe_s")
    old[1], old[2] = old[2], old[1]
    text = "\n".join(old) + "\n"
    rec = example(empty=False)
    back = CODEC.record(through_cdr(store_with(text), rec, text))
    assert back.added_later == 2.5
    assert back.maybe_s == rec.maybe_s
    assert back.n == rec.n
    assert back.modes == rec.modes


def test_member_arrays_of_different_lengths_are_a_decode_error() -> None:
    msg = through_cdr(store_with(DEFINITION), example(empty=False))
    msg.modes_amplitude = np.zeros(3)
    with pytest.raises(ValueError, match="differ in length"):
        CODEC.record(msg)


def test_a_spec_whose_names_collide_is_refused() -> None:
    @dataclass(frozen=True, kw_only=True)
    class Clash:
        speed_m_s: float
        inner: Inner

    with pytest.raises(TypeError, match="collide"):
        OwnCodec(MessageSpec(record=Clash, name="Clash", topic="/c", inline=frozenset({"inner"})))


def test_a_field_type_without_a_wire_form_is_refused() -> None:
    @dataclass(frozen=True, kw_only=True)
    class Odd:
        pairs: tuple[tuple[str, str], ...]

    with pytest.raises(TypeError, match="no message field type"):
        OwnCodec(MessageSpec(record=Odd, name="Odd", topic="/o"))
