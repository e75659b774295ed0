"""Post-flight analysis: read a log (ours or a foreign bag), re-run the deck estimator in simulated
time, compare with what was recorded, draw the plots and write ``summary.json``.

Entry point: ``zerotilt replay LOG`` (:mod:`companion.replay.cli`); programmatic use:
:func:`companion.replay.run.replay`.
"""

from companion.replay.engine import ReplayedPrediction, ReplayResult, run_estimator
from companion.replay.errors import ReplayError
from companion.replay.source import ReplayInput, load_input

__all__ = [
    "ReplayError",
    "ReplayInput",
    "ReplayResult",
    "ReplayedPrediction",
    "load_input",
    "run_estimator",
]
