"""`zerotilt config show|check|methods` as a user runs them."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.cli import main

CONFIGS = Path(__file__).resolve().parents[3] / "configs"


def test_show_prints_units_ranges_and_descriptions(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", str(CONFIGS / "sitl.toml")]) == 0
    out = capsys.readouterr().out
    assert "[waves]" in out
    assert "fft_interval_s = 5.0 s  # Period between mode identifications" in out
    assert "[0.5, 120] s" in out


def test_show_prints_each_method_table_under_its_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show"]) == 0
    out = capsys.readouterr().out
    assert "  [waves.lsq-kf]  # the least-squares identification" in out
    assert "    fallback = 'ar-kf'  # The forecast an axis switches to" in out


def test_methods_lists_both_registries(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "methods"]) == 0
    out = capsys.readouterr().out
    assert "  hold               the last observation held (no table)" in out
    assert "([waves.ar-kf])" in out
    assert "  oracle  " in out
    assert "needs the true future" in out


def test_check_good_file_exits_zero(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "check", str(CONFIGS / "nuc.toml")]) == 0
    assert "ok" in capsys.readouterr().out


def test_check_bad_file_exits_nonzero_with_every_problem(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[control]\nalpha_l = -5\nh_d_m = 'high'\n")
    assert main(["config", "check", str(bad)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}: control.alpha_l = -5 is out of range; allowed [0, 1e+06] 1/rad^2" in err
    assert f"{bad}: control.h_d_m = 'high' must be a number" in err


def test_version_and_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.startswith("zerotilt ")
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "config" in capsys.readouterr().out
