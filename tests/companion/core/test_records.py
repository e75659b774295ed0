from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from companion.core.records import DeckObservation, DeckPrediction, RecordError, UavState, VelocitySetpoint


def _obs(**overrides: object) -> DeckObservation:
    kwargs: dict[str, object] = {
        "t_s": 1.0,
        "pos_ned_m": (0.0, 0.0, 0.5),
        "roll_rad": 0.1,
        "pitch_rad": -0.05,
        "yaw_rad": 0.0,
        "tilt_noise_rad": 0.01,
        "pos_noise_m": 0.02,
    }
    kwargs.update(overrides)
    return DeckObservation(**kwargs)  # type: ignore[arg-type]


def test_records_are_immutable() -> None:
    obs = _obs()
    with pytest.raises(dataclasses.FrozenInstanceError):
        obs.roll_rad = 0.0  # type: ignore[misc]
    sp = VelocitySetpoint(t_s=0.0, vel_ned_m_s=(1.0, 0.0, 0.0), yaw_rate_rad_s=0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sp.yaw_rate_rad_s = 1.0  # type: ignore[misc]
    state = UavState(
        t_s=0.0,
        pos_ned_m=(0.0, 0.0, -3.0),
        vel_ned_m_s=(0.0, 0.0, 0.0),
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=0.0,
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.t_s = 1.0  # type: ignore[misc]


def test_replace_builds_a_new_record() -> None:
    obs = _obs()
    later = dataclasses.replace(obs, t_s=2.0)
    assert later.t_s == 2.0
    assert obs.t_s == 1.0


@pytest.mark.parametrize(
    "overrides",
    [{"roll_rad": math.nan}, {"t_s": math.inf}, {"pos_ned_m": (0.0, math.nan, 0.0)}],
)
def test_observation_refuses_non_finite(overrides: dict[str, object]) -> None:
    with pytest.raises(RecordError, match="must be finite"):
        _obs(**overrides)


def test_observation_refuses_negative_noise() -> None:
    with pytest.raises(RecordError, match="noise figures must be >= 0"):
        _obs(tilt_noise_rad=-0.1)


def test_setpoint_refuses_nan_and_hold_is_zero() -> None:
    with pytest.raises(RecordError):
        VelocitySetpoint(t_s=0.0, vel_ned_m_s=(math.nan, 0.0, 0.0), yaw_rate_rad_s=0.0)
    hold = VelocitySetpoint.hold_at(3.0)
    assert hold.hold
    assert hold.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert hold.yaw_rate_rad_s == 0.0


def test_prediction_arrays_are_read_only_copies() -> None:
    roll = np.array([0.0, 0.1, 0.2])
    pred = DeckPrediction(t0_s=1.0, dt_s=0.5, roll_rad=roll, pitch_rad=np.zeros(3), z_ned_m=np.zeros(3))
    roll[0] = 9.0
    assert pred.roll_rad[0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        pred.roll_rad[0] = 1.0
    assert pred.n == 3
    assert pred.t_end_s == 2.0
    r, _, _ = pred.sample(np.array([1.25, 5.0]))
    np.testing.assert_allclose(r, [0.05, 0.2])


@pytest.mark.parametrize(
    ("roll", "pitch", "dt", "match"),
    [
        (np.array([]), np.array([]), 0.1, "non-empty"),
        (np.array([0.0, np.nan]), np.zeros(2), 0.1, "non-finite"),
        (np.zeros(2), np.zeros(3), 0.1, "differ in length"),
        (np.zeros(2), np.zeros(2), 0.0, "dt_s > 0"),
    ],
)
def test_prediction_refuses_malformed(roll: np.ndarray, pitch: np.ndarray, dt: float, match: str) -> None:
    with pytest.raises(RecordError, match=match):
        DeckPrediction(t0_s=0.0, dt_s=dt, roll_rad=roll, pitch_rad=pitch, z_ned_m=np.zeros(roll.size))


_UAV = UavState(
    t_s=1.0,
    pos_ned_m=(0.0, 0.0, -3.0),
    vel_ned_m_s=(0.0, 0.0, 0.0),
    roll_rad=0.0,
    pitch_rad=0.0,
    yaw_rad=0.0,
    yaw_rate_rad_s=0.0,
    acc_ned_m_s2=(0.0, 0.0, 0.0),
)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(UavState)])
def test_uav_state_names_any_non_finite_field(name: str, bad: float) -> None:
    value = getattr(_UAV, name)
    changes: dict[str, Any] = {name: (value[0], bad, value[2]) if isinstance(value, tuple) else bad}
    with pytest.raises(RecordError, match=f"UavState.{name} must be finite"):
        dataclasses.replace(_UAV, **changes)


def test_huge_finite_values_are_accepted_even_when_their_sum_overflows() -> None:
    # the finiteness check sums the fields first; an overflowing sum of finite values is not a NaN
    state = dataclasses.replace(_UAV, pos_ned_m=(1e308, 1e308, 0.0), vel_ned_m_s=(-1e308, -1e308, 0.0))
    assert state.pos_ned_m[0] == 1e308
    obs = _obs(pos_ned_m=(1e308, 1e308, 1e308), t_s=1e308)
    assert obs.t_s == 1e308
    sp = VelocitySetpoint(t_s=1e308, vel_ned_m_s=(1e308, 1e308, 1e308), yaw_rate_rad_s=1e308)
    assert sp.yaw_rate_rad_s == 1e308
