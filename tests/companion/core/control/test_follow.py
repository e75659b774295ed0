"""The followable deck: above the deck, within the drone's vertical speeds, the deck where it can be."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import numpy.typing as npt

from companion.config.sections.control import ControlConfig
from companion.core.control.follow import (
    FOLLOW_GAP_M,
    followable_deck,
    followable_horizon,
    tilt_gated_horizon,
)
from companion.core.control.tracker import HorizonData
from companion.core.records import DeckPrediction

DT = 0.01


def _heave(amplitude_m: float, period_s: float, n: int) -> npt.NDArray[np.float64]:
    t = DT * np.arange(n)
    return np.asarray(amplitude_m * np.sin(2 * math.pi * t / period_s), dtype=np.float64)


def test_a_slow_deck_is_followed_exactly() -> None:
    z = _heave(0.4, 7.0, 700)  # harsh-like heave: at most 0.36 m/s
    np.testing.assert_allclose(followable_deck(z, DT, 2.0, 1.0), z, rtol=0.0, atol=1e-12)


def test_a_fast_deck_is_followed_within_the_speeds_and_never_below_it() -> None:
    z = _heave(3.0, 4.0, 800)  # up to 4.7 m/s: beyond both speeds
    f = followable_deck(z, DT, 2.0, 1.0)
    assert np.all(f <= z + 1e-12)  # at or above the deck (NED: up is negative)
    rate = np.diff(f) / DT
    assert rate.min() >= -2.0 - 1e-9  # rises no faster than 2 m/s
    assert rate.max() <= 1.0 + 1e-9  # sinks no faster than 1 m/s
    crests = np.flatnonzero(np.isclose(z, z.min()))
    np.testing.assert_allclose(f[crests], z[crests])  # it meets every crest
    assert (z - f).max() > 1.0  # and lags far above the troughs


def _prediction(z: npt.NDArray[np.float64], t0: float) -> DeckPrediction:
    zeros = np.zeros(z.size)
    return DeckPrediction(t0_s=t0, dt_s=DT, roll_rad=zeros, pitch_rad=zeros, z_ned_m=z)


def test_the_horizon_charges_the_steps_the_drone_cannot_follow_as_tilted() -> None:
    cfg = ControlConfig(follow_lookahead_s=3.0)
    n_p = cfg.horizon_steps
    t0 = 10.0
    z = np.asarray(-5.0 * DT * np.arange(400), dtype=np.float64)  # the deck rises at 5 m/s for 4 s
    pred = _prediction(z, t0)
    times = np.asarray(t0 + DT * np.arange(1, n_p + 1), dtype=np.float64)
    hz = HorizonData(
        t_s=times, deck_z_ned_m=z[1 : n_p + 1], deck_vz_ned_m_s=np.full(n_p, -5.0), tilt_sq_rad2=np.zeros(n_p)
    )
    out = followable_horizon(cfg, hz, pred)
    assert np.all(hz.deck_z_ned_m - out.deck_z_ned_m > FOLLOW_GAP_M)  # climbing ahead of it
    np.testing.assert_allclose(out.deck_vz_ned_m_s, -cfg.follow_up_m_s)
    np.testing.assert_allclose(out.tilt_sq_rad2, math.radians(cfg.follow_unsafe_tilt_deg) ** 2)
    still = _prediction(np.zeros(400), t0)  # a still deck: the horizon unchanged
    hz0 = HorizonData(
        t_s=times, deck_z_ned_m=np.zeros(n_p), deck_vz_ned_m_s=np.zeros(n_p), tilt_sq_rad2=np.full(n_p, 0.01)
    )
    out0 = followable_horizon(cfg, hz0, still)
    np.testing.assert_array_equal(out0.deck_z_ned_m, hz0.deck_z_ned_m)
    np.testing.assert_array_equal(out0.tilt_sq_rad2, hz0.tilt_sq_rad2)


def _rising_horizon(cfg: ControlConfig, t0: float) -> tuple[HorizonData, DeckPrediction]:
    n_p = cfg.horizon_steps
    z = np.asarray(-5.0 * DT * np.arange(400), dtype=np.float64)  # rising at 5 m/s
    times = np.asarray(t0 + DT * np.arange(1, n_p + 1), dtype=np.float64)
    hz = HorizonData(
        t_s=times, deck_z_ned_m=z[1 : n_p + 1], deck_vz_ned_m_s=np.full(n_p, -5.0), tilt_sq_rad2=np.zeros(n_p)
    )
    return hz, _prediction(z, t0)


def test_where_the_deck_outruns_the_drone_the_profile_keeps_the_standoff() -> None:
    base = ControlConfig(follow_lookahead_s=3.0)
    hz, pred = _rising_horizon(base, 10.0)
    lifted = followable_horizon(base, hz, pred)
    flat = followable_horizon(replace(base, follow_standoff_m=0.0), hz, pred)
    gap = flat.deck_z_ned_m - lifted.deck_z_ned_m
    # the standoff (less a little: the lookahead's last step, where the profile meets the held deck,
    # is not lifted and the climb to it is rate-limited)
    assert np.all(gap <= base.follow_standoff_m + 1e-9)
    assert np.all(gap >= 0.9 * base.follow_standoff_m)


def test_the_tilt_gate_charges_steps_likely_above_the_limit() -> None:
    cfg = replace(ControlConfig(), tilt_gate_deg=10.0, tilt_gate_prob=0.9)
    n_p = cfg.horizon_steps
    t0 = 5.0
    roll = np.full(400, math.radians(6.0))
    std = np.zeros(400)
    std[200:] = math.radians(4.0)  # certain for the first 2 s, then 4 deg (1-sigma) uncertain
    zeros = np.zeros(400)
    pred = DeckPrediction(
        t0_s=t0,
        dt_s=DT,
        roll_rad=roll,
        pitch_rad=zeros,
        z_ned_m=zeros,
        roll_std_rad=std,
        pitch_std_rad=std,
        z_std_m=zeros,
    )
    times = np.asarray(t0 + 1.5 + DT * np.arange(1, n_p + 1), dtype=np.float64)  # 1.5 .. 2.5 s ahead
    tilt_sq = np.full(n_p, math.radians(6.0) ** 2)
    hz = HorizonData(
        t_s=times, deck_z_ned_m=np.zeros(n_p), deck_vz_ned_m_s=np.zeros(n_p), tilt_sq_rad2=tilt_sq
    )
    out = tilt_gated_horizon(cfg, hz, pred)
    certain = times < t0 + 1.99
    np.testing.assert_array_equal(out.tilt_sq_rad2[certain], tilt_sq[certain])  # 6 deg, surely below 10
    later = times > t0 + 2.01
    np.testing.assert_allclose(out.tilt_sq_rad2[later], math.radians(cfg.follow_unsafe_tilt_deg) ** 2)
