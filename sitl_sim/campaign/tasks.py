"""What a worker runs: one landing, guarded so that an exception becomes a recorded ``"error"`` result.

:data:`LandingFn` is the seam between the campaign and the episode: the command line passes
:func:`real_landing` (``sitl_sim.episode.run_landing``); tests pass a double. Both must be picklable
(module-level functions) because they travel to worker processes and Dask workers.
"""

from __future__ import annotations

import logging
import time
import traceback
from collections.abc import Callable

from companion.config.model import Config
from sitl_sim.campaign.grid import LandingKey
from sitl_sim.campaign.records import LandingRecord, LandingResultLike

__all__ = ["LandingFn", "SpecMismatchError", "real_landing", "run_task"]

LandingFn = Callable[[LandingKey, Config], LandingResultLike]

_log = logging.getLogger(__name__)


class SpecMismatchError(ValueError):
    """The episode answered for another landing than the one asked (a bug in the episode)."""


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


def run_task(landing: LandingFn, key: LandingKey, cfg: Config, workers: int) -> LandingRecord:
    """Fly one landing and return its record. Any exception of the landing (or a result holding NaN)
    is caught, logged with its traceback and returned as an ``"error"`` record: a campaign of
    hundreds of landings must not die or hang on one bad seed."""
    t0_s = time.perf_counter()
    try:
        return LandingRecord.from_result(key, landing(key, cfg), workers=workers)
    except Exception as err:  # recorded in results.jsonl, not swallowed
        wall_time_s = time.perf_counter() - t0_s
        _log.exception("landing failed", extra={"spec": key.to_json()})
        return LandingRecord.from_error(key, _describe(err), wall_time_s=wall_time_s, workers=workers)
