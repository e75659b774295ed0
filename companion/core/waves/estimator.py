"""The deck-motion estimator facade: what every method shares, around one registered method.

Call pattern (all pure; the state is an immutable value)::

    est = make_estimator(cfg.waves)               # cfg.waves.method picks the method
    state = est.init()
    state = est.observe(state, obs)               # every DeckObservation, cheap (< 1 ms)
    if est.identify_due(state, now_s):
        state, window = est.begin_identification(state, now_s)
        modes = est.identify(window)              # heavy (<= 50 ms): run it in an executor thread
        state = est.apply_identification(state, modes)   # cheap, back on the caller's thread
    pred = est.predict(state, t0_s, dt_s, n)      # DeckPrediction, or NotReady (never NaN)
    h = est.health(state, now_s)                  # WaveHealth: online skill, FFT accuracy, confident

The methods (:data:`ESTIMATOR_METHODS`, from :mod:`companion.core.waves.registry`) sit behind
:class:`~companion.core.waves.protocol.DeckEstimator`, one module each under
:mod:`companion.core.waves.methods`. The facade refuses bad samples, keeps the sample log, schedules
identifications, and keeps the online skill:

Online skill (issue 3 "Confidence"): every ``skill_interval_s`` the estimator stores its own
predictions for 0.5 s and 1.0 s ahead, of every candidate the method offers; each is checked against
the first observation near its target time (interpolated on a short predicted grid, so the check is
at the observation's exact time); the RMS over the last ``skill_window_s`` is reported by
:meth:`WaveEstimator.health`. Where a method offers several candidates, each axis switches to the
one whose recent checks are clearly better (``WavesState.choice``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.config.sections.waves import WavesConfig
from companion.core.records import DeckObservation, DeckPrediction
from companion.core.waves.errors import UnknownMethodError, WindowError
from companion.core.waves.protocol import DeckEstimator, Seen
from companion.core.waves.records import (
    IdentifiedModes,
    NotReady,
    ObservationWindow,
    RejectCounts,
    WaveHealth,
)
from companion.core.waves.registry import ESTIMATORS, estimator_names
from companion.core.waves.samples import SampleLog

__all__ = [
    "ESTIMATOR_METHODS",
    "SKILL_HORIZONS_S",
    "WaveEstimator",
    "WavesState",
    "make_estimator",
]

FloatArray = npt.NDArray[np.float64]

ESTIMATOR_METHODS: tuple[str, ...] = estimator_names()
SKILL_HORIZONS_S: tuple[float, float] = (0.5, 1.0)
_SKILL_GRID_S = np.array([-0.1, -0.05, 0.0, 0.05, 0.1])
_MAX_ANGLE_RAD = 0.5 * math.pi
_CHOICE_CHECKS = 200
_CHOICE_INTERVAL_S = 1.0
_MAX_ABS_Z_M = 1.0e4


@dataclass(frozen=True, kw_only=True, slots=True)
class _Pending:
    """A prediction made for ``t_target_s`` = made time + horizon, on the short grid around it."""

    t_target_s: float
    horizon: int  # index into SKILL_HORIZONS_S
    values: FloatArray  # (C, 3, 5): each candidate's roll, pitch, z on t_target_s + _SKILL_GRID_S
    choice: tuple[int, int, int]  # the candidate predict() used per axis when this was made


@dataclass(frozen=True, kw_only=True, slots=True)
class _Check:
    """One checked prediction: pooled roll/pitch squared error of what predict() said, and each
    candidate's squared error per axis, ``sq`` (C, 3)."""

    t_s: float
    horizon: int
    sq_pooled: float
    sq: FloatArray


@dataclass(frozen=True, kw_only=True)
class WavesState:
    """Everything one estimator knows at its last observation. Immutable; functions return new ones.

    ``method_state`` is the method's own record (its filters and models); the rest is shared."""

    method: str
    log: SampleLog
    method_state: Any
    modes: IdentifiedModes | None = None
    first_obs_t_s: float = math.nan
    last_identify_t_s: float = -math.inf
    n_obs: int = 0
    n_ident: int = 0
    noise: tuple[float, float, float] = (0.01, 0.01, 0.02)
    rejected: RejectCounts = field(default_factory=RejectCounts)
    next_skill_t_s: float = -math.inf
    pending: tuple[_Pending, ...] = ()
    checks: tuple[_Check, ...] = ()
    # The checks' times and pooled squared errors per horizon, in time order (what health() sums):
    # every check of ``checks`` and possibly older ones (trimmed only when appending).
    skill_t_s: tuple[tuple[float, ...], ...] = ((), ())
    skill_sq: tuple[tuple[float, ...], ...] = ((), ())
    choice: tuple[int, int, int] = (0, 0, 0)  # the candidate predict() uses per axis
    next_choice_t_s: float = -math.inf


def make_estimator(cfg: WavesConfig, method: str | None = None) -> WaveEstimator:
    """The estimator ``method`` (default ``cfg.method``); :class:`UnknownMethodError` if unknown."""
    name = cfg.method if method is None else method
    entry = ESTIMATORS.get(name)
    if entry is None:
        raise UnknownMethodError(f"unknown waves method {name!r}; choose one of {', '.join(ESTIMATORS)}")
    return WaveEstimator(method=name, cfg=cfg, impl=entry.build(cfg))


@dataclass(frozen=True, kw_only=True)
class WaveEstimator:
    """One deck-motion method (``impl``) with its configuration; all calls are pure functions of
    the state."""

    method: str
    cfg: WavesConfig
    impl: DeckEstimator[Any]

    # -- per sample -------------------------------------------------------------------------

    def init(self) -> WavesState:
        """The state before any observation."""
        keep = self.cfg.window_s + 2.0 * self.cfg.fft_interval_s
        return WavesState(method=self.method, log=SampleLog.empty(keep), method_state=self.impl.init())

    def observe(self, state: WavesState, obs: DeckObservation) -> WavesState:
        """Take one observation (cheap). Out-of-order, duplicate, non-finite or absurd samples are
        refused and counted in ``state.rejected``; they never raise and never reach the method."""
        t = float(obs.t_s)
        roll, pitch, z = float(obs.roll_rad), float(obs.pitch_rad), float(obs.pos_ned_m[2])
        rej = state.rejected
        if not (math.isfinite(t) and math.isfinite(roll) and math.isfinite(pitch) and math.isfinite(z)):
            return replace(state, rejected=replace(rej, non_finite=rej.non_finite + 1))
        if state.n_obs and t == state.log.last_t_s:
            return replace(state, rejected=replace(rej, duplicate=rej.duplicate + 1))
        if state.n_obs and t < state.log.last_t_s:
            return replace(state, rejected=replace(rej, out_of_order=rej.out_of_order + 1))
        if abs(roll) > _MAX_ANGLE_RAD or abs(pitch) > _MAX_ANGLE_RAD or abs(z) > _MAX_ABS_Z_M:
            return replace(state, rejected=replace(rej, out_of_range=rej.out_of_range + 1))

        vals = np.array([roll, pitch, z], dtype=np.float64)
        pending, checks, skill_t, skill_sq = self._check_skill(state, t, vals)
        new_checks = bool(checks) and (not state.checks or checks[-1] is not state.checks[-1])
        noise = (float(obs.tilt_noise_rad), float(obs.tilt_noise_rad), float(obs.pos_noise_m))
        state = replace(
            state,
            method_state=self.impl.observe(state.method_state, t, vals, noise),
            log=state.log.append(t, roll, pitch, z),
            first_obs_t_s=t if state.n_obs == 0 else state.first_obs_t_s,
            n_obs=state.n_obs + 1,
            noise=noise,
            pending=pending,
            checks=checks,
            skill_t_s=skill_t,
            skill_sq=skill_sq,
        )
        if new_checks and t >= state.next_choice_t_s:
            state = replace(state, choice=self._choose(state), next_choice_t_s=t + _CHOICE_INTERVAL_S)
        if t >= state.next_skill_t_s and self._ready(state):
            state = self._record_skill(state, t)
        return state

    # -- identification ---------------------------------------------------------------------

    def identify_due(self, state: WavesState, t_s: float) -> bool:
        """True when an identification should start at ``t_s`` (every ``fft_interval_s`` once
        ``min_window_s`` of observations exist). Always False for a method without one (``hold``)."""
        if not self.impl.identifies or state.n_obs < 8:
            return False
        if state.log.last_t_s - state.first_obs_t_s < self.cfg.min_window_s:
            return False
        return t_s - state.last_identify_t_s >= self.cfg.fft_interval_s

    def begin_identification(self, state: WavesState, t_s: float) -> tuple[WavesState, ObservationWindow]:
        """Mark an identification as started at ``t_s`` and copy its window (last ``window_s``)."""
        t, v = state.log.window(state.log.last_t_s - self.cfg.window_s)
        window = ObservationWindow(t_s=t, values=v, noise=state.noise, prior=state.modes)
        return replace(state, last_identify_t_s=t_s), window

    def identify(self, window: ObservationWindow) -> IdentifiedModes:
        """The heavy part (pure; thread-safe): identify modes on ``window``. Raises
        :class:`~companion.core.waves.errors.WindowError` for a window too short to use."""
        if not self.impl.identifies:
            raise UnknownMethodError(f"method {self.method!r} has no identification")
        try:
            return self.impl.identify(window)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError, ZeroDivisionError) as err:
            raise WindowError(
                f"{self.method} identification failed on {window.n} samples over "
                f"{window.duration_s:.2f} s: {err}"
            ) from err

    def apply_identification(self, state: WavesState, modes: IdentifiedModes) -> WavesState:
        """Take an identification's result (cheap): for the Kalman methods new modes start, vanished
        modes are dropped, surviving modes keep their state and covariance (sec. III-A-2)."""
        seen = Seen(log=state.log, noise=state.noise, n_obs=state.n_obs)
        own = self.impl.apply(state.method_state, modes, seen)
        return replace(state, method_state=own, modes=modes, n_ident=state.n_ident + 1)

    # -- prediction -------------------------------------------------------------------------

    def _ready(self, state: WavesState) -> bool:
        return state.n_obs > 0 and self.impl.ready(state.method_state)

    def _candidates(self, state: WavesState, t_s: FloatArray) -> FloatArray:
        """Each candidate forecast (C, 3, n) of roll, pitch, z at ``t_s`` (the state must be ready)."""
        own, impl = state.method_state, self.impl
        return np.array([impl.candidate(own, state.log, t_s, k) for k in range(impl.n_candidates(own))])

    def predict(self, state: WavesState, t0_s: float, dt_s: float, n: int) -> DeckPrediction | NotReady:
        """Deck motion on ``t0_s + k dt_s``, k < n (eq. 12), or :class:`NotReady` with the reason.

        Never returns NaN: a non-finite prediction (a numerical fault) is reported as NotReady."""
        if not (math.isfinite(t0_s) and math.isfinite(dt_s) and dt_s > 0.0 and n >= 1):
            return NotReady(
                t_s=t0_s if math.isfinite(t0_s) else 0.0, reason=f"bad grid t0={t0_s} dt={dt_s} n={n}"
            )
        if not self._ready(state):
            reason = "no observations yet" if state.n_obs == 0 else "no modes identified yet"
            return NotReady(t_s=t0_s, reason=reason)
        t = t0_s + dt_s * np.arange(n, dtype=np.float64)
        v, std = self.impl.forecast(state.method_state, state.log, t, state.choice)
        if not np.all(np.isfinite(v)) or (std is not None and not np.all(np.isfinite(std))):
            return NotReady(t_s=t0_s, reason="numerical fault in the prediction")
        if std is None:
            return DeckPrediction(t0_s=t0_s, dt_s=dt_s, roll_rad=v[0], pitch_rad=v[1], z_ned_m=v[2])
        return DeckPrediction(
            t0_s=t0_s,
            dt_s=dt_s,
            roll_rad=v[0],
            pitch_rad=v[1],
            z_ned_m=v[2],
            roll_std_rad=std[0],
            pitch_std_rad=std[1],
            z_std_m=std[2],
        )

    # -- online skill -----------------------------------------------------------------------

    def _record_skill(self, state: WavesState, t_s: float) -> WavesState:
        targets = np.array([t_s + h for h in SKILL_HORIZONS_S])
        grid = (targets[:, None] + _SKILL_GRID_S[None, :]).reshape(-1)
        cands = self._candidates(state, grid)
        nxt = t_s + self.cfg.skill_interval_s
        if not np.all(np.isfinite(cands)):
            return replace(state, next_skill_t_s=nxt)
        v = cands.reshape(cands.shape[0], 3, len(SKILL_HORIZONS_S), _SKILL_GRID_S.size)
        new = tuple(
            _Pending(t_target_s=float(targets[k]), horizon=k, values=v[:, :, k, :], choice=state.choice)
            for k in range(len(SKILL_HORIZONS_S))
        )
        return replace(state, pending=state.pending + new, next_skill_t_s=nxt)

    def _check_skill(
        self, state: WavesState, t_s: float, vals: FloatArray
    ) -> tuple[
        tuple[_Pending, ...], tuple[_Check, ...], tuple[tuple[float, ...], ...], tuple[tuple[float, ...], ...]
    ]:
        """Check the pending predictions whose target is near ``t_s`` against ``vals`` (3,); returns
        the pending left, and the checks of the last ``skill_window_s`` (also per horizon)."""
        keep: list[_Pending] = []
        new_checks: list[_Check] = []
        match = self.cfg.skill_match_s
        for p in state.pending:
            if t_s < p.t_target_s - match:
                keep.append(p)
                continue
            if t_s <= p.t_target_s + match:
                # Linear interpolation on the short grid at the observation's exact time.
                u = (t_s - p.t_target_s - _SKILL_GRID_S[0]) / (_SKILL_GRID_S[1] - _SKILL_GRID_S[0])
                i = min(max(int(u), 0), _SKILL_GRID_S.size - 2)
                w = u - i
                pred = p.values[:, :, i] * (1.0 - w) + p.values[:, :, i + 1] * w  # (C, 3)
                sq = (pred - vals[None, :]) ** 2
                chosen = [sq[min(p.choice[j], sq.shape[0] - 1), j] for j in (0, 1)]
                new_checks.append(
                    _Check(t_s=t_s, horizon=p.horizon, sq_pooled=0.5 * float(sum(chosen)), sq=sq)
                )
            # else: no observation near the target (a gap) - dropped unchecked.
        checks = state.checks
        skill_t, skill_sq = state.skill_t_s, state.skill_sq
        t_from = t_s - self.cfg.skill_window_s
        if new_checks or (checks and checks[0].t_s < t_from):
            cut = 0
            while cut < len(checks) and checks[cut].t_s < t_from:
                cut += 1
            checks = checks[cut:] + tuple(new_checks)
        if new_checks:
            new_t, new_sq = list(skill_t), list(skill_sq)
            for k in {c.horizon for c in new_checks}:
                i = bisect.bisect_left(skill_t[k], t_from)  # in time order: drops exactly t < t_from
                new_t[k] = skill_t[k][i:] + tuple(c.t_s for c in new_checks if c.horizon == k)
                new_sq[k] = skill_sq[k][i:] + tuple(c.sq_pooled for c in new_checks if c.horizon == k)
            skill_t, skill_sq = tuple(new_t), tuple(new_sq)
        return tuple(keep), checks, skill_t, skill_sq

    def _choose(self, state: WavesState) -> tuple[int, int, int]:
        """Per axis, switch to the candidate whose last checks (up to 200, at least
        ``min_skill_samples``) are 20 % better than the current one's."""
        recent = [c for c in state.checks[-_CHOICE_CHECKS:] if c.sq.shape[0] > 1]
        if len(recent) < self.cfg.min_skill_samples:
            return state.choice
        tot = np.sum(np.stack([c.sq for c in recent]), axis=0)  # (C, 3)
        out = list(state.choice)
        for j in range(3):
            best = int(np.argmin(tot[:, j]))
            if tot[best, j] < 0.8 * tot[min(out[j], tot.shape[0] - 1), j]:
                out[j] = best
        return out[0], out[1], out[2]

    def health(self, state: WavesState, t_s: float) -> WaveHealth:
        """The estimator's own view of its quality at ``t_s`` (see :class:`WaveHealth`)."""
        c = self.cfg
        t_from = t_s - c.skill_window_s
        if state.n_obs:  # the checks kept are those of the last skill_window_s before the last observation
            t_from = max(t_from, state.log.last_t_s - c.skill_window_s)
        per_horizon = [
            sq[bisect.bisect_left(ts, t_from) :]
            for ts, sq in zip(state.skill_t_s, state.skill_sq, strict=True)
        ]
        counts = [len(sq) for sq in per_horizon]
        skills = [math.sqrt(sum(sq) / len(sq)) if sq else math.inf for sq in per_horizon]
        age = t_s - state.log.last_t_s if state.n_obs else math.inf
        fft_acc = state.modes.fft_accuracy_hz if state.modes is not None else math.inf
        ready = self._ready(state)
        reasons: list[tuple[bool, Callable[[], str]]] = [  # in order; only the first failing is told
            (not ready, lambda: "not ready: no identification yet" if state.n_obs else "no observations"),
            (age > c.stale_after_s, lambda: f"stale: last observation {age:.2f} s old"),
            (min(counts) < c.min_skill_samples, lambda: f"too few skill checks ({min(counts)})"),
            (
                skills[0] > c.confident_skill_0p5_rad,
                lambda: f"0.5 s skill {skills[0]:.4f} rad above threshold",
            ),
            (
                skills[1] > c.confident_skill_1p0_rad,
                lambda: f"1.0 s skill {skills[1]:.4f} rad above threshold",
            ),
            (
                fft_acc > self.impl.fft_accuracy_gate_hz,
                lambda: f"FFT accuracy {fft_acc:.4f} Hz above threshold",
            ),
        ]
        failing = next((say for bad, say in reasons if bad), None)
        n_modes = self.impl.modes_per_axis(state.method_state)
        return WaveHealth(
            t_s=t_s,
            method=self.method,
            ready=ready,
            confident=failing is None,
            reason="confident" if failing is None else failing(),
            skill_0p5_rad=skills[0],
            skill_1p0_rad=skills[1],
            n_skill_0p5=counts[0],
            n_skill_1p0=counts[1],
            fft_accuracy_hz=fft_acc,
            n_modes=n_modes,
            last_obs_age_s=age,
            n_observations=state.n_obs,
            n_identifications=state.n_ident,
            rejected=state.rejected,
        )
