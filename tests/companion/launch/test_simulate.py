"""`zerotilt sim`: two processes over loopback MAVLink land on the pad; the report's shape."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import math
from pathlib import Path

import pytest

from companion.config.model import Config
from companion.launch.simulate import SimOptions, format_report, merge_report, run_sim, sim_configs

REPORT_KEYS = {
    "outcome", "tilt_deg", "rel_vz_m_s", "offset_m", "gate_to_touchdown_s", "attempts",
    "setpoint_interval_ms", "mpc_ms", "log",
}  # fmt: skip


@pytest.mark.slow
def test_sitl_and_companion_processes_land_on_the_pad(tmp_path: Path) -> None:
    cfg = Config()
    cfg = dataclasses.replace(cfg, logs=dataclasses.replace(cfg.logs, directory=str(tmp_path / "logs")))
    opts = SimOptions(scenario="calm", wind_m_s=2.0, seed=1, max_time_s=75.0)
    report = asyncio.run(run_sim(cfg, opts, workdir=tmp_path / "run"))
    doc = report.to_json()
    assert set(doc) >= REPORT_KEYS
    # the flight itself is under test here (two processes, real MAVLink, the mission to DONE);
    # how soft the touchdown is belongs to the controller and is measured by the benchmarks
    assert report.mission_state == "done", format_report(report)
    assert report.outcome in ("landed", "tipped", "slid"), format_report(report)  # on the pad
    assert report.tilt_deg is not None
    assert report.tilt_deg < 20.0
    assert report.gate_to_touchdown_s is not None
    assert report.gate_to_touchdown_s > 0.0
    assert report.attempts >= 1
    interval = report.setpoint_interval_ms
    assert 40.0 < interval["p50"] < 60.0, interval  # 20 Hz, on a loaded shared machine
    assert interval["max"] < 250.0, interval
    assert report.log is not None
    assert Path(report.log).exists()
    json.dumps(doc)  # the --json document is plain JSON


def _app(**kw: object) -> dict[str, object]:
    return {
        "mission_state": "done", "attempts": 1, "aborts": 0, "land_gate_boot_s": 30.0,
        "setpoint_interval_ms": {"p50": 50.0, "p99": 55.0, "max": 60.0}, "mpc_ms": {"p50": 5.0, "p99": 9.0},
        "log": "/tmp/x",
    } | kw  # fmt: skip


def _touch(**kw: object) -> dict[str, object]:
    return {
        "t_s": 42.5, "surface": "pad", "outcome": "landed", "deck_tilt_rad": math.radians(3.0),
        "rel_normal_speed_m_s": 0.4, "lateral_offset_m": 0.1,
    } | kw  # fmt: skip


def test_report_takes_touchdown_truth_and_the_gate_time_from_the_companion() -> None:
    r = merge_report({"touchdowns": [_touch()]}, _app(), 60.0)
    assert (r.outcome, r.safe) == ("landed", True)
    assert r.tilt_deg == pytest.approx(3.0)
    assert r.gate_to_touchdown_s == pytest.approx(12.5)
    assert "deck tilt at touchdown 3.00 deg  (simulator truth)" in format_report(r)
    assert r.touchdown_source == "simulator truth"


def test_the_touchdown_is_told_in_seconds_since_the_runs_start_when_the_clocks_tie() -> None:
    app = _app(land_gate_s=1030.0, land_gate_boot_s=30.0)  # companion clock = boot time + 1000 s
    r = merge_report({"touchdowns": [_touch()]}, app, 60.0, t_start_s=1002.5)
    assert "touched pad 40.0 s after the run's start" in r.detail
    r = merge_report({"touchdowns": [_touch()]}, app, 60.0)
    assert "touched pad at t=42.5 s (autopilot boot time)" in r.detail


def test_only_a_safe_touchdown_on_the_pad_counts_as_landed() -> None:
    assert merge_report({"touchdowns": [_touch(surface="deck")]}, _app(), 1.0).outcome == "missed"
    assert merge_report({"touchdowns": [_touch(outcome="tipped")]}, _app(), 1.0).outcome == "tipped"
    bounced = merge_report({"touchdowns": [_touch()], "attached": None}, _app(mission_state="aborted"), 1.0)
    assert (bounced.outcome, bounced.safe, bounced.exit_status) == ("bounced", False, 9)
    assert "touched pad" in bounced.detail
    stayed = merge_report({"touchdowns": [_touch()], "attached": "pad"}, _app(), 1.0)
    assert (stayed.outcome, stayed.safe) == ("landed", True)
    aborted = merge_report({"touchdowns": []}, _app(mission_state="failsafe"), 1.0)
    assert (aborted.outcome, aborted.safe, aborted.tilt_deg) == ("aborted", False, None)
    assert merge_report({"touchdowns": []}, _app(mission_state="gather"), 1.0).outcome == "timeout"
    assert merge_report({"touchdowns": [], "error": "no truth"}, None, 1.0).outcome == "error"


def test_sim_configs_lock_both_ends_to_each_other_and_share_one_signing_key(tmp_path: Path) -> None:
    from companion.io.mavlink import SigningKey, write_key_file

    sitl, companion = sim_configs(Config(), SimOptions(seed=1, signing=True))
    assert sitl.sim.mavlink_lock_remote
    assert companion.link.udp_peer == f"127.0.0.1:{sitl.sim.mavlink_bind_port}"
    assert companion.link.url == f"udpin:127.0.0.1:{sitl.sim.mavlink_remote_port}"
    assert len(sitl.sim.mavlink_signing_key_hex) == 64
    assert companion.link.signing_key_hex == sitl.sim.mavlink_signing_key_hex
    unsigned, _ = sim_configs(Config(), SimOptions(seed=1))
    assert unsigned.sim.mavlink_signing_key_hex == ""
    key_file = tmp_path / "key.bin"
    write_key_file(key_file, SigningKey(secret=bytes(range(32))))
    with_file = dataclasses.replace(
        Config(), link=dataclasses.replace(Config().link, signing_key_file=str(key_file))
    )
    sitl, companion = sim_configs(with_file, SimOptions(seed=1))
    assert sitl.sim.mavlink_signing_key_hex == bytes(range(32)).hex()
    assert companion.link.signing_key_file == str(key_file)  # the companion reads its own file
