"""Records of the control package: reference in, step output and controller state out."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.frames import Vec3
from companion.core.records import VelocitySetpoint

__all__ = [
    "ControlOutput",
    "ControlReference",
    "ControlStatus",
    "ControllerState",
    "HoldReason",
    "PredictedTrajectory",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True, slots=True)
class ControlReference:
    """Where to go: the pad in the world frame (NED) and the desired heading.

    ``pad_pos_ned_m``: the pad's north/east are the horizontal target; its down coordinate is used
    only when no deck heave is predicted. ``height_above_deck_m``: the hover height while landing is
    off (J2 disabled); when landing is on the vertical target is the predicted deck itself.
    """

    pad_pos_ned_m: Vec3
    yaw_rad: float
    height_above_deck_m: float = 3.0

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in (*self.pad_pos_ned_m, self.yaw_rad, self.height_above_deck_m))


class ControlStatus(enum.Enum):
    OK = "ok"
    HOLD = "hold"


class HoldReason(enum.Enum):
    """Why a step returned the hold setpoint (the mission sees it)."""

    NONE = "none"
    NON_FINITE_STATE = "non-finite UAV state"
    NON_FINITE_REFERENCE = "non-finite reference"
    NO_PREDICTION = "no deck prediction"
    STALE_PREDICTION = "stale deck prediction"
    SOLVER_FAILURE = "solver produced a non-finite plan"


@dataclass(frozen=True, kw_only=True, eq=False)
class PredictedTrajectory:
    """The optimal plan over the horizon: times (M_p,) s, NED positions (M_p, 3) m, heading (M_p,) rad,
    and the predicted deck tilt² (M_p,) rad² the plan was made against."""

    t_s: FloatArray
    pos_ned_m: FloatArray
    yaw_rad: FloatArray
    deck_tilt_sq_rad2: FloatArray


@dataclass(frozen=True, kw_only=True, eq=False)
class ControllerState:
    """What a method carries from one step to the next (all fields immutable by convention).

    ``plan``: (4, M_c) the previous optimal jerks (x, y, z, heading) or None before the first step;
    ``plan_t_s``: when it was made. ``land_at_s``: standard MPC's random descent time, fixed once
    landing is enabled; ``touchdown_at_s``: the planners' committed touchdown time; ``j2_since_s``:
    when MPC-NE's J2 was last switched on (for the patience allowance), None while it is off;
    ``z_command``: (2, M_p) the commanded vertical velocity and acceleration of ``plan`` at
    ``plan_t_s`` + m·Δt_pred, m = 1..M_p, when the z model carries the autopilot's lag (else None).
    """

    plan: FloatArray | None = None
    plan_t_s: float | None = None
    land_at_s: float | None = None
    touchdown_at_s: float | None = None
    j2_since_s: float | None = None
    z_command: FloatArray | None = None
    seed: int = 0


@dataclass(frozen=True, kw_only=True, eq=False)
class ControlOutput:
    """The result of one controller step.

    ``setpoint`` is finite always; on HOLD it is ``VelocitySetpoint.hold_at(t)`` and ``reason`` says
    why. ``cost``: the optimal J (J1 + J2), ``j2_cost``: its landing part; ``n_evals``: objective
    evaluations spent by the non-linear z solve (0 when the z problem was convex).
    """

    setpoint: VelocitySetpoint
    status: ControlStatus
    reason: HoldReason
    trajectory: PredictedTrajectory | None
    cost: float
    j2_cost: float
    state: ControllerState
    n_evals: int = 0
