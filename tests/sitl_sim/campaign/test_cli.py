import argparse
import json
from pathlib import Path

import pytest

from companion.cli import COMMAND_MODULES
from sitl_sim.campaign import cli
from sitl_sim.campaign.grid import LandingKey
from sitl_sim.campaign.records import LandingRecord


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="zerotilt")
    cli.register(parser.add_subparsers(dest="command", required=True))
    return parser


def _main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    status: int = args.func(args)
    return status


def test_campaign_is_a_zerotilt_command() -> None:
    assert "sitl_sim.campaign.cli" in COMMAND_MODULES


def test_a_bad_grid_exits_1_naming_the_value(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _main(["campaign", "--out", str(tmp_path), "--method", "pid"]) == 1
    assert "unknown method 'pid'" in capsys.readouterr().err
    assert not (tmp_path / "results.jsonl").exists()


def test_report_only_rebuilds_the_summary_from_results(tmp_path: Path) -> None:
    key = LandingKey(scenario="calm", wind_m_s=0.0, method="oracle", fidelity="fast", seed=1)
    record = LandingRecord(
        key=key,
        outcome="landed",
        tilt_deg=1.5,
        rel_vz_m_s=0.2,
        offset_m=0.01,
        gate_to_touchdown_s=9.0,
        aborts=0,
        sim_time_s=30.0,
        wall_time_s=0.5,
        workers=2,
    )
    (tmp_path / "results.jsonl").write_text(json.dumps(record.to_json()) + "\n", encoding="utf-8")
    assert _main(["campaign", "--out", str(tmp_path), "--report-only"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert summary["cells"][0]["within_deg"]["5"] == 1.0
    assert summary["landings_per_minute"] == {"fast": 240.0}


def test_the_command_line_in_the_summary_reproduces_the_grid() -> None:
    args = _parser().parse_args(
        [
            "campaign",
            "--out",
            "c d",
            "--method",
            "mpc-ne",
            "--method",
            "standard",
            "--wind",
            "7",
            "--workers",
            "2",
        ]
    )
    grid = cli._grid(args)
    assert cli._command_line(args, grid) == (
        "zerotilt campaign --scenario harsh --wind 7 --method mpc-ne --method standard --fidelity fast "
        "--landings 10 --seed 0 --out 'c d' --workers 2"
    )


def test_a_real_one_landing_campaign_from_the_command_line(tmp_path: Path) -> None:
    argv = ["campaign", "--scenario", "calm", "--wind", "0", "--method", "mpc-ne", "--fidelity", "numeric"]
    argv += ["--landings", "1", "--workers", "0", "--out", str(tmp_path)]
    assert _main(argv) == 0
    assert _main([*argv, "--retry-errors"]) == 0  # nothing to retry, nothing flown again
    assert len((tmp_path / "results.jsonl").read_text(encoding="utf-8").splitlines()) == 1
    summary_md = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert (
        "Command: `zerotilt campaign --scenario calm --wind 0 --method mpc-ne --fidelity numeric"
        in summary_md
    )
