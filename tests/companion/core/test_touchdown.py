"""The one touchdown definition (companion.core.touchdown)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.touchdown import (
    Touchdown,
    TouchdownSource,
    deck_tilt_rad,
    landing_gate_s,
    touchdown_from_estimator,
)

TRANSITIONS = [(10.0, "land"), (12.0, "reacquire"), (20.0, "land"), (26.0, "touchdown"), (27.0, "disarm")]


def test_deck_tilt_is_the_angle_of_the_normal_from_the_vertical() -> None:
    # the normal of a deck rolled r and pitched p has a vertical component cos r cos p
    assert float(deck_tilt_rad(math.radians(3.0), math.radians(4.0))) == pytest.approx(
        math.radians(4.9985), abs=1e-5
    )
    assert float(deck_tilt_rad(0.0, -0.2)) == pytest.approx(0.2)
    assert np.allclose(deck_tilt_rad(np.array([0.1, -0.1]), np.zeros(2)), [0.1, 0.1])


def test_the_gate_is_the_first_entry_into_land_whatever_retries_followed() -> None:
    assert landing_gate_s(TRANSITIONS) == 10.0
    assert landing_gate_s([(1.0, "gather")]) is None


def test_the_estimators_touchdown_is_the_missions_with_the_observed_tilt_there() -> None:
    t = np.array([24.0, 25.0, 26.5])
    roll = np.array([0.0, 0.1, 0.2])
    td = touchdown_from_estimator(TRANSITIONS, t, roll, np.zeros(3))
    tilt = pytest.approx(0.1 + 0.1 * 2 / 3)
    assert td == Touchdown(t_s=26.0, deck_tilt_rad=tilt, source=TouchdownSource.ESTIMATOR, gate_t_s=10.0)
    assert td is not None
    assert td.gate_to_touchdown_s == 16.0
    assert td.tilt_deg == pytest.approx(math.degrees(td.deck_tilt_rad))


def test_no_touchdown_without_the_state_or_without_observations() -> None:
    t = np.array([1.0, 2.0])
    assert touchdown_from_estimator(TRANSITIONS[:3], t, t, t) is None
    empty = np.zeros(0)
    assert touchdown_from_estimator(TRANSITIONS, empty, empty, empty) is None
