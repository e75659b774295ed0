"""`config check` and `run` run the same cross-field checks and agree on every file."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from companion.cli import main
from companion.config import Config
from companion.config.checks import config_problems
from companion.io.log_setup import JsonLinesFormatter

BAD = {
    "steps": ("[control]\nhorizon_steps = 20\ncontrol_steps = 40\n", ["control.control_steps = 40"]),
    "empty_tags": ("[vision]\npad_tags = []\n", ["vision.pad_tags is empty"]),
    "duplicate_tags": (
        "[[vision.pad_tags]]\ntag_id = 1\n[[vision.pad_tags]]\ntag_id = 1\nx_m = 2.0\n",
        ["vision.pad_tags: tag id 1 appears twice"],
    ),
    "link": (
        "[link]\nurl = 'udp:foo'\nframe_url = 'http://x'\nsigning_key_hex = 'zz'\n",
        [
            "link.url / link.udp_peer: link url 'udp:foo'",
            "link.signing_key_hex / link.signing_key_file: signing key is not hex",
            "link.frame_url: frame url 'http://x'",
        ],
    ),
    "short_key": (
        "[link]\nsigning_key_hex = '" + "ab" * 16 + "'\n",
        ["link.signing_key_hex / link.signing_key_file: signing key must"],
    ),
    "key_file": (
        "[link]\nsigning_key_file = 'nokey'\n",
        ["link.signing_key_hex / link.signing_key_file: cannot read signing key file"],
    ),
    "logs_file": ("[logs]\ndirectory = 'afile'\n", ["logs.directory = 'afile' is a file"]),
    "logs_under_file": (
        "[logs]\ndirectory = 'afile/sub'\n",
        ["logs.directory = 'afile/sub' cannot be created"],
    ),
    "calibration": (
        "[camera]\ncamera_info_yaml = 'missing.yaml'\n",
        ["camera.camera_info_yaml = 'missing.yaml': cannot read"],
    ),
    "schema": ("[control]\nalpha_l = -5\n", ["control.alpha_l = -5 is out of range"]),
    "binary": (b"\xff\xfe[link]\n", ["not UTF-8 text: byte 0xff at offset 0"]),
}


@pytest.fixture
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("not a directory\n")
    return tmp_path


def test_defaults_have_no_problem(in_tmp: Path) -> None:
    assert config_problems(Config()) == []


@pytest.mark.parametrize("name", sorted(BAD))
def test_check_and_run_refuse_with_the_same_lines(
    name: str, in_tmp: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    content, expected = BAD[name]
    path = in_tmp / f"{name}.toml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    assert main(["config", "check", str(path)]) == 1
    check_lines = capfd.readouterr().err.strip().splitlines()
    assert len(check_lines) == len(expected), check_lines
    for line, fragment in zip(check_lines, expected, strict=True):
        assert line.startswith(f"{path}: "), line
        assert fragment in line, (fragment, line)
    assert main(["run", "--config", str(path)]) == 2
    run_out = capfd.readouterr().out
    for line in check_lines:
        assert line in run_out, (line, run_out)


def test_unwritable_logs_directory_is_a_problem(in_tmp: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("companion.config.checks.os.access", lambda *_a: False)
    (problem,) = config_problems(Config(), source="x.toml")
    assert (
        str(problem) == f"x.toml: logs.directory = 'logs' is not writable ({str(Path())!r} refuses new files)"
    )


def test_disabled_logs_need_no_directory(in_tmp: Path) -> None:
    path = in_tmp / "c.toml"
    path.write_text("[logs]\nenabled = false\ndirectory = 'afile'\n")
    assert main(["config", "check", str(path)]) == 0


def test_unknown_method_is_named(in_tmp: Path, capfd: pytest.CaptureFixture[str]) -> None:
    path = in_tmp / "c.toml"
    path.write_text("")
    assert main(["config", "check", str(path), "--method", "nope"]) == 1
    assert "method 'nope'" in capfd.readouterr().err


def test_logging_section_is_honoured(in_tmp: Path) -> None:
    path = in_tmp / "c.toml"
    path.write_text("[logging]\nlevel = 'DEBUG'\njson_lines = true\n[control]\ncontrol_steps = 400\n")
    assert main(["run", "--config", str(path)]) == 2  # refused after logging was set up from the file
    root = logging.getLogger()
    assert root.level == logging.DEBUG
    assert isinstance(root.handlers[0].formatter, JsonLinesFormatter)
    assert main(["--log-level", "WARNING", "run", "--config", str(path)]) == 2
    assert root.level == logging.WARNING
