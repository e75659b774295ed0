"""The seam every deck-motion method plugs into: :class:`DeckEstimator` and its registry entry.

A method is pure and clock-free: it owns one frozen state record ``S`` that it returns anew from
every call. The facade (:class:`companion.core.waves.estimator.WaveEstimator`) does what all methods
share: refusing bad samples, keeping the sample log, scheduling identifications, checking its own
predictions online (skill), choosing between a method's candidate forecasts by that skill, and the
health report. A method only says how it observes, identifies, takes an identification and forecasts.

Candidates: a method may offer several forecasts of each axis (``lsq-kf``: its modes, and a fallback
for seas no few sinusoids describe); the facade checks them all online and ``choice`` (one index per
axis of roll, pitch, heave) names the one :meth:`DeckEstimator.forecast` uses.

Shapes: ``values`` (3,) roll rad, pitch rad, heave (z NED) m; a forecast is (3, n) on ``t_s`` (n,),
its standard deviation (3, n) or None when the method has none.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from companion.core.waves.records import IdentifiedModes, ObservationWindow
from companion.core.waves.samples import SampleLog

if TYPE_CHECKING:
    from companion.config.sections.waves import WavesConfig

__all__ = ["Choice", "DeckEstimator", "EstimatorEntry", "Noise", "Seen", "SingleForecast", "pick_candidates"]

FloatArray = npt.NDArray[np.float64]
Noise = tuple[float, float, float]  # 1-sigma sensor noise: roll rad, pitch rad, heave m
Choice = tuple[int, int, int]  # candidate index per axis
S = TypeVar("S")


@dataclass(frozen=True, kw_only=True, slots=True)
class Seen:
    """What the facade has observed when an identification is taken: the sample log, the sensor's
    last noise figures and the number of samples accepted so far."""

    log: SampleLog
    noise: Noise
    n_obs: int


class DeckEstimator(Protocol[S]):
    """One deck-motion method. ``identifies`` False: :meth:`identify` is never called.
    ``fft_accuracy_gate_hz``: confidence needs the identification's FFT accuracy (1/window) at or
    below this (``inf``: no such gate; the paper's method has one, sec. III-A)."""

    @property
    def name(self) -> str: ...

    @property
    def identifies(self) -> bool: ...

    @property
    def fft_accuracy_gate_hz(self) -> float: ...

    def init(self) -> S:
        """The state before any observation."""
        ...

    def observe(self, state: S, t_s: float, values: FloatArray, noise: Noise) -> S:
        """Take one accepted sample (finite, in order, in range) before it joins the log."""
        ...

    def identify(self, window: ObservationWindow) -> IdentifiedModes:
        """The heavy part (pure, thread-safe). May raise ``ValueError``, ``LinAlgError``,
        ``FloatingPointError`` or ``ZeroDivisionError`` on a window it cannot use."""
        ...

    def apply(self, state: S, modes: IdentifiedModes, seen: Seen) -> S:
        """Take an identification's result (cheap)."""
        ...

    def ready(self, state: S) -> bool:
        """Whether :meth:`forecast` can run (the facade adds: at least one sample)."""
        ...

    def n_candidates(self, state: S) -> int:
        """C >= 1, the number of candidate forecasts on a ready state."""
        ...

    def candidate(self, state: S, log: SampleLog, t_s: FloatArray, k: int) -> FloatArray:
        """Candidate ``k`` < C at ``t_s``, (3, n) (the state must be ready)."""
        ...

    def forecast(
        self, state: S, log: SampleLog, t_s: FloatArray, choice: Choice
    ) -> tuple[FloatArray, FloatArray | None]:
        """The forecast predict() gives, (3, n), and its standard deviation or None."""
        ...

    def modes_per_axis(self, state: S) -> tuple[int, int, int]:
        """Modes the method tracks on roll, pitch, heave (0 for methods without modes)."""
        ...


def pick_candidates(
    est: DeckEstimator[S], state: S, log: SampleLog, t_s: FloatArray, choice: Choice
) -> FloatArray:
    """Per axis the candidate ``choice`` selects (3, n); only the candidates chosen are computed."""
    n_cands = est.n_candidates(state)
    pick = [min(c, n_cands - 1) for c in choice]
    cands = {k: est.candidate(state, log, t_s, k) for k in sorted(set(pick))}
    return np.array([cands[pick[j]][j] for j in range(3)])


class SingleForecast(Generic[S]):
    """The part of :class:`DeckEstimator` a method with one candidate, no tracked modes and no
    FFT-accuracy gate shares: it writes ``init``, ``identify``, ``apply``, ``ready`` and
    ``candidate`` (and ``observe`` when samples change its state)."""

    fft_accuracy_gate_hz: float = math.inf

    def observe(self, state: S, t_s: float, values: FloatArray, noise: Noise) -> S:
        return state

    def candidate(self, state: S, log: SampleLog, t_s: FloatArray, k: int) -> FloatArray:
        raise NotImplementedError

    def n_candidates(self, state: S) -> int:
        return 1

    def forecast(
        self, state: S, log: SampleLog, t_s: FloatArray, choice: Choice
    ) -> tuple[FloatArray, FloatArray | None]:
        return self.candidate(state, log, t_s, 0), None

    def modes_per_axis(self, state: S) -> tuple[int, int, int]:
        return (0, 0, 0)


@dataclass(frozen=True, kw_only=True)
class EstimatorEntry:
    """A registry line's value: how to build the method from ``[waves]``, the record type of its
    own table ``[waves.<name>]`` (None: it has no parameters) and a one-line summary for listings."""

    build: Callable[[WavesConfig], DeckEstimator[Any]]
    config: type[Any] | None
    summary: str
