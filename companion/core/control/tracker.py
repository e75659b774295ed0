"""The tracker every landing method shares: the lifted model and J1 per axis, set up once per
configuration, and one step's plumbing around a plan.

MPC-NE (:mod:`companion.core.control.mpc`) and the baselines
(:mod:`companion.core.control.baselines`) differ only in what they do with the z axis; both read the
deck over the horizon (:func:`horizon_data`), check their inputs (:func:`validate_inputs`), start from
the plan-anchored state and the shifted previous plan (:func:`start_states`, :func:`shifted_plan`),
build the J1 references (:func:`references`), solve the convex axes (:func:`convex_plan`) and turn a
plan into the set point (:func:`output_from_plan`) from here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import nlopt
import numpy as np
import numpy.typing as npt

from companion.config.sections.control import ControlConfig
from companion.core.control.anchor import PLAN_FRESH_S
from companion.core.control.model import LiftedAxis, lift_axis
from companion.core.control.objective import AxisProblem, axis_problem
from companion.core.control.records import (
    AxisWeights,
    ControllerState,
    ControlOutput,
    ControlReference,
    ControlStatus,
    HoldReason,
    PredictedTrajectory,
)
from companion.core.frames import wrap_angle_rad
from companion.core.records import DeckPrediction, UavState, VelocitySetpoint

__all__ = [
    "HEADING",
    "HorizonData",
    "MpcSetup",
    "X",
    "Y",
    "Z",
    "build_setup",
    "convex_plan",
    "hold_output",
    "horizon_data",
    "initial_states",
    "output_from_plan",
    "plan_reusable",
    "references",
    "reused_plan_output",
    "shifted_plan",
    "start_states",
    "validate_inputs",
]

FloatArray = npt.NDArray[np.float64]

X, Y, Z, HEADING = 0, 1, 2, 3


@dataclass(frozen=True, kw_only=True, eq=False)
class MpcSetup:
    """Everything precomputed from the configuration (built once; immutable)."""

    cfg: ControlConfig
    lifted: LiftedAxis  # x, y and heading (the paper's model)
    lifted_z: LiftedAxis  # z: the same, or with the autopilot's lag (control.z_autopilot_lag_s)
    xy: AxisProblem
    z: AxisProblem
    heading: AxisProblem
    nlopt_algorithm: int  # an nlopt algorithm constant, or -1 for the built-in damped Newton

    @property
    def horizon_steps(self) -> int:
        return self.lifted.horizon_steps

    @property
    def control_steps(self) -> int:
        return self.lifted.control_steps

    @property
    def lead_steps(self) -> int:
        """Model steps between now and the state whose velocity becomes the setpoint (1..M_p)."""
        return min(max(round(self.cfg.setpoint_lead_s / self.cfg.dt_pred_s), 1), self.horizon_steps)

    @property
    def lead_steps_z(self) -> int:
        """The step whose (commanded) vertical velocity becomes the setpoint: with the lag modelled,
        the middle of the control period the setpoint is held for (the model's command is what the
        autopilot should be told now); without, :attr:`lead_steps`."""
        if self.lifted_z.lag_s == 0.0:
            return self.lead_steps
        half_period = 0.5 / (self.cfg.rate_hz * self.cfg.dt_pred_s)
        return min(max(round(half_period), 1), self.horizon_steps)

    def problems(self) -> tuple[AxisProblem, AxisProblem, AxisProblem, AxisProblem]:
        return (self.xy, self.xy, self.z, self.heading)


def build_setup(cfg: ControlConfig) -> MpcSetup:
    """Lift the model and factor the quadratic parts for ``cfg`` (do once per configuration)."""
    lifted = lift_axis(cfg.dt_pred_s, cfg.horizon_steps, cfg.control_steps)
    lifted_z = (
        lift_axis(cfg.dt_pred_s, cfg.horizon_steps, cfg.control_steps, lag_s=cfg.z_autopilot_lag_s)
        if cfg.z_autopilot_lag_s > 0.0
        else lifted
    )
    xy = AxisWeights(
        w_pos=cfg.w_pos_xy,
        w_vel=cfg.w_vel_xy,
        w_acc=cfg.w_acc_xy,
        w_dinput=cfg.w_djerk_xy,
        v_max=cfg.v_max_xy_m_s,
        a_max=cfg.a_max_xy_m_s2,
        w_soft=cfg.w_soft_limit,
        u_max=cfg.jerk_max_xy_m_s3,
    )
    z = AxisWeights(
        w_pos=cfg.w_pos_z,
        w_vel=cfg.w_vel_z,
        w_acc=cfg.w_acc_z,
        w_dinput=cfg.w_djerk_z,
        v_max=cfg.v_max_z_m_s,
        a_max=cfg.a_max_z_m_s2,
        w_soft=cfg.w_soft_limit,
        u_max=cfg.jerk_max_z_m_s3,
    )
    heading = AxisWeights(
        w_pos=cfg.w_pos_heading,
        w_vel=cfg.w_vel_heading,
        w_acc=cfg.w_acc_heading,
        w_dinput=cfg.w_djerk_heading,
        v_max=cfg.heading_rate_max_rad_s,
        a_max=cfg.heading_acc_max_rad_s2,
        w_soft=cfg.w_soft_limit,
        u_max=cfg.jerk_max_heading_rad_s3,
    )
    return MpcSetup(
        cfg=cfg,
        lifted=lifted,
        lifted_z=lifted_z,
        xy=axis_problem(lifted, xy),
        z=axis_problem(lifted_z, z),
        heading=axis_problem(lifted, heading),
        nlopt_algorithm=-1 if cfg.z_algorithm == "newton" else int(getattr(nlopt, cfg.z_algorithm)),
    )


@dataclass(frozen=True, kw_only=True, eq=False)
class HorizonData:
    """The deck over the horizon, sampled at t_s + m·Δt_pred, m = 1..M_p; arrays (M_p,)."""

    t_s: FloatArray
    deck_z_ned_m: FloatArray
    deck_vz_ned_m_s: FloatArray
    tilt_sq_rad2: FloatArray


def horizon_data(setup: MpcSetup, prediction: DeckPrediction, t_s: float) -> HorizonData:
    """Sample the prediction on the model grid (eq. 12's b4, b5 and the heave)."""
    dt = setup.cfg.dt_pred_s
    times = t_s + dt * np.arange(1, setup.horizon_steps + 1, dtype=np.float64)
    roll, pitch, deck_z = prediction.sample(times)
    deck_vz = np.zeros_like(deck_z)
    if deck_z.size > 1:  # np.gradient's formulas: central inside, one-sided at the ends
        deck_vz[1:-1] = (deck_z[2:] - deck_z[:-2]) / (2.0 * dt)
        deck_vz[0] = (deck_z[1] - deck_z[0]) / dt
        deck_vz[-1] = (deck_z[-1] - deck_z[-2]) / dt
    tilt_sq = roll * roll + pitch * pitch
    k = setup.cfg.j2_sigma_weight
    std = prediction.std_at(times) if k > 0.0 else None
    if std is not None:
        tilt_sq = tilt_sq + k * (std[0] * std[0] + std[1] * std[1])
    return HorizonData(t_s=times, deck_z_ned_m=deck_z, deck_vz_ned_m_s=deck_vz, tilt_sq_rad2=tilt_sq)


def validate_inputs(
    setup: MpcSetup,
    uav: UavState,
    ref: ControlReference,
    prediction: DeckPrediction | None,
    t_s: float,
) -> HoldReason:
    """HoldReason.NONE when the step can run; otherwise why it must hold."""
    values = (
        uav.t_s,
        *uav.pos_ned_m,
        *uav.vel_ned_m_s,
        *uav.acc_ned_m_s2,
        uav.yaw_rad,
        uav.yaw_rate_rad_s,
        t_s,
    )
    if not all(math.isfinite(v) for v in values):
        return HoldReason.NON_FINITE_STATE
    if not ref.is_finite():
        return HoldReason.NON_FINITE_REFERENCE
    if prediction is None or prediction.n == 0:
        return HoldReason.NO_PREDICTION
    if t_s - prediction.t0_s > setup.cfg.max_prediction_age_s or prediction.t_end_s < t_s:
        return HoldReason.STALE_PREDICTION
    return HoldReason.NONE


def hold_output(state: ControllerState, t_s: float, reason: HoldReason) -> ControlOutput:
    """The safe fallback output; the warm start is dropped (it no longer matches the drone)."""
    t = t_s if math.isfinite(t_s) else 0.0
    return ControlOutput(
        setpoint=VelocitySetpoint.hold_at(t),
        status=ControlStatus.HOLD,
        reason=reason,
        trajectory=None,
        cost=0.0,
        j2_cost=0.0,
        state=replace(state, plan=None, plan_t_s=None, z_command=None),
    )


def initial_states(uav: UavState, ref: ControlReference) -> FloatArray:
    """Per-axis initial states (4, 3): x, y, z [p, v, a] and heading [ψ, ψ̇, 0], with ψ unwrapped
    to lie within π of the reference heading."""
    psi = ref.yaw_rad + wrap_angle_rad(uav.yaw_rad - ref.yaw_rad)
    return np.array(
        [
            [uav.pos_ned_m[0], uav.vel_ned_m_s[0], uav.acc_ned_m_s2[0]],
            [uav.pos_ned_m[1], uav.vel_ned_m_s[1], uav.acc_ned_m_s2[1]],
            [uav.pos_ned_m[2], uav.vel_ned_m_s[2], uav.acc_ned_m_s2[2]],
            [psi, uav.yaw_rate_rad_s, 0.0],
        ]
    )


def start_states(
    setup: MpcSetup, state: ControllerState, uav: UavState, ref: ControlReference, t_s: float
) -> list[FloatArray]:
    """The four axes' initial states (:func:`initial_states`); with the autopilot lag modelled in z
    (``control.z_autopilot_lag_s`` > 0) z's is ``[p, w, v_c, a_c]``: the height and vertical velocity
    of ``uav`` (the plan-anchored state of :mod:`companion.core.control.anchor`, so w is the previous
    plan's predicted vehicle velocity) and the command the previous plan gives for ``t_s``
    (``state.z_command``); without a fresh previous plan the command is taken equal to the vehicle's
    velocity and acceleration."""
    rows = list(initial_states(uav, ref))
    if setup.lifted_z.lag_s == 0.0:
        return rows
    p, w, a = rows[Z]
    v_c, a_c = w, a
    if state.z_command is not None and state.plan_t_s is not None:
        k = round((t_s - state.plan_t_s) / setup.cfg.dt_pred_s)
        if 1 <= k <= min(state.z_command.shape[1], round(PLAN_FRESH_S / setup.cfg.dt_pred_s)):
            v_c, a_c = float(state.z_command[0, k - 1]), float(state.z_command[1, k - 1])
    rows[Z] = np.array([p, w, v_c, a_c])
    return rows


def shifted_plan(setup: MpcSetup, state: ControllerState, t_s: float) -> tuple[FloatArray, FloatArray]:
    """The warm start: the previous plan advanced to ``t_s`` (4, M_c), and the input in force now (4,).

    The plan is shifted by the elapsed model steps and padded with its last input (which eq. 16 holds
    beyond M_c anyway). Without a previous plan both are zero.
    """
    n_c = setup.control_steps
    if state.plan is None or state.plan_t_s is None:
        return np.zeros((4, n_c)), np.zeros(4)
    k = round((t_s - state.plan_t_s) / setup.cfg.dt_pred_s)
    k = min(max(k, 0), n_c)
    plan = state.plan
    shifted = np.concatenate([plan[:, k:], np.repeat(plan[:, -1:], k, axis=1)], axis=1)
    u_now = plan[:, max(k - 1, 0)] if k > 0 else plan[:, 0]
    return shifted, np.asarray(u_now, dtype=np.float64)


def references(
    setup: MpcSetup, ref: ControlReference, hz: HorizonData, landing: bool, psi_ref: float
) -> FloatArray:
    """Stacked (4, 3 M_p) references: pad x/y at rest, the deck (or the hover height) in z, heading."""
    n_p = setup.horizon_steps
    out = np.zeros((4, 3 * n_p))
    out[X, :n_p] = ref.pad_pos_ned_m[0]
    out[Y, :n_p] = ref.pad_pos_ned_m[1]
    offset = setup.cfg.landing_sink_m if landing else -ref.height_above_deck_m
    out[Z, :n_p] = hz.deck_z_ned_m + offset
    out[Z, n_p : 2 * n_p] = hz.deck_vz_ned_m_s
    out[HEADING, :n_p] = psi_ref
    return out


def output_from_plan(
    setup: MpcSetup,
    state: ControllerState,
    s0: Sequence[FloatArray],
    plan: FloatArray,
    hz: HorizonData,
    t_s: float,
    cost: float,
    j2_cost: float,
    n_evals: int,
    *,
    far: bool = False,
    **state_changes: float | None,
) -> ControlOutput:
    """Turn an optimal plan (4, M_c) into the setpoint (eq. 13: the predicted state
    ``setpoint_lead_steps`` ahead; its velocities and heading rate) and the predicted trajectory.
    ``replan_due_s`` is set ``control.far_replan_s`` after ``t_s`` when ``far`` (a step where
    :func:`reused_plan_output` may stand in for the next solves), else cleared."""
    rolled = _rollout(setup, s0, plan)
    if rolled is None:
        return hold_output(state, t_s, HoldReason.SOLVER_FAILURE)
    ys, command_z = rolled
    replan_far_s = setup.cfg.far_replan_s
    new_state = replace(
        state,
        plan=plan,
        plan_t_s=t_s,
        z_command=command_z,
        replan_due_s=t_s + replan_far_s if far and replan_far_s > 0.0 else None,
        **state_changes,  # type: ignore[arg-type]
    )
    return _output(setup, ys, command_z, hz, t_s, cost, j2_cost, new_state, n_evals)


def plan_reusable(state: ControllerState, t_s: float) -> bool:
    """Whether a far step (``control.far_replan_s``) made the last plan less than ``far_replan_s``
    before ``t_s``, so a step at ``t_s`` without J2 rolls it out instead of solving
    (:func:`reused_plan_output`)."""
    due = state.replan_due_s
    return due is not None and state.plan is not None and state.plan_t_s is not None and t_s < due - 1e-9


def reused_plan_output(
    setup: MpcSetup, state: ControllerState, s0: Sequence[FloatArray], hz: HorizonData, t_s: float
) -> ControlOutput | None:
    """``control.far_replan_s``: the set point and trajectory of the last plan, shifted to ``t_s``
    (:func:`shifted_plan`) and rolled out from ``s0``, when a far step made it less than
    ``far_replan_s`` ago (the state is kept, so the next solve is due on time); else None (solve)."""
    if not plan_reusable(state, t_s):
        return None
    shifted, _ = shifted_plan(setup, state, t_s)
    rolled = _rollout(setup, s0, shifted)
    if rolled is None:
        return None
    ys, command_z = rolled
    return _output(setup, ys, command_z, hz, t_s, 0.0, 0.0, state, 0)


def _rollout(
    setup: MpcSetup, s0: Sequence[FloatArray], plan: FloatArray
) -> tuple[FloatArray, FloatArray | None] | None:
    """The four axes' predicted outputs (4, 3 M_p) under ``plan`` from ``s0`` and, with the lag
    modelled in z, z's commanded (v_c, a_c) at steps 1..M_p (2, M_p); None if anything is not finite."""
    lifted, lifted_z = setup.lifted, setup.lifted_z
    n_p = setup.horizon_steps
    command_z: FloatArray | None = None
    if lifted_z is lifted:  # the paper's model on every axis: one product for all four rollouts
        ys = np.asarray(s0) @ lifted.psi.T + plan @ lifted.g.T  # (4, 3 M_p)
    else:
        ys = np.stack(
            [lifted_z.rollout(s0[a], plan[a]) if a == Z else lifted.rollout(s0[a], plan[a]) for a in range(4)]
        )
        command_z = lifted_z.command(s0[Z], plan[Z]).reshape(2, n_p)
    finite_cmd = command_z is None or bool(np.all(np.isfinite(command_z)))
    if not (np.all(np.isfinite(ys)) and np.all(np.isfinite(plan)) and finite_cmd):
        return None
    return ys, command_z


def _output(
    setup: MpcSetup,
    ys: FloatArray,
    command_z: FloatArray | None,
    hz: HorizonData,
    t_s: float,
    cost: float,
    j2_cost: float,
    new_state: ControllerState,
    n_evals: int,
) -> ControlOutput:
    n_p = setup.horizon_steps
    v = ys[:, n_p + setup.lead_steps - 1]
    vz = float(v[Z]) if command_z is None else float(command_z[0, setup.lead_steps_z - 1])
    setpoint = VelocitySetpoint(
        t_s=t_s, vel_ned_m_s=(float(v[X]), float(v[Y]), vz), yaw_rate_rad_s=float(v[HEADING])
    )
    traj = PredictedTrajectory(
        t_s=hz.t_s,
        pos_ned_m=ys[:3, :n_p].T.copy(),
        yaw_rad=ys[HEADING, :n_p].copy(),
        deck_tilt_sq_rad2=hz.tilt_sq_rad2,
    )
    return ControlOutput(
        setpoint=setpoint,
        status=ControlStatus.OK,
        reason=HoldReason.NONE,
        trajectory=traj,
        cost=cost,
        j2_cost=j2_cost,
        state=new_state,
        n_evals=n_evals,
    )


def convex_plan(
    setup: MpcSetup,
    s0: Sequence[FloatArray],
    refs: FloatArray,
    u_now: FloatArray,
    axes: tuple[int, ...] = (X, Y, Z, HEADING),
) -> tuple[FloatArray, float]:
    """Solve the convex (J1-only) problem of each axis in ``axes``; returns the plan (4, M_c), with
    zeros for the other axes, and the summed J1.

    Axes sharing a problem (x and y) are solved together in closed form
    (:meth:`AxisProblem.closed_form_many`); only an axis whose closed form meets a soft limit or an
    input bound goes on to the active-set iteration of :meth:`AxisProblem.solve_convex`.
    """
    plan = np.zeros((4, setup.control_steps))
    cost = 0.0
    problems = setup.problems()
    groups: dict[int, list[int]] = {}
    for axis in axes:
        groups.setdefault(id(problems[axis]), []).append(axis)
    for group in groups.values():
        problem = problems[group[0]]
        u, costs, final = problem.closed_form_many(
            np.stack([s0[a] for a in group]), refs[group], u_now[group]
        )
        for j, axis in enumerate(group):
            if final[j]:
                plan[axis] = u[j]
                cost += float(costs[j])
            else:
                plan[axis] = problem.solve_convex(s0[axis], refs[axis], float(u_now[axis]))
                cost += problem.cost_grad(plan[axis], s0[axis], refs[axis], float(u_now[axis]))[0]
    return plan, cost
