"""Merging campaign shards: each landing once, disagreeing or foreign shards refused."""

import dataclasses
import json
from pathlib import Path

import pytest

from companion.config.model import Config
from sitl_sim.campaign import cli
from sitl_sim.campaign.backends import InlineBackend
from sitl_sim.campaign.errors import ResultsFileError
from sitl_sim.campaign.merge import merge_campaigns
from sitl_sim.campaign.results import read_results
from sitl_sim.campaign.runner import run_campaign
from sitl_sim.campaign.tasks import LandingFn
from tests.sitl_sim.campaign.test_runner import GRID, fake_landing, raising_landing


def _fly(
    out: Path, landings: int, *, seed: int = 3, cfg: Config | None = None, landing: LandingFn = fake_landing
) -> None:
    grid = dataclasses.replace(GRID, landings=landings, seed=seed)
    run_campaign(grid, cfg or Config(), out_dir=out, backend=InlineBackend(), landing=landing)


def _flights(out: Path) -> list[dict[str, object]]:
    rows = [r.to_json() for r in sorted(read_results(out / "results.jsonl"), key=lambda r: r.key)]
    for row in rows:
        for name in ("wall_time_s", "workers", "mpc_p99_ms", "run", "run_wall_s"):
            row.pop(name)
    return rows


def test_overlapping_shards_merge_to_the_whole_campaign(tmp_path: Path) -> None:
    _fly(tmp_path / "a", 4, landing=raising_landing)  # landings 0-3, one of them a worker error
    _fly(tmp_path / "b", 6)  # landings 0-5: overlaps a on 0-3
    _fly(tmp_path / "whole", 6)
    assert merge_campaigns([tmp_path / "a", tmp_path / "b"], tmp_path / "c") == 12
    assert _flights(tmp_path / "c") == _flights(tmp_path / "whole")  # the error gave way to b's landing
    assert len(read_results(tmp_path / "c" / "results.jsonl")) == 12
    manifest = json.loads((tmp_path / "c" / "campaign.json").read_text(encoding="utf-8"))
    assert manifest["merged_from"] == [str(tmp_path / "a"), str(tmp_path / "b")]


def test_shards_that_disagree_or_differ_in_config_are_refused(tmp_path: Path) -> None:
    _fly(tmp_path / "a", 2)
    _fly(tmp_path / "b", 2)
    lines = (tmp_path / "b" / "results.jsonl").read_text(encoding="utf-8").splitlines()
    row = json.loads(lines[0])
    row["tilt_deg"] += 1e-12
    (tmp_path / "b" / "results.jsonl").write_text("\n".join([json.dumps(row), *lines[1:]]) + "\n", "utf-8")
    with pytest.raises(ResultsFileError, match="disagree on landing"):
        merge_campaigns([tmp_path / "a", tmp_path / "b"], tmp_path / "c")
    other = Config()
    other = dataclasses.replace(other, sim=dataclasses.replace(other.sim, seed=other.sim.seed + 1))
    _fly(tmp_path / "d", 2, cfg=other)
    with pytest.raises(ResultsFileError, match="config_sha256"):
        merge_campaigns([tmp_path / "a", tmp_path / "d"], tmp_path / "e")
    with pytest.raises(ResultsFileError, match="at least two"):
        merge_campaigns([tmp_path / "a"], tmp_path / "f")
    with pytest.raises(ResultsFileError, match="already holds a campaign"):
        merge_campaigns([tmp_path / "a", tmp_path / "d"], tmp_path / "a")
    with pytest.raises(ResultsFileError, match="not a campaign folder"):
        merge_campaigns([tmp_path / "a", tmp_path / "nowhere"], tmp_path / "g")


def test_merge_on_the_command_line_writes_the_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _fly(tmp_path / "a", 2, seed=3)
    _fly(tmp_path / "b", 2, seed=4)  # another campaign seed: disjoint landings, a second shard
    parser = cli.argparse.ArgumentParser(prog="zerotilt")
    cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(
        ["campaign", "--merge", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "c")]
    )
    assert args.func(args) == 0
    assert "merged 8 landings from 2 folders" in capsys.readouterr().out
    summary = json.loads((tmp_path / "c" / "summary.json").read_text(encoding="utf-8"))
    assert [(c["method"], c["n"]) for c in summary["cells"]] == [("mpc-ne", 4), ("standard", 4)]
    args = parser.parse_args(
        ["campaign", "--merge", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "c")]
    )
    assert args.func(args) == 1  # refused: c holds a campaign now
    assert "already holds a campaign" in capsys.readouterr().err
