"""`zerotilt bench land-numeric`: its JSON layout, a config file's [control] section, a bad config."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from benchmarks.bench_land_numeric import register


def _args(tmp_path: Path, *extra: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    out = tmp_path / "bench.json"
    argv = ["land-numeric", "--landings", "1", "--workers", "1", "--methods", "mpc-ne", "--json", str(out)]
    return parser.parse_args([*argv, *extra])


def test_one_landing_per_scenario_writes_the_documented_json(tmp_path: Path) -> None:
    config = tmp_path / "lag.toml"
    config.write_text("[control]\nz_autopilot_lag_s = 0.25\n")
    args = _args(tmp_path, "--config", str(config))
    assert args.func(args) == 0
    rows = json.loads((tmp_path / "bench.json").read_text())["results"]
    assert [(r["method"], r["scenario"], r["n"]) for r in rows] == [
        ("mpc-ne", "harsh", 1),
        ("mpc-ne", "paper-gazebo", 1),
    ]
    for row in rows:
        assert set(row["within_deg"]) == {"5", "10", "15", "20"}
        assert set(row["time_to_touchdown_s"]) == {"median", "p90"}
        assert row["timeouts"] == 0  # one landing each, both on the deck
        assert 0.0 <= row["median_tilt_deg"] < 20.0


def test_a_broken_config_is_refused_before_any_landing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "bad.toml"
    config.write_text("[control]\nz_autopilot_lag_s = -1.0\n")
    args = _args(tmp_path, "--config", str(config))
    assert args.func(args) == 2
    assert "z_autopilot_lag_s" in capsys.readouterr().out
    assert not (tmp_path / "bench.json").exists()
