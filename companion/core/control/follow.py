"""The deck as the drone can follow it: MPC-NE's landing on a deck that heaves faster than the drone.

On ``rough`` the deck heaves at up to 6-7 m/s; PX4 lets the drone climb at 3 m/s and sink at 1.5 m/s
(MPC_Z_VEL_MAX_UP / _DN). J1 pulls the landing drone onto the predicted deck and J2's waiting region
lies a fixed height above it, so MPC-NE rides the heave: where the deck outruns the drone it either
falls behind a trough and is met by the next crest, or is caught by a crest it cannot climb away from
(tuning seed 1008867452: the deck rising at 6.5 m/s met a drone climbing at 3 m/s, 1.7 m/s relative,
tipped). :func:`followable_horizon` gives MPC-NE the deck as a drone within ``follow_up_m_s`` /
``follow_down_m_s`` can follow it (:func:`followable_deck`) and charges the steps where that profile
is above the deck as tilted: the drone waits above the followable profile and touches down only where
the deck is both level and slow enough to meet at the touchdown speed.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import numpy.typing as npt
from scipy.special import ndtri

from companion.config.sections.control import ControlConfig
from companion.core.control.tracker import HorizonData
from companion.core.records import DeckPrediction

__all__ = ["FOLLOW_GAP_M", "followable_deck", "followable_horizon", "landing_horizon", "tilt_gated_horizon"]

FloatArray = npt.NDArray[np.float64]

FOLLOW_GAP_M = 0.02  # a followable profile this far above the deck is no longer the deck


def followable_deck(deck_z_ned_m: FloatArray, dt_s: float, up_m_s: float, down_m_s: float) -> FloatArray:
    """The lowest height profile (NED z, m; one per ``dt_s`` step) that stays at or above the deck,
    rises no faster than ``up_m_s`` and sinks no faster than ``down_m_s``: the deck as a drone within
    those vertical speeds can follow it. Where the deck is slow enough it is the deck itself; ahead
    of a crest rising faster it climbs early, behind a trough falling faster it lags above.

    Backward pass f_k = min_(j>=k) (z_j + u dt (j - k)) (be at every later crest in time), then the
    forward pass with ``down_m_s``, which only raises steps that would sink too fast and so keeps the
    backward bound. Both are running minima of z shifted by a ramp (vectorised).
    """
    z = np.asarray(deck_z_ned_m, dtype=np.float64)
    ramp = np.arange(z.size, dtype=np.float64) * dt_s
    up = up_m_s * ramp
    back = np.minimum.accumulate((z + up)[::-1])[::-1] - up
    down = down_m_s * ramp
    return np.asarray(np.minimum.accumulate(back - down) + down, dtype=np.float64)


def followable_horizon(cfg: ControlConfig, hz: HorizonData, prediction: DeckPrediction) -> HorizonData:
    """``hz`` with the deck replaced by the followable profile (:func:`followable_deck`) of the deck's
    upper bound, the prediction less ``follow_sigmas`` of its heave std, over ``follow_lookahead_s``
    of ``prediction`` (at least the horizon; the prediction's end holds); and, where the profile is more than
    :data:`FOLLOW_GAP_M` above that bound, the tilt² raised to ``follow_unsafe_tilt_deg``².

    Where the deck outruns the drone, the profile is planned ``follow_standoff_m`` above it (a second
    pass on the deck raised there): J2's barrier lets the plan reach its "deck" freely (f -> 0 below
    0.1 m), and J1 sinks ``landing_sink_m`` below it, so a profile that only just clears a crest the
    drone cannot follow let the drone be met by it (tuning seed 1008867452, the crest at 6 m/s)."""
    dt = cfg.dt_pred_s
    n_p = hz.t_s.size
    n_ahead = max(n_p, round(cfg.follow_lookahead_s / dt))
    times = hz.t_s[-1] + dt * np.arange(1, n_ahead - n_p + 1, dtype=np.float64)
    deck = np.concatenate([hz.deck_z_ned_m, prediction.sample(times)[2]])  # the horizon's own samples
    std = prediction.std_at(np.concatenate([hz.t_s, times]))
    if std is not None and cfg.follow_sigmas > 0.0:
        deck = deck - cfg.follow_sigmas * std[2]
    speeds = (dt, cfg.follow_up_m_s, cfg.follow_down_m_s)
    follow = followable_deck(deck, *speeds)
    if cfg.follow_standoff_m > 0.0:  # where the deck outruns the drone, stay a standoff above it
        outrun = deck - follow > FOLLOW_GAP_M
        follow = followable_deck(np.where(outrun, deck - cfg.follow_standoff_m, deck), *speeds)
    follow = np.where(deck - follow > 1e-9, follow, deck)[:n_p]  # the deck itself where followed
    deck = deck[:n_p]
    if np.array_equal(follow, hz.deck_z_ned_m):  # followed all along: the horizon unchanged
        return hz
    vz = np.gradient(follow, dt) if n_p > 1 else np.zeros_like(follow)
    return HorizonData(
        t_s=hz.t_s,
        deck_z_ned_m=follow,
        deck_vz_ned_m_s=np.asarray(vz, dtype=np.float64),
        tilt_sq_rad2=_charged_as_tilted(cfg, hz.tilt_sq_rad2, deck - follow > FOLLOW_GAP_M),
    )


def _charged_as_tilted(
    cfg: ControlConfig, tilt_sq_rad2: FloatArray, unsafe_steps: npt.NDArray[np.bool_]
) -> FloatArray:
    """``tilt_sq_rad2`` raised to ``follow_unsafe_tilt_deg``² at ``unsafe_steps``: J2 does not touch
    down there."""
    unsafe = math.radians(cfg.follow_unsafe_tilt_deg) ** 2
    return np.asarray(
        np.where(unsafe_steps, np.maximum(tilt_sq_rad2, unsafe), tilt_sq_rad2), dtype=np.float64
    )


def tilt_gated_horizon(cfg: ControlConfig, hz: HorizonData, prediction: DeckPrediction) -> HorizonData:
    """``hz`` with the tilt² raised to ``follow_unsafe_tilt_deg``² at the steps where the deck's tilt
    is not below ``tilt_gate_deg`` with probability ``tilt_gate_prob``, from the forecast's roll and
    pitch std: the tilt's upper bound sqrt((|roll| + k s_roll)² + (|pitch| + k s_pitch)²), k the
    ``tilt_gate_prob`` quantile of a normal (1.28 for 0.9), per axis. Unchanged without std."""
    std = prediction.std_at(hz.t_s)
    if std is None:
        return hz
    roll, pitch, _ = prediction.sample(hz.t_s)
    k = float(ndtri(cfg.tilt_gate_prob))
    bound = np.hypot(np.abs(roll) + k * std[0], np.abs(pitch) + k * std[1])
    risky = bound > math.radians(cfg.tilt_gate_deg)
    return replace(hz, tilt_sq_rad2=_charged_as_tilted(cfg, hz.tilt_sq_rad2, risky))


def landing_horizon(cfg: ControlConfig, hz: HorizonData, prediction: DeckPrediction) -> HorizonData:
    """What MPC-NE's landing sees of the deck: the tilt gate (``tilt_gate_deg`` > 0) on the predicted
    tilt, then the followable deck (``follow_lookahead_s`` > 0); ``hz`` itself with both off."""
    if cfg.tilt_gate_deg > 0.0:
        hz = tilt_gated_horizon(cfg, hz, prediction)
    if cfg.follow_lookahead_s > 0.0:
        hz = followable_horizon(cfg, hz, prediction)
    return hz
