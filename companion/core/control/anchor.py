"""Where each MPC iteration starts from: the measured pose with the previous plan's derivatives.

Starting every iteration from the measured velocity would make the velocity setpoint follow whatever
the wind or the autopilot's lag does to the drone (the MPC's next state inherits the measured drift,
the autopilot's velocity loop then sees no error): a positive feedback the SITL shows as the drone
being blown off the pad, and the numerical benchmark's lag plant as a slow, sagging descent.
Anchoring the derivatives to the plan (a reference model, as in MRS-style trackers) keeps the
position feedback and leaves disturbance rejection to the autopilot's velocity loop.

The app, the lockstep episode (through :mod:`companion.core.pipeline`) and the numerical landing
benchmark all call :func:`plan_anchored_state`, so they fly the controller the same way.
"""

from __future__ import annotations

from dataclasses import replace

from companion.core.control.records import PredictedTrajectory
from companion.core.records import UavState

__all__ = ["PLAN_FRESH_S", "plan_anchored_state"]

PLAN_FRESH_S = 0.25  # a plan older than this no longer describes the drone: use the measured state


def plan_anchored_state(uav: UavState, plan: PredictedTrajectory | None, t_s: float, dt_s: float) -> UavState:
    """The state the MPC starts from at ``t_s``: the measured position and heading of ``uav``, with
    the velocity, acceleration and heading rate of the previous ``plan`` at ``t_s`` (central
    differences of its positions on the ``dt_s`` grid).

    Before the first plan, or when the last one is older than :data:`PLAN_FRESH_S`, the measured
    state is returned unchanged (a smooth take-over).
    """
    if plan is None or plan.t_s.size < 3:
        return uav
    k = round((t_s - float(plan.t_s[0])) / dt_s)
    if k < 1 or k > min(plan.t_s.size - 2, round(PLAN_FRESH_S / dt_s)):
        return uav
    p = plan.pos_ned_m
    vel = (p[k + 1] - p[k - 1]) / (2.0 * dt_s)
    acc = (p[k + 1] - 2.0 * p[k] + p[k - 1]) / (dt_s * dt_s)
    yaw_rate = float(plan.yaw_rad[k + 1] - plan.yaw_rad[k - 1]) / (2.0 * dt_s)
    return replace(
        uav,
        vel_ned_m_s=(float(vel[0]), float(vel[1]), float(vel[2])),
        acc_ned_m_s2=(float(acc[0]), float(acc[1]), float(acc[2])),
        yaw_rate_rad_s=yaw_rate,
    )
