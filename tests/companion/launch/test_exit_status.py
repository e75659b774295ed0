"""Exit statuses: one table in the help text and the docs; the status each outcome gives."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from companion.cli import build_parser, main
from companion.launch.exit_status import ExitStatus, exit_table_markdown, run_status, sim_status
from companion.launch.simulate import merge_report

E = ExitStatus
DOCS = Path(__file__).resolve().parents[3] / "docs" / "exit-status.md"


def test_the_docs_table_is_the_generated_one() -> None:
    assert DOCS.read_text(encoding="utf-8") == exit_table_markdown(), (
        "docs/exit-status.md is stale: regenerate it from companion.launch.exit_status.exit_table_markdown()"
    )


def test_run_help_lists_every_status(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--help"])
    out = capsys.readouterr().out
    for status in ExitStatus:
        assert f"{int(status):>2}  {status.name.lower()}" in out


@pytest.mark.parametrize(
    ("report", "status"),
    [
        ({"outcome": "landed", "frames": 900}, E.LANDED),
        ({"outcome": "aborted", "frames": 900}, E.ABORTED),
        ({"outcome": "relinquished", "frames": 900}, E.RELINQUISHED),
        ({"outcome": "failsafe", "frames": 900}, E.FAILSAFE),
        ({"outcome": "emergency_landed", "frames": 900}, E.EMERGENCY_LANDED),
        ({"outcome": "none", "frames": 900}, E.STOPPED),
        ({"outcome": "aborted", "frames": 0}, E.NO_CAMERA),  # preflight gave up without a frame
        ({"outcome": "landed", "frames": 900, "error": "TimeoutError: x"}, E.ERROR),
    ],
)
def test_run_status_of_each_outcome(report: dict[str, object], status: ExitStatus) -> None:
    assert run_status(report) is status


def test_sim_status_judges_the_touchdown_by_the_simulators_truth() -> None:
    app = {"outcome": "landed", "frames": 900, "mission_state": "done"}
    assert sim_status("landed", app) is E.LANDED
    assert sim_status("tipped", app) is E.UNSAFE_TOUCHDOWN
    assert sim_status("missed", app) is E.UNSAFE_TOUCHDOWN
    assert sim_status("timeout", {"outcome": "none", "frames": 900}) is E.STOPPED
    assert sim_status("timeout", app) is E.STOPPED  # the companion's "landed" without a touchdown
    assert sim_status("aborted", {"outcome": "failsafe", "frames": 900}) is E.FAILSAFE
    assert sim_status("error", None) is E.ERROR
    touch = {"t_s": 4.0, "surface": "pad", "outcome": "slid", "deck_tilt_rad": math.radians(12.0),
             "rel_normal_speed_m_s": 0.4, "lateral_offset_m": 0.1}  # fmt: skip
    assert merge_report({"touchdowns": [touch]}, app, 1.0).exit_status == E.UNSAFE_TOUCHDOWN


def test_a_broken_config_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[mission]\nhover_height_m = -1\n", encoding="utf-8")
    assert main(["run", "--config", str(bad)]) == E.CONFIG_ERROR
    assert main(["sim", "--config", str(bad)]) == E.CONFIG_ERROR


def test_a_malformed_camera_url_is_a_config_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[link]\nframe_url = "udp:1.2.3.4"\n[logs]\nenabled = false\n', encoding="utf-8")
    assert main(["run", "--config", str(bad), "--max-time", "1"]) == E.CONFIG_ERROR
