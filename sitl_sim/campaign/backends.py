"""Where landings run: this process, a local process pool, or an existing Dask cluster.

Each backend takes the landings still to fly and yields their records as they finish, in completion
order. At most ``2 x workers`` landings are submitted ahead, so memory stays flat for any campaign
size and an interrupted campaign loses at most the landings in flight.

Failure handling:

* an exception inside a landing is caught in the worker (:func:`run_task`) and comes back as an
  ``"error"`` record;
* a worker *process* that dies (segfault, out of memory) breaks a local pool. The pool is rebuilt and
  the landings that were in flight are re-run one at a time, so the landing that kills its worker is
  found exactly and recorded as an error, and the others are not blamed;
* on Dask, a worker lost mid-landing (killed, its host gone) makes the scheduler re-run that task on
  another worker: each landing's record arrives exactly once (one future per landing, resolved once);
  a task whose workers keep dying (``distributed.scheduler.allowed-failures``, 3 by default) ends as
  ``KilledWorker``, recorded as an error.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from functools import partial
from types import MappingProxyType
from typing import Any, Protocol

from companion.config.model import Config
from sitl_sim.campaign.errors import ClusterError
from sitl_sim.campaign.grid import LandingKey
from sitl_sim.campaign.records import LandingRecord
from sitl_sim.campaign.tasks import LandingFn, run_task

__all__ = [
    "WORKER_THREAD_ENV",
    "Backend",
    "DaskBackend",
    "InlineBackend",
    "LocalPoolBackend",
    "unset_worker_env",
    "worker_environment",
]

WORKER_THREAD_ENV: Mapping[str, str] = MappingProxyType({"OPENBLAS_NUM_THREADS": "1"})
"""What a local pool's worker processes start with, unless the user's environment sets it: one
BLAS thread. A landing is one Python thread over small matrices (40 x 300); OpenBLAS's own threads
only compete with the other workers for the cores (the bits of a landing are the same either way)."""


def unset_worker_env(env: Mapping[str, str], extra: Mapping[str, str] = WORKER_THREAD_ENV) -> dict[str, str]:
    """The variables of ``extra`` that ``env`` does not set (a user's own setting wins)."""
    return {name: value for name, value in extra.items() if name not in env}


@contextlib.contextmanager
def worker_environment(extra: Mapping[str, str] = WORKER_THREAD_ENV) -> Iterator[None]:
    """``os.environ`` with each variable of ``extra`` the user has not set, for the processes
    started meanwhile (spawned workers read it before they load numpy); restored on exit."""
    added = unset_worker_env(os.environ, extra)
    os.environ.update(added)
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


_log = logging.getLogger(__name__)


class Backend(Protocol):
    """Runs landings and yields their records in completion order."""

    @property
    def workers(self) -> int:
        """How many landings run at once."""
        ...

    @property
    def name(self) -> str:
        """For the log and the progress line (``local x2``, ``dask tcp://...``)."""
        ...

    def run(
        self,
        landing: LandingFn,
        keys: Iterable[LandingKey],
        cfg: Config,
        *,
        wall_limit_s: float | None = None,
    ) -> Iterator[LandingRecord]:
        """``wall_limit_s``: per-landing wall-clock limit where the backend can enforce it."""
        ...


class InlineBackend:
    """Every landing in this process, one after the other (debugging, profiling, ``--workers 0``)."""

    workers = 1
    name = "inline"

    def run(
        self,
        landing: LandingFn,
        keys: Iterable[LandingKey],
        cfg: Config,
        *,
        wall_limit_s: float | None = None,
    ) -> Iterator[LandingRecord]:
        for key in keys:
            yield run_task(landing, key, cfg, 1, wall_limit_s)


class LocalPoolBackend:
    """A pool of ``workers`` processes on this machine (started with ``spawn``: no inherited threads
    or locks, the same start on every platform; with :data:`WORKER_THREAD_ENV` in their environment)."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError(f"a process pool needs >= 1 worker, got {workers}")
        self._workers = workers

    @property
    def workers(self) -> int:
        return self._workers

    @property
    def name(self) -> str:
        return f"local x{self._workers}"

    def run(
        self,
        landing: LandingFn,
        keys: Iterable[LandingKey],
        cfg: Config,
        *,
        wall_limit_s: float | None = None,
    ) -> Iterator[LandingRecord]:
        pending: deque[LandingKey] = deque(keys)
        suspects: deque[LandingKey] = deque()  # in flight when a worker died: re-run one at a time
        context = multiprocessing.get_context("spawn")
        with worker_environment():  # the pool starts its workers on demand, while this runs
            while pending or suspects:
                pool = ProcessPoolExecutor(max_workers=self._workers, mp_context=context)
                try:
                    yield from self._drain(
                        pool, partial(run_task, landing), cfg, wall_limit_s, pending, suspects
                    )
                finally:
                    pool.shutdown(wait=False, cancel_futures=True)

    def _drain(
        self,
        pool: ProcessPoolExecutor,
        task: Callable[..., LandingRecord],
        cfg: Config,
        wall_limit_s: float | None,
        pending: deque[LandingKey],
        suspects: deque[LandingKey],
    ) -> Iterator[LandingRecord]:
        """Run until everything is done, or until a worker dies (then return with ``suspects`` refilled
        for a new pool). A suspect runs alone: if its worker dies again, it is the culprit."""
        in_flight: dict[Future[LandingRecord], tuple[LandingKey, float]] = {}
        solo = False  # the one landing in flight is a suspect running alone
        while pending or suspects or in_flight:
            if suspects and not in_flight:
                key = suspects.popleft()
                in_flight[pool.submit(task, key, cfg, self._workers, wall_limit_s)] = (
                    key,
                    time.perf_counter(),
                )
                solo = True
            while not suspects and not solo and pending and len(in_flight) < 2 * self._workers:
                key = pending.popleft()
                in_flight[pool.submit(task, key, cfg, self._workers, wall_limit_s)] = (
                    key,
                    time.perf_counter(),
                )
            done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                key, t0_s = in_flight.pop(future)
                err = future.exception()
                if err is None:
                    yield future.result()
                elif isinstance(err, BrokenProcessPool) and not solo:
                    suspects.append(key)
                else:  # a suspect killed its worker alone, or the task could not be sent or returned
                    message = (
                        "WorkerDied: the worker process flying this landing died (crash, out of memory)"
                        if isinstance(err, BrokenProcessPool)
                        else f"{type(err).__name__}: {err}"
                    )
                    wall_time_s = time.perf_counter() - t0_s
                    yield LandingRecord.from_error(
                        key, message, wall_time_s=wall_time_s, workers=self._workers
                    )
                broken = broken or isinstance(err, BrokenProcessPool)
            if broken:  # every landing still in flight died with the pool
                suspects.extend(k for k, _ in in_flight.values())
                _log.warning("worker process died; rebuilding the pool", extra={"suspects": len(suspects)})
                return
            solo = solo and bool(in_flight)


def _threads(info: dict[str, Any]) -> int:
    return max(1, sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values()))


class DaskBackend:
    """The landings as tasks on a Dask cluster (``dask.distributed``).

    The cluster's workers must have zerotilt installed (the same version); the config is scattered
    to every worker once. Tasks are submitted with ``pure=False``: each landing runs even if Dask has
    seen the same arguments, and resume is the campaign's job (``results.jsonl``), not Dask's.
    """

    def __init__(self, client: Any) -> None:
        self._client = client
        info = client.scheduler_info()
        self._workers = _threads(info)
        self._address = str(info.get("address", "?"))

    @classmethod
    def connect(cls, address: str, *, timeout_s: float = 30.0) -> DaskBackend:
        """Connect to the scheduler at ``address`` (``tcp://HOST:PORT``)."""
        try:
            distributed: Any = importlib.import_module("distributed")  # optional: the cluster extra
        except ImportError as err:
            raise ClusterError("--dask needs dask.distributed: pip install -e '.[cluster]'") from err
        try:
            client = distributed.Client(address, timeout=timeout_s)
        except (OSError, TimeoutError) as err:
            raise ClusterError(f"cannot reach the Dask scheduler at {address!r}: {err}") from err
        return cls(client)

    @property
    def workers(self) -> int:
        """Worker threads on the cluster now (the client's view, refreshed every few seconds), at
        least 1; what the progress line shows while workers come and go."""
        try:
            return _threads(self._client.scheduler_info())
        except (OSError, RuntimeError):  # client closed or scheduler gone: the last count seen
            return self._workers

    @property
    def name(self) -> str:
        return f"dask {self._address} x{self._workers}"

    def close(self) -> None:
        """Close the client (the cluster keeps running)."""
        self._client.close()

    def run(
        self,
        landing: LandingFn,
        keys: Iterable[LandingKey],
        cfg: Config,
        *,
        wall_limit_s: float | None = None,
    ) -> Iterator[LandingRecord]:
        """``wall_limit_s`` is not enforced on Dask (tasks run in worker threads); see Dask's own
        worker lifetime options for a cluster that must recycle hung workers."""
        distributed: Any = importlib.import_module("distributed")
        pending: deque[LandingKey] = deque(keys)
        if not pending:
            return
        cfg_future = self._client.scatter(cfg, broadcast=True)
        in_flight: dict[Any, tuple[LandingKey, float]] = {}
        completed = distributed.as_completed()

        def submit() -> None:
            key = pending.popleft()
            future = self._client.submit(run_task, landing, key, cfg_future, self._workers, pure=False)
            in_flight[future] = (key, time.perf_counter())
            completed.add(future)

        while pending and len(in_flight) < 2 * self.workers:
            submit()
        try:
            for future in completed:
                key, t0_s = in_flight.pop(future)
                if future.status == "finished":
                    yield future.result()
                else:  # KilledWorker, cancelled, or a failure outside run_task's guard
                    if future.status == "cancelled":
                        message = "Cancelled: the cluster cancelled this landing's task"
                    else:
                        err = future.exception()
                        message = f"{type(err).__name__}: {err}"
                    wall_time_s = time.perf_counter() - t0_s
                    yield LandingRecord.from_error(
                        key, message, wall_time_s=wall_time_s, workers=self._workers
                    )
                while pending and len(in_flight) < 2 * self.workers:  # workers may have joined
                    submit()
        finally:
            for future in in_flight:
                future.cancel()
