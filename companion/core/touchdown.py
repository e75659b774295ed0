"""One definition of a touchdown, shared by the landing report, replay and campaigns.

* The touchdown is the first contact of the landing gear; its **deck tilt** is the angle between
  the deck normal and the vertical at that instant, ``arccos(cos(roll) cos(pitch))``.
* The **landing gate** is the first entry into the mission's LAND state (the paper's "time from
  the FFT threshold" counts from there, whatever aborts and retries followed); ``gate_to_touchdown_s``
  is the time from it to the touchdown.
* Where it comes from, said with every figure (:class:`TouchdownSource`): the simulator's truth
  (contact detection and the true deck attitude) when a simulator flew the landing; otherwise the
  estimator: the mission's entry into TOUCHDOWN (the autopilot's contact report) and the deck tilt
  of the deck observations the estimator was given, interpolated at that time.

Times are on whatever clock the inputs use; the caller keeps them on one.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "GATE_STATE",
    "TOUCHDOWN_STATE",
    "Touchdown",
    "TouchdownSource",
    "deck_tilt_rad",
    "landing_gate_s",
    "touchdown_from_estimator",
]

GATE_STATE = "land"
TOUCHDOWN_STATE = "touchdown"


class TouchdownSource(enum.Enum):
    """Where a touchdown's time and tilt come from."""

    SIMULATOR = "simulator truth"
    ESTIMATOR = "estimator (deck observations, mission touchdown)"


@dataclass(frozen=True, kw_only=True, slots=True)
class Touchdown:
    """A touchdown at ``t_s`` with the deck tilted ``deck_tilt_rad``; ``gate_t_s`` the landing gate."""

    t_s: float
    deck_tilt_rad: float
    source: TouchdownSource
    gate_t_s: float | None = None

    @property
    def tilt_deg(self) -> float:
        return math.degrees(self.deck_tilt_rad)

    @property
    def gate_to_touchdown_s(self) -> float | None:
        return None if self.gate_t_s is None else self.t_s - self.gate_t_s


def deck_tilt_rad(
    roll_rad: float | npt.NDArray[np.float64], pitch_rad: float | npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Angle between the deck normal and the vertical: ``arccos(cos(roll) cos(pitch))``."""
    c = np.cos(np.asarray(roll_rad, dtype=np.float64)) * np.cos(np.asarray(pitch_rad, dtype=np.float64))
    return np.asarray(np.arccos(np.clip(c, -1.0, 1.0)), dtype=np.float64)


def landing_gate_s(transitions: Iterable[tuple[float, str]]) -> float | None:
    """The first entry into LAND among ``(t_s, to_state)`` transitions (None: the gate never opened)."""
    return next((t for t, state in transitions if state.lower() == GATE_STATE), None)


def touchdown_from_estimator(
    transitions: Iterable[tuple[float, str]],
    obs_t_s: npt.NDArray[np.float64],
    obs_roll_rad: npt.NDArray[np.float64],
    obs_pitch_rad: npt.NDArray[np.float64],
) -> Touchdown | None:
    """The touchdown as the companion saw it: the first entry into TOUCHDOWN, the deck tilt of the
    deck observations interpolated there (the nearest one outside their span). None without a
    touchdown or without observations."""
    pairs = list(transitions)
    t_touch = next((t for t, state in pairs if state.lower() == TOUCHDOWN_STATE), None)
    if t_touch is None or not np.asarray(obs_t_s).size:
        return None
    tilt = deck_tilt_rad(obs_roll_rad, obs_pitch_rad)
    return Touchdown(
        t_s=t_touch,
        deck_tilt_rad=float(np.interp(t_touch, obs_t_s, tilt)),
        source=TouchdownSource.ESTIMATOR,
        gate_t_s=landing_gate_s(pairs),
    )
