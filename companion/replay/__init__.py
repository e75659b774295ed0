"""Post-flight analysis: read a log (ours or a foreign bag), re-run the deck estimator and — where
the log has the app's control ticks — the mission state machine and the controller in simulated
time, compare with what was recorded, draw the plots and write ``summary.json``.

Entry point: ``zerotilt replay LOG`` (:mod:`companion.replay.cli`); programmatic use:
:func:`companion.replay.run.replay`. The estimator alone: :func:`run_estimator`; the whole core,
tick by tick, through :mod:`companion.core.pipeline`: :func:`replay_decisions`.
"""

from companion.replay.decisions import DecisionReplay, ReplayedTick, replay_decisions
from companion.replay.engine import ReplayedPrediction, ReplayResult, run_estimator
from companion.replay.errors import ReplayError
from companion.replay.source import ReplayInput, load_input

__all__ = [
    "DecisionReplay",
    "ReplayError",
    "ReplayInput",
    "ReplayResult",
    "ReplayedPrediction",
    "ReplayedTick",
    "load_input",
    "replay_decisions",
    "run_estimator",
]
