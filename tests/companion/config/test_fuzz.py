"""No input crashes the config loader: every file gives a Config or ConfigErrors, one line each
naming a key or section (random bytes, non-UTF-8, deep nesting, every type in every key)."""

from __future__ import annotations

import dataclasses
import datetime
import typing
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.config import Config, ConfigError, load_config, loads_config
from companion.config.checks import config_problems
from companion.config.schema import is_section, section_fields, tuple_item_type

SECTIONS = [f.name for f in dataclasses.fields(Config)]
HINTS = typing.get_type_hints(Config)


def _keys() -> list[tuple[str, str, Any]]:
    """(section, key, nested section type or None) for every key of the schema."""
    out = []
    for name in SECTIONS:
        for f, tp, _spec in section_fields(HINTS[name]):
            item = tuple_item_type(tp)
            out.append((name, f.name, item if item is not None and is_section(item) else None))
    return out


KEYS = _keys()

SCALARS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=30),
    st.datetimes(max_value=datetime.datetime(9999, 1, 1)),
    st.dates(),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)


def _problem_lines(err: ConfigError) -> list[str]:
    return [str(p) for p in err.problems]


def _assert_clear(err: ConfigError) -> None:
    for line in _problem_lines(err):
        assert "\n" not in line, line
        assert len(line) < 600, line
        named = any(f"{s}." in line or f"[{s}" in line for s in SECTIONS) or "section [" in line
        assert named or "TOML" in line or "UTF-8" in line, line


def _load_all(text: str) -> None:
    """What `config check` does, short of printing: schema, then every cross-field check."""
    try:
        cfg = loads_config(text, source="fuzz.toml")
    except ConfigError as err:
        _assert_clear(err)
        return
    for problem in config_problems(cfg, source="fuzz.toml"):
        _assert_clear(problem)


@st.composite
def documents(draw: st.DrawFn) -> dict[str, Any]:
    """1-4 keys of the schema, each set to a value of any TOML type (tables of pad tags too)."""
    doc: dict[str, Any] = {}
    for _ in range(draw(st.integers(1, 4))):
        section, key, nested = draw(st.sampled_from(KEYS))
        if nested is not None and draw(st.booleans()):
            sub = [f.name for f, _tp, _s in section_fields(nested)]
            items = draw(st.lists(st.dictionaries(st.sampled_from(sub), VALUES, max_size=4), max_size=3))
            value: Any = items
        else:
            value = draw(VALUES)
        target = doc.setdefault(section, {})
        if isinstance(target, dict):
            target[key] = value
    if draw(st.booleans()):
        doc[draw(st.sampled_from([*SECTIONS, "zzz"]))] = draw(VALUES)  # a section that is not a table
    return doc


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_every_type_in_every_key_gives_a_config_or_clear_errors(doc: dict[str, Any]) -> None:
    try:
        loads_config(tomli_w.dumps(doc), source="fuzz.toml")
    except ConfigError as err:
        _assert_clear(err)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_config_check_of_random_documents_gives_clear_errors(doc: dict[str, Any]) -> None:
    """The cross-field checks (which build the controller) on what the schema lets through."""
    _load_all(tomli_w.dumps(doc))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_never_crash_the_loader(tmp_path_factory: pytest.TempPathFactory, data: bytes) -> None:
    path = tmp_path_factory.mktemp("fuzz") / "random.toml"
    path.write_bytes(data)
    try:
        load_config(path)
    except ConfigError as err:
        _assert_clear(err)


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("[]{}=.,'\"\n #abc01-+_:eE")), max_size=120))
def test_toml_looking_text_never_crashes_the_loader(text: str) -> None:
    _load_all(text)


@pytest.mark.parametrize("depth", [50, 900, 5000])
@pytest.mark.parametrize(
    "shape",
    [
        lambda n: "x = " + "[" * n + "]" * n,
        lambda n: "x = " + "{a = " * n + "1" + "}" * n,
        lambda n: "[" + ".".join(["a"] * n) + "]\n",
        lambda n: "[control]\nalpha_l = " + "[" * n + "1" + "]" * n,
    ],
)
def test_deep_nesting_is_a_config_error(depth: int, shape: Any) -> None:
    with pytest.raises(ConfigError) as info:
        loads_config(shape(depth), source="deep.toml")
    _assert_clear(info.value)


def test_non_utf8_file_names_the_byte(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes("[link]\nurl = 'caf\u00e9'\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin1\.toml: not UTF-8 text: byte 0xe9 at offset 17 \(line 2\)"):
        load_config(path)


def test_integer_too_large_for_a_float_is_out_of_range() -> None:
    with pytest.raises(ConfigError, match=r"control\.alpha_l = .* is out of range"):
        loads_config(f"[control]\nalpha_l = {2**1100}\n")
    with pytest.raises(ConfigError, match=r"sim\.seed = .* is out of range"):
        loads_config(f"[sim]\nseed = {2**1100}\n")


def test_a_huge_value_is_shortened_in_the_message() -> None:
    with pytest.raises(ConfigError) as info:
        loads_config("[link]\nurl = [" + ", ".join(["'" + "x" * 100 + "'"] * 50) + "]\n")
    (line,) = _problem_lines(info.value)
    assert line.startswith("<string>: link.url = ["), line
    assert len(line) < 300, line
