"""The flight recorder: null when logging is off; a failing log (disk full) is reported, flying on."""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import pytest

from companion.config.model import Config
from companion.core.pipeline import init_core, make_core
from companion.core.records import VelocitySetpoint
from companion.io.flight_log.errors import LogWriteError
from companion.io.recorder import LogRecorder, NullRecorder, open_recorder


def _cfg(tmp_path: Path, *, enabled: bool = True) -> Config:
    cfg = Config()
    logs = dataclasses.replace(cfg.logs, enabled=enabled, directory=str(tmp_path), flush_interval_s=0.05)
    return dataclasses.replace(cfg, logs=logs)


def _open(cfg: Config) -> object:
    setup = make_core(cfg)
    return open_recorder(cfg, command="test", setup=setup, state=init_core(setup, 0.0), t_now_s=0.0)


async def test_logging_off_gives_the_null_recorder_which_writes_nothing(tmp_path: Path) -> None:
    rec = _open(_cfg(tmp_path, enabled=False))
    assert isinstance(rec, NullRecorder)
    rec.record(VelocitySetpoint.hold_at(1.0))
    assert (rec.path, rec.problem(), rec.dropped()) == (None, None, 0)
    await rec.aclose()
    assert list(tmp_path.iterdir()) == []


async def test_a_failed_flush_is_reported_counted_and_logged_at_close(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    rec = _open(_cfg(tmp_path))
    assert isinstance(rec, LogRecorder)
    rec.record(VelocitySetpoint.hold_at(0.5))
    assert rec.problem() is None

    def disk_full() -> None:
        raise LogWriteError("[Errno 28] No space left on device")

    rec._logger._writer.flush = disk_full  # type: ignore[method-assign]  # the medium fills up
    deadline = time.monotonic() + 5.0
    while rec.problem() is None and time.monotonic() < deadline:
        rec.record(VelocitySetpoint.hold_at(1.0))
        time.sleep(0.02)
    problem = rec.problem()
    assert problem is not None
    assert "No space left" in problem
    for i in range(5):  # records after the failure are lost, and counted
        rec.record(VelocitySetpoint.hold_at(2.0 + i))
    caplog.set_level(logging.INFO, logger="companion.io.flight_log.writer")
    await rec.aclose()
    assert rec.dropped() >= 5
    closing = [r for r in caplog.records if r.getMessage() == "flight log closed"]
    assert len(closing) == 1
    assert closing[0].levelno == logging.WARNING
    assert closing[0].__dict__["dropped"] == rec.dropped()
    assert "No space left" in closing[0].__dict__["error"]
