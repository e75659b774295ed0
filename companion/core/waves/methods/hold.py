"""``hold``: the last observation held over the whole horizon (the baseline any predictor must beat)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.config.sections.waves import WavesConfig
from companion.core.waves.errors import UnknownMethodError
from companion.core.waves.protocol import EstimatorEntry, FloatArray, Seen, SingleForecast
from companion.core.waves.records import IdentifiedModes, ObservationWindow
from companion.core.waves.samples import SampleLog

__all__ = ["ENTRY", "Hold", "HoldState"]


@dataclass(frozen=True, kw_only=True, slots=True)
class HoldState:
    """Nothing: the sample log the facade keeps is all ``hold`` needs."""


@dataclass(frozen=True, kw_only=True)
class Hold(SingleForecast[HoldState]):
    """The last observed roll, pitch and heave, constant in time; ready from the first sample."""

    name: str = "hold"
    identifies: bool = False

    def init(self) -> HoldState:
        return HoldState()

    def identify(self, window: ObservationWindow) -> IdentifiedModes:
        raise UnknownMethodError("method 'hold' has no identification")

    def apply(self, state: HoldState, modes: IdentifiedModes, seen: Seen) -> HoldState:
        return state

    def ready(self, state: HoldState) -> bool:
        return True

    def candidate(self, state: HoldState, log: SampleLog, t_s: FloatArray, k: int) -> FloatArray:
        return np.repeat(log.last_values()[:, None], t_s.size, axis=1)


def _build(cfg: WavesConfig) -> Hold:
    return Hold()


ENTRY = EstimatorEntry(build=_build, config=None, summary="the last observation held")
