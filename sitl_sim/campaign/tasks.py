"""What a worker runs: one landing, guarded so that an exception becomes a recorded ``"error"`` result.

:data:`LandingFn` is the seam between the campaign and the episode: the command line passes
:func:`real_landing` (``sitl_sim.episode.run_landing``); tests pass a double. Both must be picklable
(module-level functions) because they travel to worker processes and Dask workers.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

from companion.config.model import Config
from sitl_sim.campaign.grid import LandingKey
from sitl_sim.campaign.records import LandingRecord, LandingResultLike

__all__ = ["LandingFn", "SpecMismatchError", "WallClockLimitError", "real_landing", "run_task"]

LandingFn = Callable[[LandingKey, Config], LandingResultLike]

_log = logging.getLogger(__name__)


class SpecMismatchError(ValueError):
    """The episode answered for another landing than the one asked (a bug in the episode)."""


class WallClockLimitError(Exception):
    """The landing ran past its wall-clock limit (a hang, not a slow machine: the limit is generous)."""


@contextmanager
def _wall_limit(limit_s: float | None) -> Iterator[None]:
    """Raise :class:`WallClockLimitError` in this thread after ``limit_s`` of wall time (SIGALRM).

    Only where a signal can be delivered: the main thread of a POSIX process (a pool worker, the
    inline backend); Dask runs tasks in worker threads, where this is a no-op. A hang inside one C
    call (a solver) is interrupted when that call returns to Python.
    """
    if (
        limit_s is None
        or not hasattr(signal, "setitimer")
        or threading.current_thread() is not threading.main_thread()
    ):
        yield
        return

    def on_alarm(signum: int, frame: FrameType | None) -> None:
        raise WallClockLimitError(f"the landing exceeded its wall-clock limit of {limit_s:g} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, limit_s)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def real_landing(key: LandingKey, cfg: Config) -> LandingResultLike:
    """One landing flown by ``sitl_sim.episode.run_landing``: the lockstep SITL driven by the
    companion's core pipeline, seeded by ``key.seed``."""
    from sitl_sim.episode import LandingSpec, run_landing

    spec = LandingSpec(
        scenario=key.scenario,
        wind_m_s=key.wind_m_s,
        method=key.method,
        fidelity=key.fidelity,
        seed=key.seed,
    )
    result = run_landing(spec, cfg)
    if result.spec != spec:
        raise SpecMismatchError(f"run_landing({spec!r}) answered for {result.spec!r}")
    landed: LandingResultLike = result
    return landed


def _describe(err: Exception) -> str:
    """``Type: message (at file:line in function)``, the innermost frame of the traceback."""
    frames = traceback.extract_tb(err.__traceback__)
    where = f" (at {frames[-1].filename}:{frames[-1].lineno} in {frames[-1].name})" if frames else ""
    return f"{type(err).__name__}: {err}{where}"


def run_task(
    landing: LandingFn, key: LandingKey, cfg: Config, workers: int, wall_limit_s: float | None = None
) -> LandingRecord:
    """Fly one landing and return its record. Any exception of the landing (or a result holding NaN,
    or running past ``wall_limit_s``) is caught, logged with its traceback and returned as an
    ``"error"`` record: a campaign of hundreds of landings must not die or hang on one bad seed."""
    t0_s = time.perf_counter()
    try:
        with _wall_limit(wall_limit_s):
            result = landing(key, cfg)
        return LandingRecord.from_result(key, result, workers=workers)
    except Exception as err:  # recorded in results.jsonl, not swallowed
        wall_time_s = time.perf_counter() - t0_s
        _log.exception("landing failed", extra={"spec": key.to_json()})
        return LandingRecord.from_error(key, _describe(err), wall_time_s=wall_time_s, workers=workers)
