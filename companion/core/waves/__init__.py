"""Deck-motion mode identification, Kalman observer and prediction (paper sec. III-A).

Public API: :func:`make_estimator` returns a :class:`WaveEstimator` whose ``init``, ``observe``,
``identify_due``, ``begin_identification``, ``identify`` (heavy, thread-safe), ``apply_identification``,
``predict`` and ``health`` are pure functions of an immutable :class:`WavesState`.

The methods behind it are :class:`DeckEstimator` plugins, one module each under
``companion.core.waves.methods``, listed by name in :data:`ESTIMATORS`
(:mod:`companion.core.waves.registry`), each with its own config table ``[waves.<name>]``.
"""

from companion.core.waves.errors import UnknownMethodError, WavesError, WindowError
from companion.core.waves.estimator import (
    ESTIMATOR_METHODS,
    SKILL_HORIZONS_S,
    WaveEstimator,
    WavesState,
    make_estimator,
)
from companion.core.waves.protocol import DeckEstimator, EstimatorEntry
from companion.core.waves.records import (
    AxisModes,
    IdentifiedModes,
    NotReady,
    ObservationWindow,
    RejectCounts,
    WaveHealth,
)
from companion.core.waves.registry import ESTIMATORS

__all__ = [
    "ESTIMATORS",
    "ESTIMATOR_METHODS",
    "SKILL_HORIZONS_S",
    "AxisModes",
    "DeckEstimator",
    "EstimatorEntry",
    "IdentifiedModes",
    "NotReady",
    "ObservationWindow",
    "RejectCounts",
    "UnknownMethodError",
    "WaveEstimator",
    "WaveHealth",
    "WavesError",
    "WavesState",
    "WindowError",
    "make_estimator",
]
