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


def test_the_probe_records_the_companion_s_gale_mean_at_the_first_entry_into_land() -> None:
    """Fed the telemetry of a drone leaning 30 deg (drag g tan 30 deg = 5.66 m/s^2), the probe's own
    observer has that gale mean when the first LAND transition passes, and keeps it after."""
    import math
    from types import SimpleNamespace
    from typing import Any

    from benchmarks.bench_wind import WindProbe
    from companion.config import Config
    from companion.core.mission import MissionState
    from companion.core.records import UavState

    cfg = Config()
    probe = WindProbe()

    def uav(t_s: float, pitch_deg: float = -30.0) -> UavState:
        return UavState(
            t_s=t_s,
            pos_ned_m=(0.0, 0.0, -3.0),
            vel_ned_m_s=(0.0, 0.0, 0.0),
            roll_rad=0.0,
            pitch_rad=math.radians(pitch_deg),
            yaw_rad=0.0,
            yaw_rate_rad_s=0.0,
        )

    def out(*states: MissionState) -> Any:
        return SimpleNamespace(transitions=[SimpleNamespace(to_state=s) for s in states])

    for k in range(400):
        probe._observe_wind(out(MissionState.GATHER) if k == 100 else out(), uav(0.05 * k), cfg)
    assert probe.gale_at_gate_m_s2 is None
    probe._observe_wind(out(MissionState.LAND), uav(20.0), cfg)
    assert probe.gale_at_gate_m_s2 == pytest.approx(9.80665 * math.tan(math.radians(30.0)), rel=1e-6)
    first = probe.gale_at_gate_m_s2
    for k in range(1, 200):  # 10 s level, then a second entry into LAND: the first one's figure stays
        probe._observe_wind(out(), uav(20.0 + 0.05 * k, 0.0), cfg)
    probe._observe_wind(out(MissionState.LAND), uav(30.0, 0.0), cfg)
    assert probe.gale_at_gate_m_s2 == first
