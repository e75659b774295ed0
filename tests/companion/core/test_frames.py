from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from companion.core.frames import enu_from_ned, ned_from_enu, rotation_ned_from_body, wrap_angle_rad

angles = st.floats(min_value=-math.pi, max_value=math.pi)


def test_enu_ned_swap_and_flip() -> None:
    assert ned_from_enu((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)
    assert enu_from_ned(ned_from_enu((1.0, 2.0, 3.0))) == (1.0, 2.0, 3.0)


@given(angles, angles, angles)
def test_rotation_is_orthonormal(roll: float, pitch: float, yaw: float) -> None:
    R = rotation_ned_from_body(roll, pitch, yaw)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) > 0.999


def test_yaw_90_takes_body_forward_to_east() -> None:
    R = rotation_ned_from_body(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)


def test_positive_pitch_lifts_the_nose() -> None:
    R = rotation_ned_from_body(0.0, 0.3, 0.0)
    assert (R @ [1.0, 0.0, 0.0])[2] < 0.0  # forward axis points up (negative down)


@given(st.floats(min_value=-100.0, max_value=100.0))
def test_wrap_angle_range(angle: float) -> None:
    wrapped = wrap_angle_rad(angle)
    assert -math.pi <= wrapped < math.pi
    assert math.isclose(math.sin(wrapped), math.sin(angle), abs_tol=1e-9)
