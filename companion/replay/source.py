"""What a replay reads: our own log (every record, in write order) or a foreign bag (deck poses)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from companion.core.records import DeckObservation, UavState, VelocitySetpoint
from companion.io.flight_log import (
    ControlTick,
    CoreStart,
    ForeignBagError,
    FrameEvent,
    Identification,
    IdentificationStarted,
    LogReadError,
    MissionTransition,
    MpcSolution,
    NotAZerotiltLogError,
    PredictionRecord,
    RunInfo,
    Topic,
    read_flight_log,
    read_foreign_deck,
)
from companion.replay.decisions import CoreEvent
from companion.replay.errors import ReplayError

__all__ = ["DECISION_TOPICS", "EstimatorEvent", "ReplayInput", "load_input"]

EstimatorEvent = DeckObservation | IdentificationStarted | Identification | PredictionRecord

# What replaying the mission's and the controller's decisions needs, beyond the estimator's topics.
DECISION_TOPICS: dict[str, str] = {
    Topic.CORE_START: "the core's method, seed and start time",
    Topic.CONTROL_TICK: "each control tick's vehicle status, snapshot counts, results and compute time",
    Topic.FRAME_EVENT: "the frame arrivals (frame age)",
}


@dataclass(frozen=True, kw_only=True)
class ReplayInput:
    """Everything replay uses from one log or bag. ``events`` keep the order the app wrote them."""

    path: Path
    kind: str  # "zerotilt" or "foreign"
    run_info: RunInfo | None
    events: tuple[EstimatorEvent, ...]
    observations: tuple[DeckObservation, ...]
    uav: tuple[UavState, ...]
    transitions: tuple[MissionTransition, ...]
    mpc: tuple[MpcSolution, ...]
    setpoints: tuple[VelocitySetpoint, ...]
    source_topic: str
    problems: tuple[str, ...]
    core_events: tuple[CoreEvent, ...] = ()
    core_start: CoreStart | None = None
    missing_decision_topics: tuple[str, ...] = tuple(DECISION_TOPICS)

    @property
    def recorded_predictions(self) -> list[PredictionRecord]:
        """The predictions the app made, in order."""
        return [e for e in self.events if isinstance(e, PredictionRecord)]


def load_input(
    path: Path | str,
    *,
    topic: str | None = None,
    frame: str = "enu",
    tilt_noise_rad: float = 0.01,
    pos_noise_m: float = 0.05,
) -> ReplayInput:
    """Read ``path``: a zerotilt log when it is one, else a foreign ROS 1/ROS 2 bag.

    ``topic``/``frame`` choose the deck-pose topic and its frame in a foreign bag (a ``topic``
    forces the foreign path); ``tilt_noise_rad``/``pos_noise_m`` are the 1-sigma noise its poses
    are given (a foreign bag does not say; the estimator weighs observations by it). Raises
    :class:`ReplayError` naming the file when nothing is readable.
    """
    path = Path(path)
    if not path.exists():
        raise ReplayError(f"{path}: no such file or directory")
    if topic is None and path.suffix != ".bag":
        try:
            return _own(path)
        except NotAZerotiltLogError:
            pass  # a foreign bag, below
        except LogReadError as err:
            raise ReplayError(str(err)) from err
    try:
        deck = read_foreign_deck(
            path, topic=topic, frame=frame, tilt_noise_rad=tilt_noise_rad, pos_noise_m=pos_noise_m
        )
    except ForeignBagError as err:
        raise ReplayError(str(err)) from err
    return ReplayInput(
        path=path,
        kind="foreign",
        run_info=None,
        events=deck.observations,
        observations=deck.observations,
        uav=(),
        transitions=(),
        mpc=(),
        setpoints=(),
        source_topic=deck.topic,
        problems=deck.problems,
    )


def _own(path: Path) -> ReplayInput:
    log = read_flight_log(path)
    events = tuple(
        r
        for r in log.records
        if isinstance(r, DeckObservation | IdentificationStarted | Identification | PredictionRecord)
    )
    problems = list(log.problems)
    observations = tuple(e for e in events if isinstance(e, DeckObservation))
    if not observations:
        problems.append(f"{log.path}: no deck observations: nothing to replay the estimator on")
    core_events = tuple(
        r
        for r in log.records
        if isinstance(r, FrameEvent | DeckObservation | IdentificationStarted | Identification | ControlTick)
    )
    starts = log.of_type(CoreStart)
    ticks = log.of_type(ControlTick)
    frames = any(isinstance(r, FrameEvent) for r in core_events)
    present = {
        Topic.CORE_START: bool(starts),
        Topic.CONTROL_TICK: bool(ticks),
        # a flight in which no frame ever arrived has none to log
        Topic.FRAME_EVENT: frames or (bool(ticks) and not any(t.n_frames for t in ticks)),
    }
    missing = [t for t in DECISION_TOPICS if not present[t]]
    return ReplayInput(
        path=log.path,
        kind="zerotilt",
        run_info=log.run_info,
        events=events,
        observations=observations,
        uav=tuple(log.of_type(UavState)),
        transitions=tuple(log.of_type(MissionTransition)),
        mpc=tuple(log.of_type(MpcSolution)),
        setpoints=tuple(log.of_type(VelocitySetpoint)),
        source_topic="/zerotilt/deck/observation",
        problems=tuple(problems),
        core_events=core_events,
        core_start=starts[0] if starts else None,
        missing_decision_topics=tuple(missing),
    )
