"""Re-running the mission and the controller over a recorded flight, tick by tick, in simulated time.

Pure: the recorded events go in, the replayed ticks come out; no I/O, no clock. The functions are
the app's own (:mod:`companion.core.pipeline`): ``on_frame``, ``on_deck_observation``,
``identification_window`` / ``identify`` / ``apply_identification``, ``tick``, ``report_compute``.

How the app's concurrency is reproduced
    The core state has two halves written by different tasks: frames, deck observations and
    identifications write the estimator / pad-track / frame-age half, in the order the log holds
    them; the control tick writes the mission / controller half (``tick`` then ``report_compute``),
    one tick after the other. A tick runs on a snapshot taken before the events that arrive while it
    computes in its executor, so each logged :class:`ControlTick` carries the counts of the events
    its snapshot had seen. Replay runs a tick right after the event that completed those counts
    (:func:`place_ticks`), on the recorded :class:`~companion.core.pipeline.VehicleStatus`, and
    reports the recorded compute time to ``report_compute``. The two halves never write the same
    field, so merging the tick's result at once is what the app's later merge amounts to.

Identification schedules
    ``recorded``: begun where the log's ``IdentificationStarted`` is (``identification_window`` at
    its time), identified at once on that window (the app ran the same pure ``identify`` in an
    executor), applied where the log's ``Identification`` is. The app runs one identification at
    a time, so one begun without an ``Identification`` before the next began failed in the app
    too (its ``identify`` raised) and is dropped. With the recorded estimator and its
    config this is the app's estimator exactly. ``at-tick``: another estimator or estimator config
    identifies on its own schedule, checked after every tick and applied at once.

A tick that raised in the app (``ControlTick.error``) is an input when replaying the recorded
controller: the replay fails it too (the mission sees the failed MPC as it did in flight), even if
the replayed tick does not raise; the exception came from something the log does not hold.

With another landing method or config the replay is open loop: the vehicle statuses are the
recorded ones; the vehicle never responded to the replayed commands.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from companion.core.mission.records import MissionCommand, MissionState, MissionStatus, MpcHealth, Transition
from companion.core.pipeline import (
    CoreSetup,
    CoreState,
    adopt_tick,
    apply_identification,
    identification_window,
    init_core,
    on_deck_observation,
    on_frame,
    report_compute,
    tick,
)
from companion.core.records import DeckObservation, VelocitySetpoint
from companion.core.waves import IdentifiedModes, WavesError
from companion.io.flight_log import ControlTick, CoreStart, FrameEvent, Identification, IdentificationStarted

__all__ = [
    "ID_SCHEDULES",
    "CoreEvent",
    "DecisionReplay",
    "ReplayedTick",
    "is_chain_event",
    "place_ticks",
    "replay_decisions",
    "setpoint_difference",
]

ID_SCHEDULES: tuple[str, ...] = ("recorded", "at-tick")

CoreEvent = FrameEvent | DeckObservation | IdentificationStarted | Identification | ControlTick
ChainEvent = FrameEvent | DeckObservation | IdentificationStarted | Identification
Counts = tuple[int, int, int, int]

# the exceptions the app's control loop survives (a tick that raises is an MPC failure)
_TICK_ERRORS = (ArithmeticError, ValueError, LookupError, TypeError, RuntimeError)


@dataclass(frozen=True, kw_only=True)
class ReplayedTick:
    """One tick run again: the recorded tick and what the replay's core decided on its inputs.

    ``state`` is the mission state after the replayed tick; ``error`` is set when it raised."""

    recorded: ControlTick
    setpoint: VelocitySetpoint | None
    command: MissionCommand | None
    state: MissionState
    prediction_source: str = ""
    error: str = ""

    @property
    def t_s(self) -> float:
        return self.recorded.t_s


@dataclass(frozen=True, kw_only=True)
class DecisionReplay:
    """What the replayed mission and controller did over the whole log."""

    method: str
    waves_method: str
    identification_schedule: str
    ticks: tuple[ReplayedTick, ...]
    transitions: tuple[Transition, ...]
    final: MissionStatus
    n_identifications: int
    n_failed_identifications: int
    n_ticks_placed_inexactly: int
    notes: tuple[str, ...]


def is_chain_event(ev: CoreEvent) -> bool:
    """Whether ``ev`` changes the estimator / pad-track / frame-age half of the core state."""
    if isinstance(ev, FrameEvent):
        return ev.event == "arrived"
    return not isinstance(ev, ControlTick)


def _count_of(ev: ChainEvent) -> int:
    """Which of the four counts (frames, observations, begun, applied) ``ev`` advances."""
    if isinstance(ev, FrameEvent):
        return 0
    if isinstance(ev, DeckObservation):
        return 1
    if isinstance(ev, IdentificationStarted):
        return 2
    return 3


def place_ticks(events: Sequence[CoreEvent]) -> tuple[list[ChainEvent], list[list[ControlTick]], int]:
    """(chain events in log order, ticks to run after each, number placed inexactly).

    ``slots[0]`` runs before the first chain event, ``slots[i]`` right after ``chain[i - 1]``: the
    first point at which the counts of chain events reach the tick's recorded counts. That is the
    snapshot's point exactly when no record was lost (each chain event advances one count);
    otherwise the tick runs at the first point past its counts and is counted as inexact.
    """
    chain: list[ChainEvent] = []
    counts: list[Counts] = [(0, 0, 0, 0)]
    ticks: list[ControlTick] = []
    for ev in events:
        if isinstance(ev, ControlTick):
            ticks.append(ev)
        elif is_chain_event(ev):
            chain.append(ev)
            c = list(counts[-1])
            c[_count_of(ev)] += 1
            counts.append((c[0], c[1], c[2], c[3]))
    slots: list[list[ControlTick]] = [[] for _ in counts]
    pos, inexact = 0, 0
    last = len(counts) - 1
    for t in ticks:
        key = t.counts
        while pos < last and not all(have >= want for have, want in zip(counts[pos], key, strict=True)):
            pos += 1
        if counts[pos] != key:
            inexact += 1
        slots[pos].append(t)
    return chain, slots, inexact


@dataclass
class _Run:
    setup: CoreSetup
    state: CoreState
    schedule: str
    pending: tuple[float, IdentifiedModes | None] | None
    ticks: list[ReplayedTick]
    transitions: list[Transition]
    notes: list[str]
    follow_failures: bool = False
    n_ident: int = 0
    n_failed: int = 0

    def identify(self, t_s: float) -> tuple[bool, IdentifiedModes | None]:
        """Begin an identification at ``t_s`` if one is due: (was one due, its modes or None if it
        failed)."""
        self.state, window = identification_window(self.setup, self.state, t_s)
        if window is None:
            return False, None
        try:
            return True, self.setup.estimator.identify(window)
        except WavesError:
            self.n_failed += 1
            return True, None

    def apply(self, modes: IdentifiedModes) -> None:
        self.state = apply_identification(self.setup, self.state, modes)
        self.n_ident += 1

    def on_chain(self, ev: ChainEvent) -> None:
        if isinstance(ev, FrameEvent):
            self.state = on_frame(self.state, ev.t_s)
        elif isinstance(ev, DeckObservation):
            self.state = on_deck_observation(self.setup, self.state, ev)
        elif self.schedule != "recorded":
            return  # the replay's estimator identifies on its own schedule
        elif isinstance(ev, IdentificationStarted):
            due, modes = self.identify(ev.t_s)
            if due:
                self.pending = (ev.t_s, modes)  # an unapplied earlier one failed in the app
            else:
                self.notes.append(
                    f"identification begun at {ev.t_s:.3f} s in the log is not due in the replay"
                )
        else:
            self.on_applied(ev)

    def on_applied(self, ev: Identification) -> None:
        if self.pending is None:
            self.notes.append(f"identification applied at {ev.t_s:.3f} s has no begun one to apply; skipped")
            return
        (t_started, modes), self.pending = self.pending, None
        if ev.t_started_s is not None and ev.t_started_s != t_started:
            self.notes.append(
                f"identification applied at {ev.t_s:.3f} s was begun at {ev.t_started_s:.3f} s in the "
                f"log, at {t_started:.3f} s in the replay"
            )
        if modes is not None:
            self.apply(modes)

    def failed(self, rec: ControlTick, error: str) -> None:
        """The tick raised: as in the app, no result is merged and the mission sees a failed MPC."""
        self.state = replace(self.state, mpc_health=MpcHealth.FAILED)
        self.ticks.append(
            ReplayedTick(
                recorded=rec, setpoint=None, command=None, state=self.state.mission.state, error=error
            )
        )

    def on_tick(self, rec: ControlTick) -> None:
        vehicle = rec.vehicle
        try:
            new, out = tick(self.setup, self.state, vehicle)
        except _TICK_ERRORS as err:
            self.failed(rec, f"{type(err).__name__}: {err}")
        else:
            if rec.error and self.follow_failures:
                self.failed(rec, f"{rec.error} (recorded; the replayed tick did not raise)")
                self.identify_at_tick(vehicle.t_s)
                return
            self.state = adopt_tick(self.state, new)
            self.state = report_compute(self.setup, self.state, out, rec.compute_s)
            self.transitions.extend(out.transitions)
            self.ticks.append(
                ReplayedTick(
                    recorded=rec,
                    setpoint=out.setpoint,
                    command=out.command,
                    state=self.state.mission.state,
                    prediction_source=out.prediction_source,
                )
            )
        self.identify_at_tick(vehicle.t_s)

    def identify_at_tick(self, t_s: float) -> None:
        if self.schedule != "recorded":
            _, modes = self.identify(t_s)
            if modes is not None:
                self.apply(modes)


def replay_decisions(
    events: Sequence[CoreEvent],
    setup: CoreSetup,
    start: CoreStart,
    *,
    schedule: str,
    follow_recorded_failures: bool = False,
    progress: Callable[[int], None] | None = None,
) -> DecisionReplay:
    """Run ``setup``'s core over ``events`` (the log's core events, in write order) from the
    recorded start (``init_core`` at ``start.t_s`` with ``start.seed``); see the module doc.

    ``follow_recorded_failures``: a tick that raised in the app fails in the replay too, whether
    or not the replayed tick raises (replaying the recorded controller: the exception came from
    something the log does not hold); otherwise the replayed tick's own outcome counts (another
    controller)."""
    if schedule not in ID_SCHEDULES:
        raise ValueError(f"identification schedule must be one of {ID_SCHEDULES}, got {schedule!r}")
    chain, slots, inexact = place_ticks(events)
    run = _Run(
        setup=setup,
        state=init_core(setup, start.t_s, seed=start.seed),
        schedule=schedule,
        pending=None,
        ticks=[],
        transitions=[],
        notes=[],
        follow_failures=follow_recorded_failures,
    )
    if inexact:
        run.notes.append(
            f"{inexact} ticks saw more frames/observations/identifications than the log holds before "
            "them (records lost): run at the first point past their counts"
        )
    for i, slot in enumerate(slots):
        if i:
            run.on_chain(chain[i - 1])
            if progress is not None and i % 500 == 0:
                progress(i)
        for rec in slot:
            run.on_tick(rec)
    if progress is not None:
        progress(len(chain))
    return DecisionReplay(
        method=setup.controller.name,
        waves_method=setup.estimator.method,
        identification_schedule=schedule,
        ticks=tuple(run.ticks),
        transitions=tuple(run.transitions),
        final=run.state.mission,
        n_identifications=run.n_ident,
        n_failed_identifications=run.n_failed,
        n_ticks_placed_inexactly=inexact,
        notes=tuple(run.notes),
    )


def setpoint_difference(a: VelocitySetpoint | None, b: VelocitySetpoint | None) -> float:
    """Largest absolute difference of velocity (m/s) and yaw rate (rad/s) between two setpoints;
    0 when both are None, ``inf`` when only one is, or when one holds and the other does not."""
    if a is None or b is None:
        return 0.0 if a is b else math.inf
    if a.hold != b.hold:
        return math.inf
    dv = [abs(x - y) for x, y in zip(a.vel_ned_m_s, b.vel_ned_m_s, strict=True)]
    return max(*dv, abs(a.yaw_rate_rad_s - b.yaw_rate_rad_s))
