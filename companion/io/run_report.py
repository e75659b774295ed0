"""The companion run's report and the counters behind it (``zerotilt run --report-json``, the
``zerotilt sim`` landing report)."""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.core.mission.records import Transition
from companion.io.recorder import CoreCounts

__all__ = ["AppReport", "RunCounters", "percentiles"]


@dataclass(frozen=True, kw_only=True)
class AppReport:
    """What the run did, for ``zerotilt run --report-json`` and the ``zerotilt sim`` landing report.

    Times are on the companion clock; ``land_gate_s`` is the landing gate's first opening (the first
    entry into LAND: later openings after aborts do not restart the count) and ``land_gate_boot_s``
    the same in the autopilot's boot time (so it can be compared with the SITL's touchdown time). ``mpc_ms``:
    wall-clock latency of the control ticks that ran the MPC; ``mpc_cpu_ms``: their CPU time.
    ``aborts`` counts the mission's retries (reacquisitions, confidence drops, MPC faults); ``wave_offs``
    the committed descents the descent gate broke off to wait for a level deck again.
    """

    mission_state: str
    outcome: str
    attempts: int
    aborts: int
    land_gate_s: float | None
    land_gate_boot_s: float | None
    touchdown_s: float | None
    setpoint_interval_ms: dict[str, float]
    setpoints_sent: int
    holds_sent: int
    mpc_ms: dict[str, float | None]
    mpc_cpu_ms: dict[str, float | None]
    frames: int
    observations: int
    vision_rejected: int
    rejections: dict[str, int]
    link: dict[str, Any]
    transitions: tuple[dict[str, Any], ...]
    log: str | None
    error: str | None = None
    log_problem: str | None = None
    log_dropped: int = 0
    ground_station: dict[str, int] = field(default_factory=dict)
    camera: dict[str, int] = field(default_factory=dict)
    wave_offs: int = 0

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class RunCounters:
    """What the app counts during a run (frames, observations, rejections, ticks, transitions)."""

    frames: int = 0
    frames_dropped: int = 0
    observations: int = 0
    vision_rejected: int = 0
    rejections: Counter[str] = field(default_factory=Counter)
    tick_failures: int = 0
    mpc_ms: list[float] = field(default_factory=list)
    mpc_cpu_ms: list[float] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    ident_started: int = 0
    ident_applied: int = 0
    camera_stops: int = 0

    def core_counts(self) -> CoreCounts:
        """The core events the current state has seen (the keys a logged tick is replayed at)."""
        return (self.frames, self.observations, self.ident_started, self.ident_applied)


def percentiles(values_ms: list[float]) -> dict[str, float | None]:
    """p50 and p99 of ``values_ms`` (None for an empty list)."""
    arr = np.asarray(values_ms, dtype=np.float64)
    if not arr.size:
        return {"p50": None, "p99": None}
    p50, p99 = np.percentile(arr, [50.0, 99.0])
    return {"p50": float(p50), "p99": float(p99)}
