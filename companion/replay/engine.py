"""Re-running the deck estimator over recorded events, in simulated time (pure: no I/O, no clock).

Two schedules:

* ``recorded`` - identifications begin and are applied exactly where the log says the app did
  (``IdentificationStarted`` / ``Identification`` records) and predictions are made at the
  recorded prediction points on the recorded grids. With the recorded method and config this
  reproduces the recorded predictions (the app's executor timing included).
* ``synchronous`` - after each observation, ``identify_due`` then begin/identify/apply at once
  (what a lockstep simulation does); predictions at the recorded points when the log has them,
  else every ``predict_interval_s`` of observation time. Used for another method or config and for
  foreign bags.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from companion.core.records import DeckObservation, DeckPrediction
from companion.core.waves import IdentifiedModes, NotReady, WaveEstimator, WaveHealth, WavesError, WavesState
from companion.io.flight_log import Identification, IdentificationStarted, PredictionRecord
from companion.replay.source import EstimatorEvent

__all__ = ["SCHEDULES", "ReplayResult", "ReplayedPrediction", "run_estimator"]

SCHEDULES: tuple[str, ...] = ("recorded", "synchronous")


@dataclass(frozen=True, kw_only=True)
class ReplayedPrediction:
    """A prediction the replayed estimator made at ``t_s``, beside the recorded one at that point."""

    t_s: float
    prediction: DeckPrediction
    recorded: DeckPrediction | None = None


@dataclass(frozen=True, kw_only=True)
class ReplayResult:
    """What the replayed estimator did."""

    method: str
    schedule: str
    predictions: tuple[ReplayedPrediction, ...]
    not_ready: int
    identifications: tuple[tuple[float, IdentifiedModes], ...]
    failed_identifications: int
    confident_from_s: float | None
    final_health: WaveHealth | None
    notes: tuple[str, ...]


@dataclass
class _Run:
    est: WaveEstimator
    state: WavesState
    predictions: list[ReplayedPrediction]
    identifications: list[tuple[float, IdentifiedModes]]
    pending: dict[float, IdentifiedModes]
    not_ready: int = 0
    failed: int = 0
    confident_from_s: float | None = None
    last_obs_t_s: float = -math.inf
    next_predict_t_s: float = -math.inf
    notes: list[str] = field(default_factory=list)

    def on_observation(
        self, ev: DeckObservation, *, synchronous: bool, grid: tuple[float, int] | None, every_s: float
    ) -> None:
        self.state = self.est.observe(self.state, ev)
        self.last_obs_t_s = ev.t_s
        if not synchronous:
            return
        if self.est.identify_due(self.state, ev.t_s):
            modes = self.identify_now(ev.t_s)
            if modes is not None:
                self.apply(ev.t_s, modes)
        if grid is not None and ev.t_s >= self.next_predict_t_s:
            self.predict(ev.t_s, ev.t_s, grid[0], grid[1], None)
            self.next_predict_t_s = ev.t_s + every_s

    def on_started(self, ev: IdentificationStarted) -> None:
        modes = self.identify_now(ev.t_s)
        if modes is not None:
            self.pending[ev.t_s] = modes

    def on_applied(self, ev: Identification) -> None:
        key = ev.t_s if ev.t_started_s is None else ev.t_started_s
        found = self.pending.pop(key, None)
        if found is None:
            self.notes.append(f"identification applied at {ev.t_s:.3f} s has no recorded start; skipped")
        else:
            self.apply(ev.t_s, found)

    def identify_now(self, t_s: float) -> IdentifiedModes | None:
        self.state, window = self.est.begin_identification(self.state, t_s)
        try:
            return self.est.identify(window)
        except WavesError:
            self.failed += 1
            return None

    def apply(self, t_s: float, modes: IdentifiedModes) -> None:
        self.state = self.est.apply_identification(self.state, modes)
        self.identifications.append((t_s, modes))

    def predict(self, t_s: float, t0_s: float, dt_s: float, n: int, recorded: DeckPrediction | None) -> None:
        pred = self.est.predict(self.state, t0_s, dt_s, n)
        if isinstance(pred, NotReady):
            self.not_ready += 1
            return
        self.predictions.append(ReplayedPrediction(t_s=t_s, prediction=pred, recorded=recorded))
        if self.confident_from_s is None and self.est.health(self.state, t_s).confident:
            self.confident_from_s = t_s


def run_estimator(
    events: Sequence[EstimatorEvent],
    est: WaveEstimator,
    *,
    schedule: str,
    predict_dt_s: float = 0.01,
    predict_n: int = 101,
    predict_interval_s: float = 0.05,
    progress: Callable[[int], None] | None = None,
) -> ReplayResult:
    """Feed ``events`` (write order) to ``est`` and collect its predictions (see module doc)."""
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
    run = _Run(est=est, state=est.init(), predictions=[], identifications=[], pending={})
    # without recorded prediction points, predict every predict_interval_s of observation time
    grid = None if any(isinstance(e, PredictionRecord) for e in events) else (predict_dt_s, predict_n)
    for i, ev in enumerate(events):
        if progress is not None and i % 500 == 0:
            progress(i)
        if isinstance(ev, DeckObservation):
            run.on_observation(
                ev, synchronous=schedule == "synchronous", grid=grid, every_s=predict_interval_s
            )
        elif isinstance(ev, PredictionRecord):
            p = ev.prediction
            run.predict(ev.t_s, p.t0_s, p.dt_s, p.n, p)
        elif schedule == "recorded" and isinstance(ev, IdentificationStarted):
            run.on_started(ev)
        elif schedule == "recorded" and isinstance(ev, Identification):
            run.on_applied(ev)
    if progress is not None:
        progress(len(events))
    health = est.health(run.state, run.last_obs_t_s) if math.isfinite(run.last_obs_t_s) else None
    return ReplayResult(
        method=est.method,
        schedule=schedule,
        predictions=tuple(run.predictions),
        not_ready=run.not_ready,
        identifications=tuple(run.identifications),
        failed_identifications=run.failed,
        confident_from_s=run.confident_from_s,
        final_health=health,
        notes=tuple(run.notes),
    )


def max_recorded_difference(result: ReplayResult) -> tuple[int, float]:
    """(number compared, largest |replayed - recorded| over roll, pitch and z) of paired predictions."""
    n, worst = 0, 0.0
    for rp in result.predictions:
        rec = rp.recorded
        if rec is None:
            continue
        p = rp.prediction
        if rec.n != p.n:
            return n + 1, math.inf
        d = max(
            float(np.max(np.abs(p.roll_rad - rec.roll_rad))),
            float(np.max(np.abs(p.pitch_rad - rec.pitch_rad))),
            float(np.max(np.abs(p.z_ned_m - rec.z_ned_m))),
        )
        n, worst = n + 1, max(worst, d)
    return n, worst
