"""Re-running the deck estimator over recorded events, in simulated time (pure: no I/O, no clock).

Two schedules:

* ``recorded`` - identifications begin and are applied exactly where the log says the app did
  (``IdentificationStarted`` / ``Identification`` records) and predictions are made at the
  recorded prediction points on the recorded grids. Records that carry the estimator's
  observation/identification counts are placed by them (see :func:`_placement`), so a
  prediction computed on a snapshot in an executor and logged later still replays on that
  snapshot. With the recorded method and config this reproduces the recorded predictions.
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
    recorded = schedule == "recorded"
    inline, keyed = _placement(events, recorded=recorded)
    # without recorded prediction points, predict every predict_interval_s of observation time
    grid = None if any(isinstance(e, PredictionRecord) for e in events) else (predict_dt_s, predict_n)

    def fire(marker: EstimatorEvent) -> None:
        if isinstance(marker, PredictionRecord):
            p = marker.prediction
            run.predict(marker.t_s, p.t0_s, p.dt_s, p.n, p if marker.method == est.method else None)
        elif isinstance(marker, IdentificationStarted):
            run.on_started(marker)
        elif isinstance(marker, Identification):
            run.on_applied(marker)

    for marker in keyed.pop(0, []):
        fire(marker)
    for i, ev in enumerate(inline):
        if progress is not None and i % 500 == 0:
            progress(i)
        if isinstance(ev, DeckObservation):
            run.on_observation(ev, synchronous=not recorded, grid=grid, every_s=predict_interval_s)
            for marker in keyed.pop(run.state.n_obs, []):
                fire(marker)
        else:
            fire(ev)
    if keyed:
        left = sum(len(v) for v in keyed.values())
        run.notes.append(
            f"{left} recorded estimator calls refer to more observations ({min(keyed)}+) than the log "
            f"holds ({run.state.n_obs}); not replayed"
        )
    if progress is not None:
        progress(len(inline))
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


def _placement(
    events: Sequence[EstimatorEvent], *, recorded: bool
) -> tuple[list[EstimatorEvent], dict[int, list[EstimatorEvent]]]:
    """Split ``events`` into those replayed at their position in the log and those placed by the
    estimator state they record (``n_observations``; for predictions also ``n_identifications``).

    A keyed event with ``n_observations = k`` runs right after the replay's k-th accepted
    observation; among those, an identification start first, then applications and predictions
    by identification count (a prediction made from a state with j identifications after the
    j-th application and before the next). The synchronous schedule drops recorded
    identification markers (it identifies on its own).
    """
    inline: list[EstimatorEvent] = []
    items: list[tuple[int, float, int, EstimatorEvent]] = []
    applied = 0
    for seq, ev in enumerate(events):
        if isinstance(ev, DeckObservation):
            inline.append(ev)
            continue
        if not recorded and not isinstance(ev, PredictionRecord):
            continue
        if isinstance(ev, Identification):
            applied += 1
        n = ev.n_observations
        if n is None:
            inline.append(ev)
            continue
        if isinstance(ev, IdentificationStarted):
            sub = -math.inf
        elif isinstance(ev, Identification):
            sub = applied - 0.5
        else:
            sub = math.inf if not recorded or ev.n_identifications is None else float(ev.n_identifications)
        items.append((n, sub, seq, ev))
    keyed: dict[int, list[EstimatorEvent]] = {}
    for n, _, _, ev in sorted(items, key=lambda x: (x[0], x[1], x[2])):
        keyed.setdefault(n, []).append(ev)
    return inline, keyed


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
