"""The README's generated Results section: entries read, intervals right, markers respected."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from benchmarks.results_readme import (
    BEGIN_MARK,
    END_MARK,
    ResultsError,
    load_entries,
    readme_section,
    replace_section,
)
from companion.cli import main

_CELL = {
    "scenario": "harsh",
    "wind_m_s": 7.0,
    "method": "mpc-ne",
    "fidelity": "fast",
    "n": 25,
    "within_deg": {"5": 0.52, "10": 0.96, "15": 1.0, "20": 1.0},
    "median_tilt_deg": 4.98,
    "failures": 0,
    "unsafe": 1,
    "gate_to_touchdown_s": {"median": 7.2, "p90": 23.85},
    "aborts_per_landing": 0.16,
    "wave_offs_per_landing": 2.25,
}


def _entry(root: Path, name: str = "fast-harsh-7", cells: list[dict[str, object]] | None = None) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "entry.toml").write_text(
        'title = "Fast"\ncommand = "zerotilt campaign --seed 10000"\ncommit = "abc1234"\n'
        'machine = "AMD EPYC, 2 vCPU"\ndate = "2026-12-17"\n',
        encoding="utf-8",
    )
    (folder / "summary.json").write_text(json.dumps({"cells": [_CELL] if cells is None else cells}))
    return folder


def _wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def test_row_carries_shares_with_wilson_intervals_and_the_command(tmp_path: Path) -> None:
    _entry(tmp_path)
    section = readme_section(load_entries(tmp_path))
    lo, hi = _wilson(24, 25)
    assert f"96 % [{100 * lo:.0f}-{100 * hi:.0f}]" in section
    lo5, hi5 = _wilson(13, 25)
    assert f"52 % [{100 * lo5:.0f}-{100 * hi5:.0f}]" in section
    assert "| 1 | harsh | 7 m/s | fast | mpc-ne | 25 |" in section
    assert "| 0 | 1 | 5.0° | 24 s | 0.16 | 2.25 |" in section
    assert "`zerotilt campaign --seed 10000`" in section
    assert "commit `abc1234`" in section


def test_missing_provenance_is_an_error_naming_the_keys(tmp_path: Path) -> None:
    folder = _entry(tmp_path)
    (folder / "entry.toml").write_text('title = "x"\n', encoding="utf-8")
    with pytest.raises(ResultsError, match="command, commit, machine, date"):
        load_entries(tmp_path)


def test_entry_without_cells_and_broken_json_are_errors(tmp_path: Path) -> None:
    _entry(tmp_path, cells=[])
    with pytest.raises(ResultsError, match="no cells"):
        load_entries(tmp_path)
    (tmp_path / "fast-harsh-7" / "summary.json").write_text("{", encoding="utf-8")
    with pytest.raises(ResultsError, match="fast-harsh-7"):
        load_entries(tmp_path)


def test_replace_section_keeps_the_rest_and_needs_both_markers() -> None:
    readme = f"# t\n\nintro\n{BEGIN_MARK}\nold table\n{END_MARK}\n\n## after\n"
    out = replace_section(readme, "new table")
    assert out == f"# t\n\nintro\n{BEGIN_MARK}\nnew table\n{END_MARK}\n\n## after\n"
    with pytest.raises(ResultsError, match="markers"):
        replace_section("# no markers\n", "x")


def test_cli_writes_the_readme_and_fails_cleanly_without_entries(tmp_path: Path) -> None:
    _entry(tmp_path / "results")
    readme = tmp_path / "README.md"
    readme.write_text(f"a\n{BEGIN_MARK}\n{END_MARK}\nb\n", encoding="utf-8")
    assert main(["results", "readme", "--results", str(tmp_path / "results"), "--write", str(readme)]) == 0
    text = readme.read_text(encoding="utf-8")
    assert "| 1 | harsh |" in text
    assert text.endswith(f"{END_MARK}\nb\n")
    assert main(["results", "readme", "--results", str(tmp_path / "empty")]) == 1
