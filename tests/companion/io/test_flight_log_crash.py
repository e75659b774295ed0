"""A writer killed with SIGKILL mid-run leaves a log readable up to about the last second."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from companion.core.records import DeckObservation
from companion.io.flight_log import read_flight_log

FLUSH_INTERVAL_S = 1.0

CHILD = textwrap.dedent(
    """
    import sys, time
    from companion.config.sections.flight_log import FlightLogConfig
    from companion.core.records import DeckObservation
    from companion.io.flight_log import FlightLogger, RunInfo

    logger = FlightLogger(
        sys.argv[1],
        run_info=RunInfo(software_version="test", config_toml="", command="crash"),
        cfg=FlightLogConfig(flush_interval_s=float(sys.argv[2])),
    )
    t0 = time.monotonic()
    while True:  # a 100 Hz producer until killed; prints each record's time once it is queued
        t_s = time.monotonic() - t0
        logger.log(DeckObservation(t_s=t_s, pos_ned_m=(0.0, 0.0, 0.0), roll_rad=0.1, pitch_rad=0.0,
                                   yaw_rad=0.0, tilt_noise_rad=0.01, pos_noise_m=0.01))
        print(f"{t_s:.6f}", flush=True)
        time.sleep(0.01)
    """
)


def test_sigkilled_writer_loses_at_most_about_one_flush_interval(tmp_path: Path) -> None:
    log_dir = tmp_path / "crash"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(log_dir), str(FLUSH_INTERVAL_S)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    last = 0.0
    try:
        for line in proc.stdout:
            last = float(line)
            if last >= 3.2:  # past three flushes
                break
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        rest, _ = proc.communicate(timeout=30)
    lines = [float(x) for x in rest.split()]
    t_kill_s = max([last, *lines])
    assert proc.returncode == -signal.SIGKILL

    log = read_flight_log(log_dir)
    assert not log.complete
    assert any("did not close" in p for p in log.problems), log.problems
    obs = log.of_type(DeckObservation)
    assert obs, "nothing recovered"
    lost_s = t_kill_s - obs[-1].t_s
    # one flush interval, plus slack for a loaded 2-core machine
    assert lost_s <= FLUSH_INTERVAL_S + 0.5, f"lost {lost_s:.2f} s of data, expected <= ~{FLUSH_INTERVAL_S} s"
    times = [o.t_s for o in obs]
    assert times == sorted(times)
    assert log.run_info is not None
    assert log.run_info.command == "crash"
