"""`zerotilt replay`: determinism against the recorded predictions, plots and summary, bad input."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest

from companion.cli import main
from companion.io.flight_log import read_flight_log
from companion.replay.errors import ReplayError
from companion.replay.run import ReplayOptions, replay


def test_replay_with_recorded_config_reproduces_recorded_predictions(
    recorded_flight: Any, tmp_path: Path
) -> None:
    outcome = replay(ReplayOptions(log=recorded_flight.path, out_dir=tmp_path / "out", plots=False))
    s = outcome.summary
    assert s["config_source"] == "recorded"
    assert s["schedule"] == "recorded"
    rec = s["recorded_predictions"]
    assert rec["n_recorded"] == len(recorded_flight.predictions) > 100
    assert rec["n_compared"] == rec["n_recorded"]
    assert rec["max_abs_diff"] <= 1e-9, rec
    assert rec["reproduced"]


def test_log_without_state_counts_replays_by_write_order(tmp_path: Path, fly_flight: Any) -> None:
    from dataclasses import replace as dc_replace

    from companion.config import Config

    cfg = Config()
    cfg = dc_replace(cfg, waves=dc_replace(cfg.waves, window_s=30.0))
    flight = fly_flight(tmp_path / "plain-log", cfg, keyed=False, duration_s=20.0)
    rec = replay(ReplayOptions(log=flight.path, out_dir=tmp_path / "out", plots=False)).summary
    assert rec["schedule"] == "recorded"
    assert rec["recorded_predictions"]["n_compared"] == len(flight.predictions)
    assert rec["recorded_predictions"]["reproduced"], rec["recorded_predictions"]


def recorded_flight_module() -> str:
    import sys

    return next(
        name for name, mod in sys.modules.items() if name.endswith("conftest") and hasattr(mod, "fly")
    )


def test_replay_writes_plots_and_summary(recorded_flight: Any, tmp_path: Path) -> None:
    out = tmp_path / "out"
    status = main(["replay", str(recorded_flight.path), "--out", str(out), "--quiet"])
    assert status == 0
    names = {p.name for p in out.iterdir()}
    assert {
        "predictions_roll_pitch.png",
        "altitude_tilt.png",
        "error_by_horizon.png",
        "summary.json",
    } <= names
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = json.loads((out / "summary.json").read_text())
    assert [h["horizon_s"] for h in s["horizons"]] == [0.25, 0.5, 1.0]
    assert all(h["n"] > 100 for h in s["horizons"])
    # scored against noisy observations (+-0.02 rad uniform, RMS 0.66 deg) the error cannot be
    # below the noise; the estimator's own accuracy is the waves benchmark's business, not this test's
    for h in s["horizons"]:
        for key in ("rms_roll_rad", "rms_pitch_rad"):
            assert math.radians(0.4) < h[key] < math.radians(10.0), (h["horizon_s"], key, h[key])
    assert s["recorded_horizons"] == s["horizons"]  # replayed == recorded, so scored the same
    assert s["mission"]["gate_t_s"] == 22.0
    assert s["mission"]["touchdown_t_s"] == 27.0
    assert s["mission"]["gate_times_s"] == [22.0]
    assert s["mission"]["gate_to_touchdown_s"] == 5.0
    assert s["mission"]["tilt_at_touchdown_deg"] is not None
    assert s["error_by_horizon"][0]["horizon_s"] == 0.0
    # a log of the estimator alone: the decisions are not replayed, and the summary says what is missing
    assert not s["decisions"]["replayed"]
    assert s["decisions"]["missing_topics"] == [
        "/zerotilt/core/start",
        "/zerotilt/control/tick",
        "/zerotilt/core/frame",
    ]
    assert "decisions.png" not in names


def test_replay_with_another_method_runs_its_own_schedule(recorded_flight: Any, tmp_path: Path) -> None:
    outcome = replay(
        ReplayOptions(log=recorded_flight.path, out_dir=tmp_path / "out", method="paper-fft-kf", plots=False)
    )
    s = outcome.summary
    assert s["method"] == "paper-fft-kf"
    assert s["schedule"] == "synchronous"
    assert s["n_identifications"] >= 3
    assert s["recorded_predictions"]["n_recorded_other_methods"] == len(recorded_flight.predictions)
    assert not s["recorded_predictions"]["reproduced"]


def test_truncated_log_replays_what_is_readable(recorded_flight: Any, tmp_path: Path) -> None:
    cut = tmp_path / "cut"
    shutil.copytree(recorded_flight.path, cut)
    mcap = cut / f"{recorded_flight.path.name}.mcap"
    data = mcap.read_bytes()
    (cut / f"{recorded_flight.path.name}.mcap").rename(cut / "cut.mcap")
    (cut / "cut.mcap").write_bytes(data[: int(len(data) * 0.6)])
    (cut / "metadata.yaml").unlink()
    n_read = len(read_flight_log(cut).records)
    outcome = replay(ReplayOptions(log=cut, out_dir=tmp_path / "out", plots=False))
    s = outcome.summary
    assert 0 < s["n_observations"] < recorded_flight.n_observations
    assert n_read > 0
    assert any("cut.mcap" in p and "cut short" in p for p in s["problems"]), s["problems"]
    # what was read still reproduces the recorded predictions it contains
    assert s["recorded_predictions"]["reproduced"]


def test_bad_input_gives_a_clear_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / "flight.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 5)
    assert main(["replay", str(junk), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "flight.mcap" in err
    assert "record header" in err
    with pytest.raises(ReplayError, match="no such file"):
        replay(ReplayOptions(log=tmp_path / "nope", out_dir=tmp_path / "out"))


def test_unknown_method_names_the_choices(recorded_flight: Any, tmp_path: Path) -> None:
    with pytest.raises(
        ReplayError, match=r"sim-log.*unknown method 'magic'.*shrinking-horizon.*paper-fft-kf"
    ):
        replay(ReplayOptions(log=recorded_flight.path, out_dir=tmp_path / "out", method="magic"))
    with pytest.raises(ReplayError, match=r"sim-log.*unknown waves method 'magic'.*paper-fft-kf"):
        replay(ReplayOptions(log=recorded_flight.path, out_dir=tmp_path / "out", waves_method="magic"))


def test_progress_line_on_long_replays_only() -> None:
    import io

    from companion.replay.progress import Progress

    stream = io.StringIO()
    bar = Progress("replay", stream=stream, min_total=1000)
    for done in range(0, 10_001, 500):
        bar(done, 10_000)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "replay   0% (0/10000)"
    assert lines[-1] == "replay 100% (10000/10000)"
    assert len(lines) == 21
    quiet = io.StringIO()
    short = Progress("replay", stream=quiet, min_total=1000)
    short(10, 999)
    assert quiet.getvalue() == ""
