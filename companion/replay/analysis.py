"""Prediction error against what was then observed, by horizon; mission timeline figures.

A prediction made at ``t_s`` is scored at horizon ``h`` against the observation nearest
``t_s + h`` (see :func:`horizon_scores`); observations are noisy, so the figures include the
measurement noise (about its RMS at h = 0 for an estimator that filters).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.records import DeckObservation, DeckPrediction
from companion.core.touchdown import TOUCHDOWN_STATE, deck_tilt_rad, landing_gate_s
from companion.io.flight_log import MissionTransition

__all__ = [
    "FIG_HORIZONS_S",
    "GATE_STATES",
    "TOUCHDOWN_STATES",
    "HorizonScores",
    "ObservedSeries",
    "gate_times",
    "horizon_scores",
    "mission_times",
    "observed_series",
    "tilt_rad",
]

FloatArray = npt.NDArray[np.float64]

FIG_HORIZONS_S: tuple[float, ...] = (0.25, 0.5, 1.0)
# Mission state names taken as the landing gate (descent with J2 on) and as touchdown.
GATE_STATES: frozenset[str] = frozenset({"land", "landing", "descend", "descent"})
TOUCHDOWN_STATES: frozenset[str] = frozenset({"touchdown", "landed", "disarm", "disarmed", "done"})


@dataclass(frozen=True, kw_only=True)
class ObservedSeries:
    """Observed deck motion, arrays of shape (n,), strictly increasing ``t_s``."""

    t_s: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    z_ned_m: FloatArray


def observed_series(observations: Sequence[DeckObservation]) -> ObservedSeries:
    """Observations sorted by time, duplicates of a time dropped (the first kept)."""
    t = np.array([o.t_s for o in observations], dtype=np.float64)
    order = np.argsort(t, kind="stable")
    t = t[order]
    keep = np.concatenate(([True], np.diff(t) > 0.0)) if t.size else np.zeros(0, dtype=bool)
    idx = order[keep]

    def col(fn: str) -> FloatArray:
        return np.array([getattr(observations[i], fn) for i in idx], dtype=np.float64)

    return ObservedSeries(
        t_s=t[keep],
        roll_rad=col("roll_rad"),
        pitch_rad=col("pitch_rad"),
        z_ned_m=np.array([observations[i].pos_ned_m[2] for i in idx], dtype=np.float64),
    )


def tilt_rad(roll_rad: FloatArray, pitch_rad: FloatArray) -> FloatArray:
    """Angle between the deck normal and the vertical (:func:`companion.core.touchdown.deck_tilt_rad`)."""
    return deck_tilt_rad(roll_rad, pitch_rad)


@dataclass(frozen=True, kw_only=True)
class HorizonScores:
    """Scored predictions at one horizon ``horizon_s``: arrays of shape (m,) over scored predictions."""

    horizon_s: float
    t_target_s: FloatArray
    pred_roll_rad: FloatArray
    pred_pitch_rad: FloatArray
    obs_roll_rad: FloatArray
    obs_pitch_rad: FloatArray

    @property
    def n(self) -> int:
        return int(self.t_target_s.size)

    def figures(self) -> dict[str, float | int]:
        """RMS and 95th-percentile absolute error of roll and pitch (rad; NaN-free: 0 scored -> inf)."""
        er = self.pred_roll_rad - self.obs_roll_rad
        ep = self.pred_pitch_rad - self.obs_pitch_rad

        def rms(e: FloatArray) -> float:
            return float(np.sqrt(np.mean(e * e))) if e.size else math.inf

        def p95(e: FloatArray) -> float:
            return float(np.percentile(np.abs(e), 95)) if e.size else math.inf

        return {
            "horizon_s": self.horizon_s,
            "n": self.n,
            "rms_roll_rad": rms(er),
            "rms_pitch_rad": rms(ep),
            "p95_roll_rad": p95(er),
            "p95_pitch_rad": p95(ep),
        }


def horizon_scores(
    predictions: Sequence[tuple[float, DeckPrediction]],
    observed: ObservedSeries,
    horizons_s: Sequence[float],
    *,
    match_s: float = 0.05,
) -> list[HorizonScores]:
    """Score each (made-at time, prediction) at every horizon against the observations.

    The prediction made at ``t`` is compared with the observation nearest ``t + h`` among those
    on the prediction's grid (within ``match_s``, about one frame at 20-30 Hz), evaluated at that
    observation's own time: noisy samples are never smoothed by interpolation, and the effective
    horizon is ``h`` to within ``match_s``. Targets with no observation that close (dropouts, the
    end of the log) are not scored.
    """
    out: list[HorizonScores] = []
    t_obs = observed.t_s
    for h in horizons_s:
        usable = [(t, p) for t, p in predictions if t + h <= p.t_end_s + 1e-9]
        target = np.array([t + h for t, _ in usable], dtype=np.float64)
        if t_obs.size and target.size:
            starts = np.array([p.t0_s for _, p in usable], dtype=np.float64)
            ends = np.array([p.t_end_s for _, p in usable], dtype=np.float64) + 1e-9
            j = np.searchsorted(t_obs, target)
            left = np.clip(j - 1, 0, t_obs.size - 1)
            right = np.clip(j, 0, t_obs.size - 1)
            best_gap = np.full(target.size, np.inf)
            nearest = np.zeros(target.size, dtype=np.intp)
            for cand in (left, right):  # the closest neighbour that lies on the prediction's grid
                t_c = t_obs[cand]
                gap = np.where((t_c >= starts) & (t_c <= ends), np.abs(t_c - target), np.inf)
                better = gap < best_gap
                nearest = np.where(better, cand, nearest)
                best_gap = np.where(better, gap, best_gap)
            ok = best_gap <= match_s
        else:
            nearest = np.zeros(target.size, dtype=np.intp)
            ok = np.zeros(target.size, dtype=bool)
        sel = np.flatnonzero(ok)
        tt = t_obs[nearest[sel]] if sel.size else np.zeros(0)
        samples = [usable[i][1].sample(np.array([tt[k]])) for k, i in enumerate(sel)]
        out.append(
            HorizonScores(
                horizon_s=float(h),
                t_target_s=tt,
                pred_roll_rad=np.array([s[0][0] for s in samples], dtype=np.float64),
                pred_pitch_rad=np.array([s[1][0] for s in samples], dtype=np.float64),
                obs_roll_rad=observed.roll_rad[nearest[sel]] if sel.size else np.zeros(0),
                obs_pitch_rad=observed.pitch_rad[nearest[sel]] if sel.size else np.zeros(0),
            )
        )
    return out


def gate_times(transitions: Sequence[MissionTransition]) -> list[float]:
    """Every entry into a :data:`GATE_STATES` state (each landing attempt), in order."""
    return [tr.t_s for tr in transitions if tr.to_state.lower() in GATE_STATES]


def mission_times(transitions: Sequence[MissionTransition]) -> tuple[float | None, float | None]:
    """(landing gate, touchdown) as :mod:`companion.core.touchdown` defines them: the first entry
    into LAND and the first entry into TOUCHDOWN."""
    pairs = [(tr.t_s, tr.to_state) for tr in transitions]
    touchdown = next((t for t, state in pairs if state.lower() == TOUCHDOWN_STATE), None)
    return landing_gate_s(pairs), touchdown
