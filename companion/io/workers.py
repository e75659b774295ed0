"""Worker threads for the app's CPU-heavy stages (vision, control, identification), each a
single-thread pool running at a lower priority than the event loop, so that on a busy computer the
setpoint stream and the telemetry get the core first."""

from __future__ import annotations

import logging
import os
import threading
from concurrent.futures import ThreadPoolExecutor

__all__ = ["worker_pool"]

_log = logging.getLogger(__name__)


def _lower_priority(increment: int) -> None:
    """Thread initializer: raise this worker thread's nice value (Linux: per-thread priority)."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + increment)
    except (OSError, AttributeError) as err:  # not Linux, or not permitted: keep the default
        _log.debug("worker priority unchanged", extra={"error": str(err)})


def worker_pool(name: str, nice_increment: int) -> ThreadPoolExecutor:
    """One worker thread named ``name``, ``nice_increment`` nicer than the process (Linux)."""
    return ThreadPoolExecutor(
        max_workers=1, thread_name_prefix=name, initializer=_lower_priority, initargs=(nice_increment,)
    )
