"""The app's flight recorder: what one flight writes to its log, behind one protocol.

:class:`FlightRecorder` is the app's view of logging (frame events, control ticks, transitions,
predictions, identifications, plain records, images); :class:`LogRecorder` writes them to a
rosbag2/MCAP flight log (:class:`companion.io.flight_log.FlightLogger`, non-blocking, its own
thread); :class:`NullRecorder` records nothing, for ``[logs] enabled = false``. The app calls the
recorder unconditionally. :func:`open_recorder` picks one from the config. The flight-log package
is imported only when a log is written.

A recorder never raises into the flight: a record that cannot be built is dropped (debug log), and
a log that fails (disk full, medium gone) is reported by :meth:`FlightRecorder.problem` for the
run report and the ground station while flying goes on.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt

from companion.core.records import RecordError

if TYPE_CHECKING:
    from companion.config.model import Config
    from companion.core.mission.records import Transition
    from companion.core.pipeline import CoreSetup, CoreState, TickOutput, VehicleStatus
    from companion.core.waves import IdentifiedModes
    from companion.io.flight_log import FlightLogger

__all__ = ["CoreCounts", "FlightRecorder", "LogRecorder", "NullRecorder", "open_recorder"]

_log = logging.getLogger(__name__)

CoreCounts = tuple[int, int, int, int]
"""The core events a state has seen: frames arrived, deck observations, identifications begun
and applied (the keys a logged tick's snapshot is replayed at)."""


class FlightRecorder(Protocol):
    """What the app records in flight. Every method returns at once and never raises."""

    @property
    def path(self) -> str | None:
        """The log's directory (resolved), None when nothing is written."""
        ...

    def record(self, record: Any) -> None:
        """A plain flight-log record (UavState, VelocitySetpoint, PadPoseInCamera, DeckObservation)."""

    def image(self, t_s: float, image: npt.NDArray[np.uint8]) -> None:
        """A camera frame captured at ``t_s`` (kept at the log's image rate)."""

    def frame_event(self, t_s: float, t_capture_s: float, event: str, reason: str = "") -> None:
        """A frame arrived (``"arrived"``) or gave no pad (``"no_pad"``, ``reason``)."""

    def tick(
        self,
        vehicle: VehicleStatus,
        seen: CoreCounts,
        out: TickOutput | None,
        *,
        compute_s: float = 0.0,
        wall_s: float = 0.0,
        cpu_s: float = 0.0,
        error: str = "",
    ) -> None:
        """What a control tick was given (``vehicle``, the snapshot's counts ``seen``) and what came
        of it (``out``; None when it raised ``error``), for replay."""

    def prediction(self, out: TickOutput, snapshot: CoreState) -> None:
        """The prediction a tick used, keyed by the snapshot's counts so replay can re-make it."""

    def transition(self, tr: Transition) -> None:
        """A mission transition."""

    def identification_started(self, t_s: float, n_observations: int) -> None:
        """An identification of the deck's modes began over ``n_observations`` observations."""

    def identification(
        self, t_s: float, modes: IdentifiedModes, *, t_started_s: float, n_observations: int
    ) -> None:
        """An identification's result was applied at ``t_s``."""

    def problem(self) -> str | None:
        """Why the log is losing records (a failed write or flush), None while it is healthy."""
        ...

    def dropped(self) -> int:
        """Records lost so far (queue full, or after a write or flush failure)."""
        ...

    async def aclose(self) -> None:
        """Finish the log (drain, index, footer)."""


class NullRecorder:
    """A recorder that records nothing (``[logs] enabled = false``)."""

    path: str | None = None

    def record(self, record: Any) -> None:
        del record

    def image(self, t_s: float, image: npt.NDArray[np.uint8]) -> None:
        del t_s, image

    def frame_event(self, t_s: float, t_capture_s: float, event: str, reason: str = "") -> None:
        del t_s, t_capture_s, event, reason

    def tick(
        self,
        vehicle: VehicleStatus,
        seen: CoreCounts,
        out: TickOutput | None,
        *,
        compute_s: float = 0.0,
        wall_s: float = 0.0,
        cpu_s: float = 0.0,
        error: str = "",
    ) -> None:
        del vehicle, seen, out, compute_s, wall_s, cpu_s, error

    def prediction(self, out: TickOutput, snapshot: CoreState) -> None:
        del out, snapshot

    def transition(self, tr: Transition) -> None:
        del tr

    def identification_started(self, t_s: float, n_observations: int) -> None:
        del t_s, n_observations

    def identification(
        self, t_s: float, modes: IdentifiedModes, *, t_started_s: float, n_observations: int
    ) -> None:
        del t_s, modes, t_started_s, n_observations

    def problem(self) -> str | None:
        return None

    def dropped(self) -> int:
        return 0

    async def aclose(self) -> None:
        return None


class LogRecorder:
    """Records into a :class:`~companion.io.flight_log.FlightLogger` (see the package docstring for
    what replay needs and in which order)."""

    def __init__(self, logger: FlightLogger, *, estimator_method: str) -> None:
        from companion.io import flight_log

        self._fl = flight_log
        self._logger = logger
        self._estimator_method = estimator_method
        self.path: str | None = str(Path(logger.path).resolve())

    def record(self, record: Any) -> None:
        self._logger.log(record)

    def image(self, t_s: float, image: npt.NDArray[np.uint8]) -> None:
        self._logger.log_image(t_s, image)

    def frame_event(self, t_s: float, t_capture_s: float, event: str, reason: str = "") -> None:
        try:
            record = self._fl.FrameEvent(t_s=t_s, t_capture_s=t_capture_s, event=event, reason=reason)
        except RecordError as err:  # never let logging stop the frames task
            _log.debug("frame event not logged", extra={"error": str(err)})
            return
        self._logger.log(record)

    def tick(
        self,
        vehicle: VehicleStatus,
        seen: CoreCounts,
        out: TickOutput | None,
        *,
        compute_s: float = 0.0,
        wall_s: float = 0.0,
        cpu_s: float = 0.0,
        error: str = "",
    ) -> None:
        reason = "" if out is None or out.control is None else out.control.reason.value
        self._logger.log(
            self._fl.ControlTick(
                vehicle=vehicle,
                n_frames=seen[0],
                n_observations=seen[1],
                n_ident_started=seen[2],
                n_ident_applied=seen[3],
                setpoint=None if out is None else out.setpoint,
                command=None if out is None else out.command,
                prediction_source="" if out is None else out.prediction_source,
                hold_reason=reason,
                compute_s=compute_s,
                wall_s=wall_s,
                cpu_s=cpu_s,
                error=error,
            )
        )

    def prediction(self, out: TickOutput, snapshot: CoreState) -> None:
        # a held (not-yet-ready) prediction is logged under its own method name
        if out.prediction is None:
            return
        est = out.prediction_source == "estimator"
        self._logger.log(
            self._fl.PredictionRecord(
                t_s=out.t_s,
                method=self._estimator_method if est else out.prediction_source,
                prediction=out.prediction,
                n_observations=snapshot.waves.n_obs,
                n_identifications=snapshot.waves.n_ident,
            )
        )

    def transition(self, tr: Transition) -> None:
        self._logger.log(
            self._fl.MissionTransition(
                t_s=tr.t_s, from_state=tr.from_state.value, to_state=tr.to_state.value, reason=tr.reason
            )
        )

    def identification_started(self, t_s: float, n_observations: int) -> None:
        self._logger.log(
            self._fl.IdentificationStarted(
                t_s=t_s, method=self._estimator_method, n_observations=n_observations
            )
        )

    def identification(
        self, t_s: float, modes: IdentifiedModes, *, t_started_s: float, n_observations: int
    ) -> None:
        self._logger.log(
            self._fl.identification_record(t_s, modes, t_started_s=t_started_s, n_observations=n_observations)
        )

    def problem(self) -> str | None:
        stats = self._logger.stats()
        if stats.error is not None:
            return f"flight log failing ({stats.error}); {stats.dropped} records lost, flying on"
        return None

    def dropped(self) -> int:
        return self._logger.stats().dropped

    async def aclose(self) -> None:
        await self._logger.aclose()


def open_recorder(
    cfg: Config, *, command: str, setup: CoreSetup, state: CoreState, t_now_s: float
) -> FlightRecorder:
    """The recorder ``[logs]`` asks for: a new flight log under ``logs.directory`` opened with the
    run's info and the core's start record (``state`` is :func:`init_core`'s), or a null recorder."""
    if not cfg.logs.enabled:
        return NullRecorder()
    from companion import __version__
    from companion.config.loader import dump_toml
    from companion.io.flight_log import (
        CoreStart,
        FlightLogger,
        RunInfo,
        core_code_digest,
        epoch_offset_ns_now,
        new_log_path,
    )

    info = RunInfo(
        software_version=__version__,
        config_toml=dump_toml(cfg),
        command=command,
        epoch_offset_ns=epoch_offset_ns_now(t_now_s),
    )
    logger = FlightLogger(new_log_path(cfg.logs.directory, command), run_info=info, cfg=cfg.logs)
    logger.log(
        CoreStart(
            t_s=state.mission.started_s,  # init_core's time: no tick has run yet
            method=setup.controller.name,
            waves_method=setup.estimator.method,
            seed=cfg.sim.seed,
            prediction_n=setup.prediction_n,
            code_digest=core_code_digest(),
        )
    )
    return LogRecorder(logger, estimator_method=setup.estimator.method)
