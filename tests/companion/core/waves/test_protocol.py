"""Any DeckEstimator works through the facade: a two-candidate method written here, with no
registry line, gets rejection, online skill and the per-axis choice of its better candidate."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config.sections.waves import WavesConfig
from companion.core.records import DeckObservation, DeckPrediction
from companion.core.waves import NotReady
from companion.core.waves.estimator import WaveEstimator
from companion.core.waves.protocol import Choice, FloatArray, Noise, Seen, pick_candidates
from companion.core.waves.records import IdentifiedModes, ObservationWindow
from companion.core.waves.samples import SampleLog


@dataclass(frozen=True)
class _Count:
    n: int = 0


@dataclass(frozen=True)
class _ZeroOrHold:
    """Candidate 0 predicts a level deck (zeros), candidate 1 holds the last observation."""

    name: str = "zero-or-hold"
    identifies: bool = False
    fft_accuracy_gate_hz: float = math.inf

    def init(self) -> _Count:
        return _Count()

    def observe(self, state: _Count, t_s: float, values: FloatArray, noise: Noise) -> _Count:
        return _Count(state.n + 1)

    def identify(self, window: ObservationWindow) -> IdentifiedModes:
        raise AssertionError("never called: identifies is False")

    def apply(self, state: _Count, modes: IdentifiedModes, seen: Seen) -> _Count:
        return state

    def ready(self, state: _Count) -> bool:
        return state.n >= 1

    def n_candidates(self, state: _Count) -> int:
        return 2

    def candidate(self, state: _Count, log: SampleLog, t_s: FloatArray, k: int) -> FloatArray:
        if k == 0:
            return np.zeros((3, t_s.size))
        return np.repeat(log.last_values()[:, None], t_s.size, axis=1)

    def forecast(
        self, state: _Count, log: SampleLog, t_s: FloatArray, choice: Choice
    ) -> tuple[FloatArray, FloatArray | None]:
        return pick_candidates(self, state, log, t_s, choice), None

    def modes_per_axis(self, state: _Count) -> tuple[int, int, int]:
        return (0, 0, 0)


def test_a_new_method_gets_skill_checks_and_switches_to_its_better_candidate() -> None:
    est = WaveEstimator(method="zero-or-hold", cfg=WavesConfig(), impl=_ZeroOrHold())
    state = est.init()
    assert isinstance(est.predict(state, 0.0, 0.1, 5), NotReady)
    for t in np.arange(0.0, 40.0, 1 / 30):
        # A slow, large tilt: holding the last value beats predicting level by far.
        roll = 0.3 + 0.02 * math.sin(2 * math.pi * 0.05 * t)
        obs = DeckObservation(
            t_s=float(t),
            pos_ned_m=(0.0, 0.0, 0.5),
            roll_rad=roll,
            pitch_rad=-0.2,
            yaw_rad=0.0,
            tilt_noise_rad=0.01,
            pos_noise_m=0.02,
        )
        state = est.observe(state, obs)
        assert not est.identify_due(state, float(t))
    state = est.observe(state, obs)  # the same sample again: refused and counted, never passed on
    assert state.rejected.duplicate == 1
    assert state.method_state.n == round(40.0 * 30)
    assert state.choice == (1, 1, 1), "every axis on the candidate that predicts better"
    h = est.health(state, state.log.last_t_s)
    assert h.n_skill_0p5 >= WavesConfig().min_skill_samples
    assert h.skill_1p0_rad < 0.02, f"skill of the chosen (hold) candidate: {h.skill_1p0_rad:.4f} rad"
    pred = est.predict(state, state.log.last_t_s, 0.1, 5)
    assert isinstance(pred, DeckPrediction)
    np.testing.assert_allclose(pred.z_ned_m, 0.5)
