"""The cached true future equals the deck sampled directly, on and off its grid."""

from __future__ import annotations

import numpy as np
import pytest

from sitl_sim.future import TrueFuture
from sitl_sim.seas import make_deck_motion


def _direct(deck: object, t0: float, dt: float, n: int, base: float) -> tuple[np.ndarray, ...]:
    roll, pitch, z = deck.sample(t0 + dt * np.arange(n))  # type: ignore[attr-defined]
    return roll, pitch, z + base


@pytest.mark.parametrize(("t0", "dt"), [(12.35, 0.02), (0.0, 0.01), (3.0 + 1e-12, 0.02), (7.123, 0.02)])
def test_prediction_matches_the_deck_sampled_directly(t0: float, dt: float) -> None:
    deck = make_deck_motion("rough", 3)
    future = TrueFuture(deck, -1.5, block_s=2.0)
    pred = future.prediction(t0, dt, 150)
    roll, pitch, z = _direct(deck, t0, dt, 150, -1.5)
    np.testing.assert_allclose(pred.roll_rad, roll, atol=1e-9)
    np.testing.assert_allclose(pred.pitch_rad, pitch, atol=1e-9)
    np.testing.assert_allclose(pred.z_ned_m, z, atol=1e-9)
    assert pred.t0_s == t0
    assert pred.dt_s == dt


def test_on_grid_requests_are_served_from_blocks_computed_once() -> None:
    future = TrueFuture(make_deck_motion("harsh", 1), 0.0, block_s=10.0)
    future.prediction(0.05, 0.02, 101)
    assert future.cached_samples == 1000  # one 10 s block covers 0.05 .. 2.05 s
    future.prediction(9.0, 0.02, 101)  # reaches 11 s: one more block
    assert future.cached_samples == 2000
    future.prediction(4.37, 0.02, 50)
    assert future.cached_samples == 2000


def test_bad_requests_are_refused() -> None:
    future = TrueFuture(make_deck_motion("calm", 0), 0.0)
    with pytest.raises(ValueError, match="n >= 1"):
        future.prediction(1.0, 0.02, 0)
    with pytest.raises(ValueError, match="grid"):
        TrueFuture(make_deck_motion("calm", 0), 0.0, grid_s=0.0)
