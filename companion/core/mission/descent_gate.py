"""Wait, then commit short: when MPC-NE's final descent onto a heaving deck may begin, and when to wave off.

On ``rough`` the deck heaves faster than the drone can follow (up to 3.7 m/s against PX4's 3 m/s
climb), and J2's waiting band lies ``h_d`` (0.35 m) above it: a landing MPC-NE rides the heave low
over the deck and the deck comes up to meet it at whatever tilt it has then. The forecast is good
for about 1 s, not for the 2 s of the MPC horizon nor the 5 s of a descent from the heave envelope.

With ``mission.descent_gate`` the landing drone instead waits in the world frame,
``descent_gate_wait_height_m`` over the mean deck, where the rising-deck guard (``deck_guard_m``)
climbs away from any crest predicted higher, and from where a crest is a second's descent away. J2
(the descent itself) is switched on only while :func:`descent_window` finds a contact time the drone
can reach at ``descent_gate_speed_m_s`` within ``descent_gate_horizon_s`` where the deck's tilt
stays under ``descent_gate_tilt_deg`` with its forecast's uncertainty (``descent_gate_sigmas``
standard deviations per axis) and the deck is not rising faster than
``descent_gate_rise_max_m_s``. A committed descent is rechecked each tick; while the gear is above
``descent_gate_decision_m`` and no such window is left, the drone waves off and waits again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import maximum_filter1d

from companion.config.sections.mission import MissionConfig
from companion.core.records import DeckPrediction
from companion.core.touchdown import deck_tilt_rad

__all__ = ["DescentWindow", "descent_window", "path_clear", "patient_tilt_limit_rad", "tilt_bound_rad"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True, slots=True)
class DescentWindow:
    """A contact time the drone can reach on a deck predicted level and not rising fast.

    ``t_contact_s``: the earliest such time; ``tilt_bound_rad``: the deck tilt's upper bound around it
    (the forecast plus its uncertainty, worst within ``descent_gate_margin_s``); ``deck_rise_m_s``:
    the deck's predicted upward speed then (the fastest within ``descent_gate_rise_margin_s``);
    ``gap_m``: the gear's height above the deck then if the drone did not move."""

    t_contact_s: float
    tilt_bound_rad: float
    deck_rise_m_s: float
    gap_m: float


def tilt_bound_rad(prediction: DeckPrediction, sigmas: float) -> FloatArray:
    """The deck tilt's upper bound per prediction step, rad: arccos(cos r cos p) of the roll and pitch
    each moved ``sigmas`` of its forecast std away from level (the forecast alone without std)."""
    roll = np.abs(prediction.roll_rad)
    pitch = np.abs(prediction.pitch_rad)
    if sigmas > 0.0 and prediction.roll_std_rad is not None and prediction.pitch_std_rad is not None:
        roll = roll + sigmas * prediction.roll_std_rad
        pitch = pitch + sigmas * prediction.pitch_std_rad
    return deck_tilt_rad(np.minimum(roll, 0.5 * math.pi), np.minimum(pitch, 0.5 * math.pi))


def descent_window(
    cfg: MissionConfig,
    prediction: DeckPrediction,
    t_s: float,
    gear_z_ned_m: float,
    *,
    tilt_limit_rad: float,
) -> DescentWindow | None:
    """The earliest reachable level contact within ``descent_gate_horizon_s`` of ``t_s``, or None.

    A prediction step at t* qualifies when (1) the tilt bound (:func:`tilt_bound_rad`), worst within
    ``descent_gate_margin_s`` either side of t*, is at most ``tilt_limit_rad``; (2) the deck rises at
    most ``descent_gate_rise_max_m_s`` then (-dz/dt, NED; the fastest rise within
    ``descent_gate_rise_margin_s`` either side); (3) the gear, now at ``gear_z_ned_m`` (NED,
    m), can be on the deck by then: its height above the predicted deck at t* is at most
    ``descent_gate_speed_m_s`` (t* - t_s - ``descent_gate_reaction_s``); (4) with
    ``descent_gate_clear_path``, the deck does not come up through the descent before t*
    (:func:`path_clear`).
    """
    times = prediction.times_s()
    dt = prediction.dt_s
    bound = tilt_bound_rad(prediction, cfg.descent_gate_sigmas)
    half = max(round(cfg.descent_gate_margin_s / dt), 0)
    score = maximum_filter1d(bound, size=2 * half + 1, mode="nearest") if half else bound
    deck_z = prediction.z_ned_m
    rise = -np.gradient(deck_z, dt) if deck_z.size > 1 else np.zeros_like(deck_z)
    rise_half = max(round(cfg.descent_gate_rise_margin_s / dt), 0)
    if rise_half:
        rise = maximum_filter1d(rise, size=2 * rise_half + 1, mode="nearest")
    gap = deck_z - gear_z_ned_m
    reach = cfg.descent_gate_speed_m_s * np.maximum(times - t_s - cfg.descent_gate_reaction_s, 0.0)
    ok = (
        (times >= t_s)
        & (times <= t_s + cfg.descent_gate_horizon_s)
        & (score <= tilt_limit_rad)
        & (rise <= cfg.descent_gate_rise_max_m_s)
        & (gap <= reach)
    )
    if cfg.descent_gate_clear_path:
        ok &= path_clear(times, deck_z, t_s, gear_z_ned_m, cfg.descent_gate_speed_m_s)
    idx = np.flatnonzero(ok)
    if not idx.size:
        return None
    k = int(idx[0])
    return DescentWindow(
        t_contact_s=float(times[k]),
        tilt_bound_rad=float(score[k]),
        deck_rise_m_s=float(rise[k]),
        gap_m=float(gap[k]),
    )


def patient_tilt_limit_rad(cfg: MissionConfig, waited_s: float) -> float:
    """The gate's tilt limit after ``waited_s`` in LAND since the landing gate opened, rad:
    ``descent_gate_tilt_deg`` plus ``descent_gate_patience_deg_s`` per second after
    ``descent_gate_patience_delay_s``, at most ``descent_gate_patience_max_deg`` more. On rough a
    window under 8 deg that is also reachable and not rising fast comes about every 20 s, and a wait
    of minutes ends in a landing on low battery with no gate at all."""
    grow_s = waited_s - cfg.descent_gate_patience_delay_s
    extra_deg = 0.0
    if cfg.descent_gate_patience_deg_s > 0.0 and grow_s > 0.0:
        extra_deg = min(cfg.descent_gate_patience_deg_s * grow_s, cfg.descent_gate_patience_max_deg)
    return math.radians(cfg.descent_gate_tilt_deg + extra_deg)


def path_clear(
    times_s: FloatArray, deck_z_ned_m: FloatArray, t_s: float, gear_z_ned_m: float, speed_m_s: float
) -> npt.NDArray[np.bool_]:
    """Per prediction step k, whether the deck stays under the latest descent onto it: the gear
    holding ``gear_z_ned_m`` (NED, m) from ``t_s``, then sinking at ``speed_m_s`` to meet the deck at
    t_k, path(t) = max(gear_z, z_k - v (t_k - t)). The deck must be below the path at every step
    j < k from ``t_s`` on: z_j > gear_z and q_j = z_j - v t_j >= q_k (prefix minima, vectorised).

    A contact on the falling side of a crest is reachable only once the crest has passed under the
    drone: otherwise the rising crest meets the descending drone first."""
    future = times_s >= t_s
    below_gear = np.where(future, deck_z_ned_m - gear_z_ned_m, np.inf)
    q = np.where(future, deck_z_ned_m - speed_m_s * times_s, np.inf)
    before = np.concatenate(([np.inf], np.minimum.accumulate(below_gear)[:-1]))
    q_before = np.concatenate(([np.inf], np.minimum.accumulate(q)[:-1]))
    return np.asarray((before > 0.0) & (q_before >= q), dtype=np.bool_)
