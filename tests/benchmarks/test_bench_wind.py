"""`zerotilt bench wind`: the probe's per-tick figures on a short windy flight, the JSON and the table."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from benchmarks.bench_wind import register


def test_a_short_windy_flight_reports_its_lean_into_the_wind_and_the_table(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    out = tmp_path / "wind.json"
    args = parser.parse_args(
        ["wind", "--winds", "0", "10", "--n", "1", "--seed", "3", "--max-sim-s", "4", "--json", str(out)]
    )
    assert args.func(args) == 0
    rows = json.loads(out.read_text())
    labels = [(r["label"], r["wind_m_s"], r["n"]) for r in rows]
    assert labels == [("baseline", 0.0, 1), ("baseline", 10.0, 1)]
    calm, windy = rows
    # 10 m/s of drag on a 4 kg drone needs ~13 deg of lean into the wind; calm air needs none
    assert calm["tilt_p50_deg"] < 5.0
    assert 8.0 < windy["into_wind_p50_deg"] < 25.0
    assert windy["tilt_p50_deg"] > calm["tilt_p50_deg"]
    assert 0.0 <= windy["out_of_view_pct"] <= 100.0
    assert windy["outcomes"] == {"timeout": 1}  # 4 s is too short to land


def test_spells_out_of_view_are_timed() -> None:
    from benchmarks.bench_wind import WindProbe

    probe = WindProbe()
    for t, out in ((0.0, False), (1.0, True), (1.05, True), (1.5, False), (2.0, True), (2.2, False)):
        probe._out_of_view(t, out)
    assert probe.out_runs_s == pytest.approx([0.5, 0.2])


def test_the_tables_name_every_column_once() -> None:
    from benchmarks.bench_wind import WindProbe, format_tables, summarise

    row = summarise("x", 12.0, [], [WindProbe()], 0.0)
    text = format_tables([row])
    assert "| 12 | x | 0 | 0 | 0 | 0.00 | 0 | 0.00 | -/-/- |  |" in text
    assert text.count("TILTMAX %") == 1


def test_candidate_configs_parse_through_the_zerotilt_command_line(tmp_path: Path) -> None:
    """``zerotilt bench wind --config A B``: the candidates are not taken for the one ``--config``
    file the CLI reads its logging settings from (a list there crashed before any landing)."""
    from companion.cli import build_parser, logging_settings

    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text("[wind]\nfeed_forward = false\n")
    b.write_text("[sim]\nairwake = true\n")
    args = build_parser().parse_args(["bench", "wind", "--config", str(a), str(b)])
    assert args.candidates == [str(a), str(b)]
    assert logging_settings(args) == ("INFO", False)
