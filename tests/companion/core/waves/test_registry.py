"""The registry: every entry builds a method that keeps the protocol's promises; lsq-kf composes its
fallback from the ar-kf method or the AR of the observations, by its table alone."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.config.sections.waves import WavesConfig
from companion.core.records import DeckObservation, DeckPrediction
from companion.core.waves import make_estimator
from companion.core.waves.estimator import WaveEstimator, WavesState
from companion.core.waves.methods.ar_kf import ArKf
from companion.core.waves.methods.lsq_kf import LsqKf, LsqKfConfig
from companion.core.waves.registry import ESTIMATORS, config_tables


def _feed(est: WaveEstimator, t_end_s: float, seed: int = 0) -> WavesState:
    """A two-mode deck at ~30 Hz with 0.01 rad noise, identified whenever due."""
    rng = np.random.default_rng(seed)
    state = est.init()
    for t in np.arange(0.0, t_end_s, 1 / 30):
        roll = 0.2 * math.sin(2 * math.pi * 0.11 * t) + 0.05 * math.sin(2 * math.pi * 0.23 * t + 1.0)
        obs = DeckObservation(
            t_s=float(t),
            pos_ned_m=(0.0, 0.0, 0.2 * math.sin(2 * math.pi * 0.1 * t)),
            roll_rad=roll + float(rng.normal(0.0, 0.01)),
            pitch_rad=0.5 * roll,
            yaw_rad=0.0,
            tilt_noise_rad=0.01,
            pos_noise_m=0.02,
        )
        state = est.observe(state, obs)
        if est.identify_due(state, float(t)):
            state, window = est.begin_identification(state, float(t))
            state = est.apply_identification(state, est.identify(window))
    return state


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_every_registered_method_builds_and_says_who_it_is(name: str) -> None:
    est = make_estimator(WavesConfig(), name)
    assert est.impl.name == name
    assert est.method == name
    state = est.init()
    assert state.method_state == est.impl.init(), "init is pure: the same state twice"
    assert est.impl.n_candidates(state.method_state) >= 1
    table = ESTIMATORS[name].config
    assert table is None or config_tables()[name] is table
    assert ESTIMATORS[name].summary


def test_hold_forecasts_the_last_observation_and_never_identifies() -> None:
    est = make_estimator(WavesConfig(), "hold")
    state = _feed(est, 3.0)
    assert state.n_ident == 0
    pred = est.predict(state, state.log.last_t_s, 0.1, 5)
    assert isinstance(pred, DeckPrediction)
    last = state.log.last_values()
    np.testing.assert_array_equal(pred.roll_rad, np.full(5, last[0]))
    np.testing.assert_array_equal(pred.z_ned_m, np.full(5, last[2]))


def _lsq(fallback: str) -> WaveEstimator:
    base = WavesConfig()
    table = dataclasses.replace(base.methods.get(LsqKfConfig), fallback=fallback)
    return make_estimator(dataclasses.replace(base, methods=base.methods.with_record(table)), "lsq-kf")


def test_lsq_kf_composes_the_ar_kf_method_as_its_fallback() -> None:
    est = _lsq("ar-kf")
    assert isinstance(est.impl, LsqKf)
    assert isinstance(est.impl.signal, ArKf)
    state = _feed(est, 12.0)
    assert state.method_state.signal.filt is not None, "the signal model runs beside the modes"
    assert est.impl.n_candidates(state.method_state) == 2
    pred = est.predict(state, state.log.last_t_s, 0.05, 20)
    assert isinstance(pred, DeckPrediction)
    assert not pred.has_std, "on the modes (choice 0) the forecast has no std"


def test_lsq_kf_with_the_ar_fallback_runs_no_signal_model() -> None:
    est = _lsq("ar")
    assert isinstance(est.impl, LsqKf)
    assert est.impl.signal is None
    state = _feed(est, 12.0)
    assert state.method_state.signal.filt is None
    assert est.impl.n_candidates(state.method_state) == 2, "the AR of the observations"
    cand = est.impl.candidate(state.method_state, state.log, np.array([state.log.last_t_s + 0.5]), 1)
    assert cand.shape == (3, 1)
    assert np.all(np.isfinite(cand))
