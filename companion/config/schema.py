"""Parameter declarations: every parameter has a type, default, unit, range and description.

A config section is a frozen dataclass whose fields are declared with :func:`param` (scalars and
tuples of scalars), :func:`table_list` (a tuple of nested frozen dataclasses, written in TOML as an
array of tables) or :func:`plugin_tables` (one sub-table per plugin of a registry, ``[waves.lsq-kf]``).
The field's annotation is its type; the metadata carries the rest, the way PX4's ``*_params.yaml``
declares each parameter.

Supported field types: ``float``, ``int``, ``bool``, ``str``, ``tuple[float, ...]``,
``tuple[int, ...]``, ``tuple[str, ...]``, ``tuple[<section dataclass>, ...]`` and :class:`Tables`.

A plugin's choices and tables come from its registry through a function called when a config is
built or shown, not when this package is imported: the registries live in the core, which imports
the config.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

__all__ = [
    "ParamSpec",
    "Tables",
    "param",
    "param_spec",
    "plugin_tables",
    "section_fields",
    "table_list",
]

T = TypeVar("T")
ChoicesFn = Callable[[], tuple[str, ...]]
TablesFn = Callable[[], Mapping[str, type[Any]]]

_META_KEY = "zerotilt_param"


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    """Everything the loader and `zerotilt config show` need to know about one parameter."""

    unit: str
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | ChoicesFn | None = None
    length: int | None = None  # exact tuple length, when fixed
    tables: TablesFn | None = None  # plugin_tables(): table name -> its record type

    def allowed(self) -> tuple[str, ...] | None:
        """The choices, read from their registry when they come from one."""
        return self.choices() if callable(self.choices) else self.choices

    def range_text(self) -> str:
        """Human-readable allowed range, with the unit (``[0.5, 60] s``)."""
        unit = f" {self.unit}" if self.unit and self.unit != "-" else ""
        choices = self.allowed()
        if choices is not None:
            return "one of " + ", ".join(repr(c) for c in choices)
        if self.min is None and self.max is None:
            return "any value"
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        return f"[{lo}, {hi}]{unit}"


def param(
    default: Any,
    *,
    unit: str,
    description: str,
    min: float | None = None,
    max: float | None = None,
    choices: tuple[str, ...] | ChoicesFn | None = None,
    length: int | None = None,
) -> Any:
    """Declare a scalar or tuple-of-scalars parameter (use as a dataclass field default).
    ``choices`` may be a function returning them (a registry's names)."""
    spec = ParamSpec(unit=unit, description=description, min=min, max=max, choices=choices, length=length)
    return field(default=default, metadata={_META_KEY: spec})


def table_list(default: tuple[Any, ...], *, description: str) -> Any:
    """Declare a tuple of nested section records, written in TOML as ``[[section.key]]`` tables."""
    spec = ParamSpec(unit="-", description=description)
    return field(default=default, metadata={_META_KEY: spec})


@dataclass(frozen=True)
class Tables:
    """A section's plugin sub-tables: ``(name, record)`` pairs in registry order, one record type each.

    ``get(LsqKfConfig)`` is the record of that type; ``with_record(record)`` a copy with it replaced."""

    items: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def defaults(cls, tables: Mapping[str, type[Any]]) -> Tables:
        """Every table at its schema defaults."""
        return cls(tuple((name, record_type()) for name, record_type in tables.items()))

    def names(self) -> tuple[str, ...]:
        """The table names, in order."""
        return tuple(name for name, _ in self.items)

    def get(self, record_type: type[T]) -> T:
        """The record of ``record_type``; :class:`KeyError` when no table has that type."""
        for _, record in self.items:
            if type(record) is record_type:
                found: T = record
                return found
        raise KeyError(f"no table of type {record_type.__name__}; tables: {', '.join(self.names())}")

    def with_record(self, record: Any) -> Tables:
        """A copy with the table of ``record``'s type replaced by ``record``."""
        self.get(type(record))
        return Tables(tuple((n, record if type(r) is type(record) else r) for n, r in self.items))


def plugin_tables(tables: TablesFn, *, description: str) -> Any:
    """Declare one sub-table per plugin of a registry (``tables()``: name -> record type), written in
    TOML as ``[section.name]``; a plugin without parameters has no entry."""
    spec = ParamSpec(unit="-", description=description, tables=tables)
    return field(default_factory=lambda: Tables.defaults(tables()), metadata={_META_KEY: spec})


def param_spec(f: dataclasses.Field[Any]) -> ParamSpec:
    """The :class:`ParamSpec` of a dataclass field; a field declared without one is a schema bug."""
    spec = f.metadata.get(_META_KEY)
    if not isinstance(spec, ParamSpec):
        raise TypeError(f"field {f.name!r} is not declared with param() or table_list()")
    return spec


def section_fields(cls: type[Any]) -> list[tuple[dataclasses.Field[Any], Any, ParamSpec]]:
    """(field, resolved type, spec) for every field of a section dataclass, in declaration order."""
    hints = typing.get_type_hints(cls)
    return [(f, hints[f.name], param_spec(f)) for f in dataclasses.fields(cls)]


def tuple_item_type(tp: Any) -> Any | None:
    """The item type of ``tuple[X, ...]``, or None when ``tp`` is not a homogeneous tuple."""
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
    return None


def is_section(tp: Any) -> bool:
    """True for a dataclass type used as a nested section record."""
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)
