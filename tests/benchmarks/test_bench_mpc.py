"""`bench mpc --config FILE`: a config's production step timed beside the defaults' on the same problems."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from benchmarks.bench_mpc import _main


def test_a_config_row_is_timed_on_the_same_problems(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """With ``z_alternate_probes`` the config row spends fewer evaluations at p99 than the defaults
    (two z starts per warm step instead of three) and is reported beside them."""
    config = tmp_path / "alt.toml"
    config.write_text("[control]\nz_alternate_probes = true\n", encoding="utf-8")
    out = tmp_path / "mpc.json"
    args = argparse.Namespace(
        problems=4, repeats=1, seed=0, paper_max_evals=161, json=str(out), config=str(config)
    )
    assert _main(args) == 0
    printed = capsys.readouterr().out
    assert "--config alt.toml" in printed
    figures = json.loads(out.read_text(encoding="utf-8"))
    row, default = figures["config_row"], figures["production_evals"]
    assert row["config"] == str(config)
    assert row["evals"]["p99"] < default["p99"], f"{row['evals']} evaluations against {default}"
