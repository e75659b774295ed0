"""Plugin tables: typed lookup by record type, replacement keeps the others."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from companion.config.schema import Tables, param


@dataclass(frozen=True, kw_only=True)
class _A:
    x: float = param(1.0, unit="-", description="x")


@dataclass(frozen=True, kw_only=True)
class _B:
    y: int = param(2, unit="-", description="y")


def test_tables_get_by_type_and_replace_one() -> None:
    tables = Tables.defaults({"a": _A, "b": _B})
    assert tables.names() == ("a", "b")
    assert tables.get(_B).y == 2
    changed = tables.with_record(_A(x=3.0))
    assert changed.get(_A).x == 3.0
    assert changed.get(_B) is tables.get(_B)
    assert tables.get(_A).x == 1.0, "the original is unchanged"
    with pytest.raises(KeyError, match="no table of type int"):
        tables.get(int)
