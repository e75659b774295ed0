"""The flight recorder: null when logging is off; a failing log (disk full) is reported, flying on."""

from __future__ import annotations

import dataclasses
import logging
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


def _entries(directory: Path) -> list[Path]:
    return list(directory.iterdir())


def _open(cfg: Config) -> object:
    setup = make_core(cfg)
    return open_recorder(cfg, command="test", setup=setup, state=init_core(setup, 0.0), t_now_s=0.0)


async def test_logging_off_gives_the_null_recorder_which_writes_nothing(tmp_path: Path) -> None:
    rec = _open(_cfg(tmp_path, enabled=False))
    assert isinstance(rec, NullRecorder)
    rec.record(VelocitySetpoint.hold_at(1.0))
    assert (rec.path, rec.problem(), rec.dropped()) == (None, None, 0)
    await rec.aclose()
    assert _entries(tmp_path) == []


async def test_a_full_disk_is_reported_counted_and_logged_at_close(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    rec = _open(_cfg(tmp_path))
    assert isinstance(rec, LogRecorder)
    assert rec.problem() is None

    def disk_full(*_args: object) -> None:
        raise LogWriteError("[Errno 28] No space left on device")

    writer = rec._logger._writer
    writer.write = disk_full  # type: ignore[method-assign]  # the medium is full: writes and
    writer.flush = disk_full  # type: ignore[method-assign]  # flushes fail from now on
    for i in range(6):
        rec.record(VelocitySetpoint.hold_at(1.0 + i))
    caplog.set_level(logging.INFO, logger="companion.io.flight_log.writer")
    await rec.aclose()  # drains the queue through the failing writer
    problem = rec.problem()
    assert problem is not None
    assert "No space left" in problem
    assert rec.dropped() >= 6
    closing = [r for r in caplog.records if r.getMessage() == "flight log closed"]
    assert len(closing) == 1
    assert closing[0].levelno == logging.WARNING
    assert closing[0].__dict__["dropped"] == rec.dropped()
    assert "No space left" in closing[0].__dict__["error"]
