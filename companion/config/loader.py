"""Load TOML files into the typed, frozen :class:`~companion.config.model.Config` — the one place.

Every problem in a file is collected and reported together; each message is one line naming the
file, the key, the offending value (shortened) and the allowed range with its unit. Values absent
from a file take the schema's default. No input raises anything but :class:`ConfigError`: bytes
that are not UTF-8, TOML nested too deep to parse, and numbers too large for a float are reported
like any other problem.

Files and flight logs written before a section was reorganised still load: the section's migration
(``MIGRATIONS``, a pure function of the old table) moves the old keys to their new place first, and
the loader logs which keys moved.

This is the schema check only; the checks that need several sections, other parsers or the
file system (URLs, keys, the pad layout, the logs directory, the calibration file) are
:func:`companion.config.checks.config_problems`.
"""

from __future__ import annotations

import dataclasses
import difflib
import logging
import math
import reprlib
import tomllib
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import tomli_w

from companion.config.errors import (
    ConfigError,
    ConfigFileError,
    ConfigRangeError,
    ConfigTypeError,
    UnknownKeyError,
)
from companion.config.model import Config
from companion.config.schema import ParamSpec, Tables, is_section, section_fields, tuple_item_type
from companion.config.sections.waves import Migration, migrate_waves

__all__ = [
    "config_from_mapping",
    "config_to_mapping",
    "dump_toml",
    "load_config",
    "loads_config",
    "raise_problems",
    "short_repr",
]

_LOG = logging.getLogger(__name__)

MIGRATIONS: Mapping[str, Callable[[Mapping[str, Any]], Migration]] = {"waves": migrate_waves}
"""Section name -> the pure function that moves its old keys to where they live now."""

_TYPE_NAMES = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}


def short_repr(value: Any) -> str:
    """``repr(value)`` cut to one short line (values in messages can be whole nested tables)."""
    short = reprlib.Repr()
    short.maxlevel, short.maxlist, short.maxdict = 2, 3, 3
    short.maxstring, short.maxother, short.maxlong = 40, 40, 40
    return short.repr(value)


def load_config(path: Path | str | None = None) -> Config:
    """Load ``path`` (or the schema defaults when None). Raises :class:`ConfigError` subclasses."""
    if path is None:
        return Config()
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ConfigFileError(f"{path}: cannot read config file: {err.strerror or err}") from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise ConfigFileError(
            f"{path}: not UTF-8 text: byte 0x{raw[err.start]:02x} at offset {err.start} (line {line})"
        ) from err
    return loads_config(text, source=str(path))


def loads_config(text: str, *, source: str = "<string>") -> Config:
    """Parse TOML text into a :class:`Config`; ``source`` names the file in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigFileError(f"{source}: not valid TOML: {err}") from err
    except RecursionError as err:
        raise ConfigFileError(f"{source}: not valid TOML: arrays or tables nested too deep") from err
    return config_from_mapping(data, source=source)


def config_from_mapping(data: Mapping[str, Any], *, source: str = "<mapping>") -> Config:
    """Validate a parsed mapping against the schema and build the frozen config."""
    problems: list[ConfigError] = []
    sections: dict[str, Any] = {}
    root_fields = {f.name: f for f in dataclasses.fields(Config)}
    data = _migrate(data, source, problems)
    for name, value in data.items():
        if name not in root_fields:
            problems.append(
                UnknownKeyError(
                    f"{source}: unknown section [{_name(name)}]; known sections: {', '.join(root_fields)}"
                )
            )
            continue
        if not isinstance(value, Mapping):
            problems.append(ConfigTypeError(f"{source}: [{name}] must be a table, got {short_repr(value)}"))
            continue
        section_cls = _section_type(name)
        sections[name] = _build_section(section_cls, value, f"{name}", source, problems)
    if problems:
        raise_problems(problems, source)
    return Config(**sections)


def _migrate(data: Mapping[str, Any], source: str, problems: list[ConfigError]) -> Mapping[str, Any]:
    """``data`` with each section's old keys moved (see :data:`MIGRATIONS`); a key given in both its
    old and its new place is a problem."""
    out = dict(data)
    for name, migrate in MIGRATIONS.items():
        section = out.get(name)
        if not isinstance(section, Mapping):
            continue
        moved = migrate(section)
        out[name] = moved.section
        problems.extend(ConfigRangeError(f"{source}: {clash}") for clash in moved.clashes)
        if moved.moved:
            _LOG.warning(
                "%s: old keys moved to their tables (`zerotilt config show --toml FILE` writes the new "
                "layout): %s",
                source,
                ", ".join(moved.moved),
            )
    return out


def config_to_mapping(cfg: Any) -> dict[str, Any]:
    """The config (or a section) as plain TOML-ready data; the inverse of :func:`config_from_mapping`."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if isinstance(value, Tables):
            out.update((name, config_to_mapping(record)) for name, record in value.items)
        elif dataclasses.is_dataclass(value):
            out[f.name] = config_to_mapping(value)
        elif isinstance(value, tuple):
            out[f.name] = [config_to_mapping(v) if dataclasses.is_dataclass(v) else v for v in value]
        else:
            out[f.name] = value
    return out


def dump_toml(cfg: Config) -> str:
    """The config as TOML text that :func:`loads_config` reads back to an equal config."""
    return tomli_w.dumps(config_to_mapping(cfg))


def _name(key: str) -> str:
    """A key as written in messages: bare when printable without spaces, else quoted and shortened."""
    return key if key and key.isprintable() and " " not in key and len(key) <= 40 else short_repr(key)


def _known(key: str, names: list[str]) -> str:
    """The schema's names closest to a misspelt ``key`` (all of them when there are few)."""
    if len(names) <= 8:
        return f"known: {', '.join(names)}"
    close = difflib.get_close_matches(key, names, n=3, cutoff=0.6)
    hint = f"did you mean {' or '.join(close)}? " if close else ""
    return f"{hint}`zerotilt config show` lists the {len(names)} known keys"


def _section_type(name: str) -> type[Any]:
    section_cls: type[Any] = typing.get_type_hints(Config)[name]
    return section_cls


def _build_section(
    cls: type[Any], data: Mapping[str, Any], where: str, source: str, problems: list[ConfigError]
) -> Any:
    fields = {f.name: (tp, spec) for f, tp, spec in section_fields(cls) if spec.tables is None}
    plugin = next(((f.name, spec.tables) for f, _, spec in section_fields(cls) if spec.tables), None)
    table_types = dict(plugin[1]()) if plugin is not None else {}
    tables: dict[str, Any] = {}
    kwargs: dict[str, Any] = {}
    for key, raw in data.items():
        if key in table_types:
            if not isinstance(raw, Mapping):
                got = short_repr(raw)
                problems.append(ConfigTypeError(f"{source}: [{where}.{key}] must be a table, got {got}"))
                continue
            tables[key] = _build_section(table_types[key], raw, f"{where}.{key}", source, problems)
            continue
        if key not in fields and isinstance(raw, Mapping) and table_types:
            tables_text = ", ".join(f"[{where}.{t}]" for t in table_types)
            problems.append(
                UnknownKeyError(f"{source}: unknown table [{where}.{_name(key)}]; known: {tables_text}")
            )
            continue
        if key not in fields:
            problems.append(
                UnknownKeyError(
                    f"{source}: unknown key {where}.{_name(key)} = {short_repr(raw)}; "
                    f"{_known(key, list(fields))}"
                )
            )
            continue
        tp, spec = fields[key]
        value = _coerce(tp, spec, raw, key=f"{where}.{key}", source=source, problems=problems)
        if value is not _INVALID:
            kwargs[key] = value
    if plugin is not None:
        kwargs[plugin[0]] = Tables(
            tuple((n, tables[n] if n in tables else t()) for n, t in table_types.items())
        )
    try:
        return cls(**kwargs)
    except (TypeError, ValueError, ArithmeticError) as err:  # a __post_init__ cross-field check
        problems.append(ConfigRangeError(f"{source}: [{where}] {err}"))
        return cls()


_INVALID = object()
_FLOAT_MAX = 1.7976931348623157e308  # an int beyond this has no float


def _coerce(tp: Any, spec: ParamSpec, raw: Any, *, key: str, source: str, problems: list[ConfigError]) -> Any:
    item_tp = tuple_item_type(tp)
    if item_tp is None:
        return _scalar(tp, spec, raw, key=key, source=source, problems=problems)
    if not isinstance(raw, list):
        problems.append(ConfigTypeError(f"{source}: {key} = {short_repr(raw)} must be an array"))
        return _INVALID
    if spec.length is not None and len(raw) != spec.length:
        problems.append(
            ConfigRangeError(
                f"{source}: {key} = {short_repr(raw)} must have exactly {spec.length} entries, got {len(raw)}"
            )
        )
        return _INVALID
    items: list[Any] = []
    for i, item in enumerate(raw):
        where = f"{key}[{i}]"
        if is_section(item_tp):
            if not isinstance(item, Mapping):
                problems.append(ConfigTypeError(f"{source}: {where} = {short_repr(item)} must be a table"))
                return _INVALID
            items.append(_build_section(item_tp, item, where, source, problems))
        else:
            value = _scalar(item_tp, spec, item, key=where, source=source, problems=problems)
            if value is _INVALID:
                return _INVALID
            items.append(value)
    return tuple(items)


def _prefix_choice(choices: tuple[str, ...], raw: object) -> bool:
    """A choice ending in ':' (``trace:``) admits any value that starts with it and names something."""
    return isinstance(raw, str) and any(
        c.endswith(":") and raw.startswith(c) and len(raw) > len(c) for c in choices
    )


def _scalar(tp: Any, spec: ParamSpec, raw: Any, *, key: str, source: str, problems: list[ConfigError]) -> Any:
    ok = isinstance(raw, tp) and not (tp is not bool and isinstance(raw, bool))
    if tp is float and isinstance(raw, int) and not isinstance(raw, bool):
        ok = True
    if not ok:
        problems.append(
            ConfigTypeError(
                f"{source}: {key} = {short_repr(raw)} must be {_TYPE_NAMES.get(tp, str(tp))}, "
                f"allowed {spec.range_text()}"
            )
        )
        return _INVALID
    choices = spec.allowed()
    if choices is not None and raw not in choices and not _prefix_choice(choices, raw):
        problems.append(ConfigRangeError(f"{source}: {key} = {short_repr(raw)} must be {spec.range_text()}"))
        return _INVALID
    if isinstance(raw, (int, float)) and not isinstance(raw, bool):
        bad = (
            (isinstance(raw, float) and not math.isfinite(raw))
            or (tp is float and abs(raw) > _FLOAT_MAX)
            or (spec.min is not None and raw < spec.min)
            or (spec.max is not None and raw > spec.max)
        )
        if bad:
            problems.append(
                ConfigRangeError(
                    f"{source}: {key} = {short_repr(raw)} is out of range; allowed {spec.range_text()}"
                )
            )
            return _INVALID
    return float(raw) if tp is float else raw


def raise_problems(problems: list[ConfigError], source: str) -> None:
    """Raise the one problem, or a :class:`ConfigError` listing them all (one line each)."""
    if len(problems) == 1:
        raise problems[0]
    lines = "\n".join(f"  - {p}" for p in problems)
    raise ConfigError(f"{source}: {len(problems)} problems:\n{lines}", tuple(problems))
