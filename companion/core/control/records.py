"""Records of the control package: reference in, step output and controller state out, and the
per-axis weights and J2 data the objective modules share."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.frames import Vec3
from companion.core.records import VelocitySetpoint

__all__ = [
    "AxisWeights",
    "ControlOutput",
    "ControlReference",
    "ControlStatus",
    "ControllerState",
    "HoldReason",
    "LandingTerm",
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
    ``descent_start_z_ned_m``: the planners' altitude (NED z of the position reference) their
    committed descent starts from. ``replan_due_s``: until when ``plan`` may be rolled out again
    instead of solved afresh (``control.far_replan_s``), None when the next step must solve.
    """

    plan: FloatArray | None = None
    plan_t_s: float | None = None
    land_at_s: float | None = None
    touchdown_at_s: float | None = None
    j2_since_s: float | None = None
    z_command: FloatArray | None = None
    seed: int = 0
    descent_start_z_ned_m: float | None = None
    replan_due_s: float | None = None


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


@dataclass(frozen=True, kw_only=True)
class AxisWeights:
    """Weights and limits of one axis (units of the axis: m or rad)."""

    w_pos: float
    w_vel: float
    w_acc: float
    w_dinput: float
    v_max: float
    a_max: float
    w_soft: float
    u_max: float


@dataclass(frozen=True, kw_only=True, eq=False)
class LandingTerm:
    """Data of J2 over the horizon: deck z (NED, m) and tilt² = roll² + pitch² (rad²), shape (M_p,).

    The touchdown-speed envelope (our addition to the paper; off when ``w_envelope`` is 0) is a soft
    limit on the descent rate that shrinks with the height above the deck:

        J_env = w_envelope · Σ_m relu(v_m - vdeck_m - v_td - k·z̃_m)²,   z̃_m = deck_m - z_m   (NED, down +)

    with v_td = ``touchdown_speed_m_s``, k = ``envelope_gain_1_s`` and vdeck the predicted heave rate
    ``deck_vz_ned_m_s`` (so the limit is on the speed relative to the deck; zeros when not given).
    With ``envelope_lag_s`` = τ > 0, v_m is replaced by v_m - τ·a_m: about the velocity the vehicle
    will really have, since the autopilot's velocity loop trails a plan that is changing speed (a plan
    braking hard just before contact is still falling fast when the gear touches).
    It is linear in the states, so the term is convex; it makes the plan arrive at the deck at about
    v_td instead of diving through the barrier at the speed limit (which the SITL's contact model
    classifies as a hard landing).

    The contact-tilt term (also ours; off when ``alpha_contact`` is 0) is alpha_contact times the
    predicted tilt² where the plan's landing gear first reaches the deck (``contact_height_m`` of z̃,
    smoothed over ``contact_width_m``; :func:`companion.core.control.landing_cost.contact_cost`).
    Eq. 18's plateau charges tilt² for every step spent between h_d and the barrier, so a slow final
    descent costs more than a fast one; this term weights the moment of contact alone.
    """

    deck_z_ned_m: FloatArray
    tilt_sq_rad2: FloatArray
    alpha_l: float
    h_d_m: float
    w_envelope: float = 0.0
    touchdown_speed_m_s: float = 0.3
    envelope_gain_1_s: float = 1.5
    envelope_lag_s: float = 0.0
    deck_vz_ned_m_s: FloatArray | None = None
    alpha_contact: float = 0.0
    contact_height_m: float = 0.2
    contact_width_m: float = 0.02

    def contact_weights(self) -> tuple[FloatArray, float]:
        """(alpha_contact·d (M_p,), alpha_contact·tau_0) of the contact-tilt term, d_m = tau_(m+1) - tau_m
        and d_(M_p - 1) = -tau_(M_p - 1) with tau the tilt² per step: the coefficients of
        J_c = alpha_contact·(tau_0 + Σ_m d_m P_m) (:func:`companion.core.control.landing_cost.contact_cost`).
        """
        tau = self.tilt_sq_rad2
        d = np.empty_like(tau)
        d[:-1] = tau[1:] - tau[:-1]
        d[-1] = -tau[-1]
        return self.alpha_contact * d, self.alpha_contact * float(tau[0])

    def envelope_excess(self, y: FloatArray, z_tilde: FloatArray) -> FloatArray:
        """The envelope's argument v - lag·a - (v_td + vdeck) - k·z̃ per step (M_p,) for the stacked
        trajectory ``y`` (3 M_p,) and heights ``z_tilde`` (M_p,); the term penalises its positive part."""
        n_p = z_tilde.shape[0]
        v = y[n_p : 2 * n_p]
        v_eff = v - self.envelope_lag_s * y[2 * n_p :] if self.envelope_lag_s > 0.0 else v
        return np.asarray(
            v_eff - self.envelope_speed_m_s() - self.envelope_gain_1_s * z_tilde, dtype=np.float64
        )

    def envelope_speed_m_s(self) -> FloatArray | float:
        """The allowed descent rate at zero height: v_td plus the deck's own heave rate, (M_p,) or scalar."""
        if self.deck_vz_ned_m_s is None:
            return self.touchdown_speed_m_s
        return self.touchdown_speed_m_s + self.deck_vz_ned_m_s
