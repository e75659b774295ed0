"""Parameter declarations: every parameter has a type, default, unit, range and description.

A config section is a frozen dataclass whose fields are declared with :func:`param` (scalars and
tuples of scalars) or :func:`table_list` (a tuple of nested frozen dataclasses, written in TOML as an
array of tables). The field's annotation is its type; the metadata carries the rest, the way PX4's
``*_params.yaml`` declares each parameter.

Supported field types: ``float``, ``int``, ``bool``, ``str``, ``tuple[float, ...]``,
``tuple[int, ...]``, ``tuple[str, ...]`` and ``tuple[<section dataclass>, ...]``.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "ParamSpec",
    "param",
    "param_spec",
    "section_fields",
    "table_list",
]

_META_KEY = "zerotilt_param"


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    """Everything the loader and `zerotilt config show` need to know about one parameter."""

    unit: str
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    length: int | None = None  # exact tuple length, when fixed

    def range_text(self) -> str:
        """Human-readable allowed range, with the unit (``[0.5, 60] s``)."""
        unit = f" {self.unit}" if self.unit and self.unit != "-" else ""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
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
    choices: tuple[str, ...] | None = None,
    length: int | None = None,
) -> Any:
    """Declare a scalar or tuple-of-scalars parameter (use as a dataclass field default)."""
    spec = ParamSpec(unit=unit, description=description, min=min, max=max, choices=choices, length=length)
    return field(default=default, metadata={_META_KEY: spec})


def table_list(default: tuple[Any, ...], *, description: str) -> Any:
    """Declare a tuple of nested section records, written in TOML as ``[[section.key]]`` tables."""
    spec = ParamSpec(unit="-", description=description)
    return field(default=default, metadata={_META_KEY: spec})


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
