"""Deck-motion estimators: one state type, four methods, the call shape the app and mission use.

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

Methods (:data:`ESTIMATOR_METHODS`):

* ``lsq-kf`` - least-squares identification on the real timestamps (identify.identify_lsq) and a
  Kalman observer of roll, pitch *and heave* with the sensor's own noise and a physically scaled
  process noise. The default (chosen by ``zerotilt bench predict``).
* ``paper-fft-kf`` - the paper's FFT (identify.identify_fft) and Kalman observer with its tuning
  (r = 0.05, q = 0.01, P0 = 10), roll and pitch; heave is held at its last observation (sec. III-A).
* ``ar`` - AR(p) least squares per axis on a uniformly resampled grid.
* ``hold`` - the last observation held.
* ``ar-kf`` - an AR model of the noise-free signal observed through a Kalman filter on the real
  timestamps (:mod:`companion.core.waves.ar_kf`); its forecast carries a standard deviation.

Online skill (issue 3 "Confidence"): every ``skill_interval_s`` the estimator stores its own
predictions for 0.5 s and 1.0 s ahead; each is checked against the first observation near its
target time (interpolated on a short predicted grid, so the check is at the observation's exact
time); the RMS over the last ``skill_window_s`` is reported by :meth:`WaveEstimator.health`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import numpy.typing as npt

from companion.config.sections.waves import WAVE_METHODS, WavesConfig
from companion.core.records import DeckObservation, DeckPrediction
from companion.core.waves import ar_kf, kalman
from companion.core.waves.errors import UnknownMethodError, WindowError
from companion.core.waves.identify import ar_extend, ar_gain, identify_ar, identify_fft, identify_lsq
from companion.core.waves.kalman import ModeFilter, NoiseModel
from companion.core.waves.records import (
    AxisModes,
    IdentifiedModes,
    NotReady,
    ObservationWindow,
    RejectCounts,
    WaveHealth,
)
from companion.core.waves.samples import SampleLog

__all__ = [
    "ESTIMATOR_METHODS",
    "SKILL_HORIZONS_S",
    "WaveEstimator",
    "WavesState",
    "make_estimator",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

ESTIMATOR_METHODS: tuple[str, ...] = WAVE_METHODS
SKILL_HORIZONS_S: tuple[float, float] = (0.5, 1.0)
_SKILL_GRID_S = np.array([-0.1, -0.05, 0.0, 0.05, 0.1])
_MAX_ANGLE_RAD = 0.5 * math.pi
_CHOICE_CHECKS = 200
_CHOICE_INTERVAL_S = 1.0
_AR_GAIN_HORIZON_S = 2.0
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
    """Everything one estimator knows at its last observation. Immutable; functions return new ones."""

    method: str
    log: SampleLog
    filt: ModeFilter | None = None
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
    choice: tuple[int, int, int] = (0, 0, 0)  # lsq-kf: 0 = modes (+ residual AR), 1 = AR fallback
    ar_gains: tuple[FloatArray | None, FloatArray | None] = (None, None)  # of ar_coeffs, raw_ar_coeffs
    next_choice_t_s: float = -math.inf
    arkf_model: ar_kf.ArKfModel | None = None  # ar-kf: the signal model and its filter
    arkf: ar_kf.ArKfState | None = None


@dataclass(frozen=True, kw_only=True)
class _MethodSpec:
    identify: Callable[[ObservationWindow, WavesConfig], IdentifiedModes] | None
    filtered_axes: tuple[int, ...]  # axes the Kalman observer measures; () for no filter
    gates_on_fft_accuracy: bool

    @cached_property
    def filtered_index(self) -> IntArray:
        """``filtered_axes`` as a read-only index array (k,)."""
        idx = np.array(self.filtered_axes, dtype=np.intp)
        idx.flags.writeable = False
        return idx


_METHODS: dict[str, _MethodSpec] = {
    "lsq-kf": _MethodSpec(identify=identify_lsq, filtered_axes=(0, 1, 2), gates_on_fft_accuracy=False),
    "paper-fft-kf": _MethodSpec(identify=identify_fft, filtered_axes=(0, 1), gates_on_fft_accuracy=True),
    "ar": _MethodSpec(identify=identify_ar, filtered_axes=(), gates_on_fft_accuracy=False),
    "hold": _MethodSpec(identify=None, filtered_axes=(), gates_on_fft_accuracy=False),
    "ar-kf": _MethodSpec(identify=None, filtered_axes=(), gates_on_fft_accuracy=False),
}


def make_estimator(cfg: WavesConfig, method: str | None = None) -> WaveEstimator:
    """The estimator ``method`` (default ``cfg.method``); :class:`UnknownMethodError` if unknown."""
    name = cfg.method if method is None else method
    if name not in _METHODS:
        raise UnknownMethodError(f"unknown waves method {name!r}; choose one of {', '.join(_METHODS)}")
    return WaveEstimator(method=name, cfg=cfg)


@dataclass(frozen=True, kw_only=True)
class WaveEstimator:
    """One deck-motion method with its configuration; all methods are pure functions of the state."""

    method: str
    cfg: WavesConfig

    @property
    def _spec(self) -> _MethodSpec:
        return _METHODS[self.method]

    def _noise_model(self, state: WavesState) -> NoiseModel:
        """The Kalman observer's noise model (a function of the config and method only)."""
        return self._noise

    @cached_property
    def _noise(self) -> NoiseModel:
        c = self.cfg
        if self.method == "paper-fft-kf":
            q = (c.kalman_q, c.kalman_q, c.kalman_q)
            return NoiseModel(paper=True, q_mode=q, q_offset=q, p0=c.kalman_p0)
        qh = c.lsq_process_noise * c.lsq_heave_noise_scale
        return NoiseModel(
            paper=False,
            q_mode=(c.lsq_process_noise, c.lsq_process_noise, qh),
            q_offset=(c.lsq_offset_noise, c.lsq_offset_noise, c.lsq_offset_noise * c.lsq_heave_noise_scale),
            p0=c.kalman_p0,
            p0_scale=c.lsq_p0_scale,
            p0_from_fit=True,
        )

    def _r_var_of(self, noise: tuple[float, float, float]) -> FloatArray:
        """Measurement variances (k,) of the filtered axes for the sensor's 1-sigma ``noise``."""
        spec = self._spec
        if self.method == "paper-fft-kf":
            return np.full(len(spec.filtered_axes), self.cfg.kalman_r)
        r = np.maximum(np.asarray(noise, dtype=np.float64)[spec.filtered_index], 1e-4) ** 2
        return np.asarray(r, dtype=np.float64)

    # -- per sample -------------------------------------------------------------------------

    def init(self) -> WavesState:
        """The state before any observation."""
        keep = self.cfg.window_s + 2.0 * self.cfg.fft_interval_s
        return WavesState(method=self.method, log=SampleLog.empty(keep))

    def observe(self, state: WavesState, obs: DeckObservation) -> WavesState:
        """Take one observation (cheap). Out-of-order, duplicate, non-finite or absurd samples are
        refused and counted in ``state.rejected``; they never raise and never reach the filter."""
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
        filt = state.filt
        spec = self._spec
        if filt is not None and spec.filtered_axes:
            filt = kalman.propagate(filt, t, self._noise_model(state))
            idx = spec.filtered_index
            filt, _ = kalman.update(filt, vals[idx], idx, self._r_var_of(noise))
        arkf = state.arkf
        if arkf is not None and state.arkf_model is not None:
            arkf = ar_kf.update(arkf, state.arkf_model, t, vals, self._arkf_noise(noise))
        state = replace(
            state,
            arkf=arkf,
            log=state.log.append(t, roll, pitch, z),
            filt=filt,
            first_obs_t_s=t if state.n_obs == 0 else state.first_obs_t_s,
            n_obs=state.n_obs + 1,
            noise=noise,
            pending=pending,
            checks=checks,
            skill_t_s=skill_t,
            skill_sq=skill_sq,
        )
        if self.method == "lsq-kf" and new_checks and t >= state.next_choice_t_s:
            state = replace(state, choice=self._choose(state), next_choice_t_s=t + _CHOICE_INTERVAL_S)
        if t >= state.next_skill_t_s and self._ready(state):
            state = self._record_skill(state, t)
        return state

    # -- identification ---------------------------------------------------------------------

    @staticmethod
    def _arkf_noise(noise: tuple[float, float, float]) -> FloatArray:
        return np.maximum(np.asarray(noise, dtype=np.float64), 1e-4) ** 2

    def identify_due(self, state: WavesState, t_s: float) -> bool:
        """True when an identification should start at ``t_s`` (every ``fft_interval_s`` once
        ``min_window_s`` of observations exist). Always False for ``hold``."""
        if (self._spec.identify is None and self.method != "ar-kf") or state.n_obs < 8:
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
        fn = self._spec.identify
        if self.method == "ar-kf":
            fn = self._identify_arkf
        if fn is None:
            raise UnknownMethodError(f"method {self.method!r} has no identification")
        try:
            modes = fn(window, self.cfg)
            if self.method == "lsq-kf" and self.cfg.lsq_fallback == "ar-kf":
                try:
                    sig = self._identify_arkf(window, self.cfg).signal_model
                except ValueError:  # a window too short for the signal model: the modes alone
                    sig = None
                modes = replace(modes, signal_model=sig)
            return modes
        except (np.linalg.LinAlgError, ValueError, FloatingPointError, ZeroDivisionError) as err:
            raise WindowError(
                f"{self.method} identification failed on {window.n} samples over "
                f"{window.duration_s:.2f} s: {err}"
            ) from err

    def _identify_arkf(self, window: ObservationWindow, cfg: WavesConfig) -> IdentifiedModes:
        """ar-kf: the signal model's fit (:func:`ar_kf.fit`), carried as ``ar_coeffs``/``ar_mean`` with
        the driving noise's std per grid step in ``residual_rms``."""
        model = ar_kf.fit(
            window.t_s,
            window.values,
            self._arkf_noise(window.noise),
            cfg.ar_kf_order,
            cfg.ar_kf_dt_s,
            forward_backward=cfg.ar_kf_forward_backward,
        )
        q = np.sqrt(model.q)
        return IdentifiedModes(
            method="ar-kf",
            t_ref_s=float(window.t_s[-1]),
            window_s=window.duration_s,
            fft_accuracy_hz=1.0 / max(window.duration_s, 1e-9),
            axes=(AxisModes.empty(), AxisModes.empty(), AxisModes.empty()),
            residual_rms=(float(q[0]), float(q[1]), float(q[2])),
            signal_model=model,
        )

    def _with_signal_model(self, state: WavesState, model: ar_kf.ArKfModel) -> WavesState:
        """Start the ar-kf filter, or carry it over to the re-identified model."""
        noise = self._arkf_noise(state.noise)
        if state.arkf is None or state.arkf_model is None or state.arkf_model.order != model.order:
            t, v = state.log.window(state.log.last_t_s - 2.0 * model.order * model.dt_s)
            filt = ar_kf.start(model, t, v, noise)
        else:
            filt = ar_kf.rebase(state.arkf, state.arkf_model, model)
        return replace(state, arkf_model=model, arkf=filt)

    def apply_identification(self, state: WavesState, modes: IdentifiedModes) -> WavesState:
        """Take an identification's result (cheap): new modes start, vanished modes are dropped,
        surviving modes keep their state and covariance (sec. III-A-2)."""
        if self.method == "ar-kf":
            if modes.signal_model is None:
                raise UnknownMethodError("ar-kf identification without its signal model")
            if not state.n_obs:
                return state
            state = self._with_signal_model(state, modes.signal_model)
            return replace(state, modes=modes, n_ident=state.n_ident + 1)
        if modes.signal_model is not None and state.n_obs:
            state = self._with_signal_model(state, modes.signal_model)
        axes = self._spec.filtered_axes
        steps = math.ceil(_AR_GAIN_HORIZON_S / self.cfg.ar_dt_s)
        gains = (
            ar_gain(modes.ar_coeffs, steps) if modes.ar_coeffs is not None else None,
            ar_gain(modes.raw_ar_coeffs, steps) if modes.raw_ar_coeffs is not None else None,
        )
        state = replace(state, modes=modes, n_ident=state.n_ident + 1, ar_gains=gains)
        if not axes or state.n_obs == 0:
            return state
        filt = state.filt
        if filt is None:
            offsets = np.array([ax.offset for ax in modes.axes], dtype=np.float64)
            filt = kalman.empty_filter(modes.t_ref_s, offsets, self._noise_model(state).p0)
            filt = kalman.propagate(filt, state.log.last_t_s, self._noise_model(state))
        tol = (
            modes.fft_accuracy_hz * 1.01 if self.method == "paper-fft-kf" else self.cfg.lsq_match_tolerance_hz
        )
        cluster = (
            0.0 if self.method == "paper-fft-kf" else modes.fft_accuracy_hz * self.cfg.lsq_cluster_factor
        )
        filt = kalman.apply_modes(
            filt,
            modes,
            self._noise_model(state),
            match_tolerance_hz=tol,
            filtered_axes=axes,
            cluster_hz=cluster,
        )
        return replace(state, filt=filt)

    # -- prediction -------------------------------------------------------------------------

    def _ready(self, state: WavesState) -> bool:
        if state.n_obs == 0:
            return False
        if self.method == "hold":
            return True
        if self.method == "ar":
            return state.modes is not None and state.modes.ar_coeffs is not None
        if self.method == "ar-kf":
            return state.arkf is not None
        return state.filt is not None and state.filt.n_modes > 0

    def _n_candidates(self, state: WavesState) -> int:
        """C, the number of candidate forecasts: ``lsq-kf`` has two once its identification gave
        an AR of the observations, the other methods one."""
        modes = state.modes
        if self.method in ("hold", "ar", "ar-kf") or modes is None:
            return 1
        if state.arkf is not None and self.cfg.lsq_fallback == "ar-kf":
            return 2
        return 2 if modes.raw_ar_coeffs is not None and modes.raw_ar_mean is not None else 1

    def _candidate(self, state: WavesState, t_s: FloatArray, k: int) -> FloatArray:
        """Candidate ``k`` < C (see :meth:`_candidates`), shape (3, n) (the state must be ready)."""
        if self.method == "hold":
            return np.repeat(state.log.last_values()[:, None], t_s.size, axis=1)
        if self.method == "ar":
            return self._ar_values(state, t_s)
        if self.method == "ar-kf":
            return self._arkf_forecast(state, t_s)[0]
        modes = state.modes
        if k == 1 and state.arkf is not None and self.cfg.lsq_fallback == "ar-kf":
            return self._arkf_forecast(state, t_s)[0]
        if k == 1 and modes is not None and modes.raw_ar_coeffs is not None and modes.raw_ar_mean is not None:
            return self._ar_run(state, t_s, modes.raw_ar_coeffs, modes.raw_ar_mean, None, state.ar_gains[1])
        if state.filt is None:
            raise UnknownMethodError("filter missing on a ready state")  # unreachable by _ready
        out = kalman.values_at(state.filt, t_s)
        if modes is not None and modes.ar_coeffs is not None and np.any(modes.ar_coeffs):
            out = out + self._ar_run(state, t_s, modes.ar_coeffs, np.zeros(3), state.filt, state.ar_gains[0])
        if 2 not in self._spec.filtered_axes:
            out[2] = state.log.last_values()[2]
        return out

    def _candidates(self, state: WavesState, t_s: FloatArray) -> FloatArray:
        """Each candidate forecast (C, 3, n) of roll, pitch, z at ``t_s`` (the state must be ready).

        ``lsq-kf`` has two: the Kalman modes plus the residual AR, and the AR of the observations
        (the fallback for a sea no few sinusoids describe); the other methods have one."""
        return np.array([self._candidate(state, t_s, k) for k in range(self._n_candidates(state))])

    def _values(self, state: WavesState, t_s: FloatArray) -> FloatArray:
        """The forecast (3, n) predict() gives: per axis the candidate ``state.choice`` selects
        (only the candidates chosen are computed)."""
        n_cands = self._n_candidates(state)
        pick = [min(c, n_cands - 1) for c in state.choice]
        cands = {k: self._candidate(state, t_s, k) for k in sorted(set(pick))}
        return np.array([cands[pick[j]][j] for j in range(3)])

    def _arkf_forecast(self, state: WavesState, t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        if state.arkf is None or state.arkf_model is None:
            raise UnknownMethodError("ar-kf filter missing on a ready state")
        return ar_kf.forecast(state.arkf, state.arkf_model, t_s)

    def _ar_values(self, state: WavesState, t_s: FloatArray) -> FloatArray:
        modes = state.modes
        if modes is None or modes.ar_coeffs is None or modes.ar_mean is None:
            raise UnknownMethodError("AR coefficients missing on a ready state")
        return self._ar_run(state, t_s, modes.ar_coeffs, modes.ar_mean, None, state.ar_gains[0])

    def _ar_run(
        self,
        state: WavesState,
        t_s: FloatArray,
        coeffs: FloatArray,
        mean: FloatArray,
        filt: ModeFilter | None,
        gain: FloatArray | None,
    ) -> FloatArray:
        """AR(p) forecast (3, n) at ``t_s`` of the observations, or, with ``filt``, of the
        observations' residual about the filter's modes. ``gain`` (see identify.ar_gain) makes it
        one matrix product when the horizon fits; otherwise the AR recursion runs step by step."""
        p = coeffs.shape[1]
        dt = self.cfg.ar_dt_s
        t_last = state.log.last_t_s
        t_hist, v_hist = state.log.window(t_last - (p + 1) * dt)
        grid = np.asarray(t_last - dt * np.arange(p)[::-1], dtype=np.float64)  # oldest .. newest
        hist = np.array([np.interp(grid, t_hist, v_hist[j]) for j in range(3)]) - mean[:, None]
        hist = np.asarray(hist, dtype=np.float64)
        if filt is not None:
            hist = hist - kalman.values_at(filt, grid)
        n_steps = max(math.ceil((float(np.max(t_s)) - t_last) / dt), 0)
        if gain is not None and n_steps <= gain.shape[1]:
            fut = np.einsum("jsp,jp->js", gain[:, :n_steps], hist)
            series = np.concatenate([hist, fut], axis=1)
        else:
            series = ar_extend(coeffs, hist, n_steps)
        t_grid = t_last + dt * (np.arange(p + n_steps) - (p - 1))
        out = np.array([np.interp(t_s, t_grid, series[j]) for j in range(3)]) + mean[:, None]
        return np.asarray(out, dtype=np.float64)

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
        std: FloatArray | None = None
        use_arkf = self.method == "ar-kf" or (
            self.method == "lsq-kf"
            and state.arkf is not None
            and self.cfg.lsq_fallback == "ar-kf"
            and state.choice == (1, 1, 1)
        )
        if use_arkf:  # every axis on the signal model: its forecast and std
            v, std = self._arkf_forecast(state, t)
        else:
            v = self._values(state, t)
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
        """lsq-kf: per axis, switch to the candidate whose last checks (up to 200, at least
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
                self._spec.gates_on_fft_accuracy and fft_acc > c.fft_accuracy_threshold_hz,
                lambda: f"FFT accuracy {fft_acc:.4f} Hz above threshold",
            ),
        ]
        failing = next((say for bad, say in reasons if bad), None)
        n_modes = state.filt.modes_per_axis() if state.filt is not None else (0, 0, 0)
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
