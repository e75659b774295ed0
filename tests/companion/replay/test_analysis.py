"""Scoring predictions by horizon, against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.records import DeckObservation, DeckPrediction
from companion.io.flight_log import MissionTransition
from companion.replay.analysis import horizon_scores, mission_times, observed_series, tilt_rad

A_RAD, F_HZ = 0.2, 0.1
OMEGA = 2 * math.pi * F_HZ


def roll(t: np.ndarray) -> np.ndarray:
    return A_RAD * np.sin(OMEGA * t)


def observations(t: np.ndarray) -> list[DeckObservation]:
    return [
        DeckObservation(
            t_s=float(ti),
            pos_ned_m=(0.0, 0.0, 0.0),
            roll_rad=float(roll(np.array(ti))),
            pitch_rad=0.0,
            yaw_rad=0.0,
            tilt_noise_rad=0.0,
            pos_noise_m=0.0,
        )
        for ti in t
    ]


def predictions(times: np.ndarray, lag_s: float) -> list[tuple[float, DeckPrediction]]:
    """Predictions of the true roll delayed by ``lag_s`` (a late predictor), 1.0 s horizon."""
    out = []
    for t0 in times:
        grid = t0 + 0.01 * np.arange(101)
        out.append(
            (
                float(t0),
                DeckPrediction(
                    t0_s=float(t0),
                    dt_s=0.01,
                    roll_rad=roll(grid - lag_s),
                    pitch_rad=np.zeros(101),
                    z_ned_m=np.zeros(101),
                ),
            )
        )
    return out


T_OBS = np.arange(0.0, 60.0, 1.0 / 30.0)
T_PRED = np.arange(0.0, 58.0, 0.05)


def test_exact_predictions_score_zero() -> None:
    scores = horizon_scores(predictions(T_PRED, 0.0), observed_series(observations(T_OBS)), (0.25, 0.5, 1.0))
    for sc in scores:
        f = sc.figures()
        assert f["n"] == T_PRED.size
        assert f["rms_roll_rad"] == pytest.approx(0.0, abs=1e-6)


def test_a_late_predictor_scores_the_closed_form() -> None:
    lag = 0.2
    # roll(t) - roll(t - lag) has amplitude 2 A sin(omega lag / 2); RMS over whole periods: / sqrt 2
    expected = 2 * A_RAD * math.sin(OMEGA * lag / 2) / math.sqrt(2)
    (sc,) = horizon_scores(predictions(T_PRED, lag), observed_series(observations(T_OBS)), (0.5,))
    assert sc.figures()["rms_roll_rad"] == pytest.approx(expected, rel=0.02)


def test_dropouts_and_the_end_of_the_log_are_not_scored() -> None:
    t_obs = T_OBS[(T_OBS < 20.0) | (T_OBS > 25.0)]
    (sc,) = horizon_scores(predictions(T_PRED, 0.0), observed_series(observations(t_obs)), (1.0,))
    targets = T_PRED + 1.0
    expected = np.sum(((targets < 20.0 + 0.02) | (targets > 25.0 - 0.02)) & (targets <= T_OBS[-1] + 0.02))
    assert abs(sc.n - int(expected)) <= 2
    assert np.all((sc.t_target_s <= 20.0) | (sc.t_target_s >= 25.0))


def test_tilt_and_mission_times() -> None:
    assert np.degrees(tilt_rad(np.array([math.radians(3.0)]), np.array([math.radians(4.0)])))[
        0
    ] == pytest.approx(5.0, abs=0.01)
    transitions = [
        MissionTransition(t_s=10.0, from_state="gather", to_state="land"),
        MissionTransition(t_s=12.0, from_state="land", to_state="reacquire"),
        MissionTransition(t_s=20.0, from_state="gather", to_state="land"),
        MissionTransition(t_s=26.0, from_state="land", to_state="touchdown"),
    ]
    assert mission_times(transitions) == (10.0, 26.0)  # the gate's first opening, as the report counts
    assert mission_times(transitions[:2]) == (10.0, None)
