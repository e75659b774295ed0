"""The descent gate's pure decisions: when a level contact is reachable, and what a gated drone waits over."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from companion.config.sections.mission import MissionConfig
from companion.core.mission.descent_gate import (
    descent_window,
    path_clear,
    patient_tilt_limit_rad,
    tilt_bound_rad,
)
from companion.core.records import DeckPrediction

CFG = replace(MissionConfig(), descent_gate=True, descent_gate_sigmas=1.0)
DT_S = 0.02
N = 101  # 2 s


def _deck(
    *, level_at_s: float, z_ned_m: float | np.ndarray = 0.0, std_rad: float | None = None
) -> DeckPrediction:
    """A deck rolling through level at ``level_at_s`` at 0.3 rad/s (20 deg tilted 1.2 s away)."""
    t = DT_S * np.arange(N)
    roll = 0.3 * (t - level_at_s)
    z = np.broadcast_to(np.asarray(z_ned_m, dtype=np.float64), (N,)).copy()
    std = None if std_rad is None else np.full(N, std_rad)
    return DeckPrediction(
        t0_s=0.0,
        dt_s=DT_S,
        roll_rad=roll,
        pitch_rad=np.zeros(N),
        z_ned_m=z,
        roll_std_rad=std,
        pitch_std_rad=None if std is None else np.zeros(N),
        z_std_m=None if std is None else np.zeros(N),
    )


LIMIT_RAD = math.radians(5.0)


def test_a_level_contact_within_reach_is_found_at_its_first_level_moment() -> None:
    # gear 0.5 m above a still deck: reachable from 0.4 + 0.5/1.3 = 0.78 s on; level at 1.0 s
    window = descent_window(CFG, _deck(level_at_s=1.0), 0.0, -0.5, tilt_limit_rad=LIMIT_RAD)
    assert window is not None
    # the tilt within the 0.2 s margin stays under 5 deg from |t - 1.0| <= 0.29 - 0.2 = 0.09 s
    assert window.t_contact_s == pytest.approx(1.0 - 0.09, abs=DT_S)
    assert window.tilt_bound_rad <= LIMIT_RAD
    assert window.gap_m == pytest.approx(0.5)


def test_a_level_moment_out_of_reach_is_no_window() -> None:
    # the same level moment, but the gear 2 m up: 0.4 + 2/1.3 = 1.94 s to get there
    assert descent_window(CFG, _deck(level_at_s=1.0), 0.0, -2.0, tilt_limit_rad=LIMIT_RAD) is None


def test_a_deck_rising_fast_at_the_level_moment_is_no_window() -> None:
    t = DT_S * np.arange(N)
    rising = -2.0 * t  # NED: rising at 2 m/s, the gear 2.5 m above at t = 0 and 0.5 m at 1.0 s
    deck = _deck(level_at_s=1.0, z_ned_m=rising)
    assert descent_window(CFG, deck, 0.0, -2.5, tilt_limit_rad=LIMIT_RAD) is None
    slow = -0.5 * t
    window = descent_window(CFG, _deck(level_at_s=1.0, z_ned_m=slow), 0.0, -1.0, tilt_limit_rad=LIMIT_RAD)
    assert window is not None
    assert window.deck_rise_m_s == pytest.approx(0.5)


def test_an_uncertain_forecast_of_a_level_deck_is_no_window() -> None:
    deck = _deck(level_at_s=1.0, std_rad=math.radians(4.0))
    assert descent_window(CFG, deck, 0.0, -0.5, tilt_limit_rad=LIMIT_RAD) is None
    no_sigma = replace(CFG, descent_gate_sigmas=0.0)
    assert descent_window(no_sigma, deck, 0.0, -0.5, tilt_limit_rad=LIMIT_RAD) is not None


def test_the_tilt_bound_adds_sigmas_of_std_per_axis() -> None:
    deck = _deck(level_at_s=0.0, std_rad=0.05)
    bound = tilt_bound_rad(deck, 2.0)
    assert bound[0] == pytest.approx(0.1, rel=1e-6)  # level roll + 2 x 0.05
    assert np.all(bound >= tilt_bound_rad(deck, 0.0))


def test_a_deck_rising_fast_just_after_the_contact_is_no_window_with_a_rise_margin() -> None:
    t = DT_S * np.arange(N)
    # still until 1.05 s, then rising at 2 m/s (NED z falls): the level contact at ~0.91 s is on a
    # still deck, but the deck comes up within 0.2 s of it
    z = np.where(t < 1.05, 0.0, -2.0 * (t - 1.05))
    deck = _deck(level_at_s=1.0, z_ned_m=z)
    plain = replace(CFG, descent_gate_sigmas=0.0)
    window = descent_window(plain, deck, 0.0, -0.5, tilt_limit_rad=LIMIT_RAD)
    assert window is not None
    assert window.deck_rise_m_s == pytest.approx(0.0, abs=1e-9)
    margin = replace(plain, descent_gate_rise_margin_s=0.2)
    assert descent_window(margin, deck, 0.0, -0.5, tilt_limit_rad=LIMIT_RAD) is None


@pytest.mark.parametrize(
    ("rate_deg_s", "waited_s", "limit_deg"),
    [(0.0, 100.0, 8.0), (0.5, 5.0, 8.0), (0.5, 14.0, 10.0), (0.5, 100.0, 12.0)],
)
def test_the_patient_tilt_limit_grows_after_the_delay_up_to_its_maximum(
    rate_deg_s: float, waited_s: float, limit_deg: float
) -> None:
    cfg = replace(
        CFG,
        descent_gate_tilt_deg=8.0,
        descent_gate_patience_deg_s=rate_deg_s,
        descent_gate_patience_delay_s=10.0,
        descent_gate_patience_max_deg=4.0,
    )
    got = math.degrees(patient_tilt_limit_rad(cfg, waited_s))
    assert got == pytest.approx(limit_deg), f"{got:.2f} deg after {waited_s} s, expected {limit_deg} deg"


def test_a_contact_behind_a_crest_the_descent_would_meet_first_is_no_window_with_a_clear_path() -> None:
    t = DT_S * np.arange(N)
    # the deck rises to a crest 1.65 m up at 0.7 s (0.05 m under the gear), is back at 0.3 m up by
    # 1.1 s and level at 1.6 s: a descent at 1.3 m/s onto it then (1.4 m) passes the crest's time
    # at most 1.29 m up, under the crest
    z = np.select([t < 0.7, t < 1.1], [-1.65 / 0.7 * t, -1.65 + 1.35 / 0.4 * (t - 0.7)], -0.3)
    deck = _deck(level_at_s=1.6, z_ned_m=z)
    plain = replace(CFG, descent_gate_sigmas=0.0, descent_gate_rise_max_m_s=5.0)
    window = descent_window(plain, deck, 0.0, -1.7, tilt_limit_rad=LIMIT_RAD)
    assert window is not None
    assert window.t_contact_s == pytest.approx(1.51, abs=DT_S)
    clear = replace(plain, descent_gate_clear_path=True)
    assert descent_window(clear, deck, 0.0, -1.7, tilt_limit_rad=LIMIT_RAD) is None
    lower = np.where(t < 1.1, 0.2 * z, -0.3)  # the same deck with a crest 0.33 m up: clear
    assert descent_window(clear, _deck(level_at_s=1.6, z_ned_m=lower), 0.0, -1.7, tilt_limit_rad=LIMIT_RAD)


def test_the_clear_path_holds_over_a_still_deck_and_fails_behind_a_crest_above_the_gear() -> None:
    t = DT_S * np.arange(N)
    still = path_clear(t, np.zeros(N), 0.0, -1.0, 1.3)
    assert still.all()
    crest = np.where(np.abs(t - 0.5) < 0.1, -1.2, 0.0)  # a crest 0.2 m above the gear at 0.4-0.6 s
    clear = path_clear(t, crest, 0.0, -1.0, 1.3)
    assert clear[t <= 0.4].all()
    assert not clear[t > 0.61].any()
