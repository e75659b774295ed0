"""MPC-NE: one controller step (paper sec. III-B..D), exploiting the separable cost.

x, y and heading are convex (closed form, :meth:`AxisProblem.solve_convex`; x and y share one
factorisation and are solved together); the z axis meets J2 and is solved with NLopt (L-BFGS, the
analytic gradient of the fused objective in whitened inputs, :mod:`companion.core.control.whitened`)
from several starts — the shifted previous plan, a "descend now" candidate (the J1-only solution)
and a "wait" candidate (J1 towards the waiting height; by default on every step, else only on a cold
start) — keeping the best, because "wait" and "descend" are separate basins of the non-convex J2.

With ``control.z_autopilot_lag_s`` > 0 (off by default) the z axis is planned on the lagged model of
:mod:`companion.core.control.model`: its costs fall on the vehicle's predicted height and speed, its
setpoint is the commanded velocity (no ``setpoint_lead_s``), and the command carries from step to step
in ``ControllerState.z_command``.

The step is pure: the caller passes the time and measures the compute time. Cost on this 2-core
machine (``zerotilt bench mpc``, idle): ~1.7 ms per step at the median, ~2.5-3.5 ms at p99
(three z starts, ~50 and ~85 objective evaluations of ~18 µs plus ~4 µs of NLopt's own).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import nlopt
import numpy as np
import numpy.typing as npt
import scipy.linalg

from companion.config.sections.control import ControlConfig
from companion.core.control.anchor import PLAN_FRESH_S
from companion.core.control.model import LiftedAxis, lift_axis
from companion.core.control.objective import AxisProblem, AxisWeights, LandingTerm, axis_problem
from companion.core.control.records import (
    ControllerState,
    ControlOutput,
    ControlReference,
    ControlStatus,
    HoldReason,
    PredictedTrajectory,
)
from companion.core.control.whitened import WhitenedObjective, whitened_objective
from companion.core.frames import wrap_angle_rad
from companion.core.records import DeckPrediction, UavState, VelocitySetpoint

# What NLopt raises when it stops early (round-off, a failed line search, a bad step): the best
# point evaluated so far is kept either way. NLopt 2.11 raises its own ``nlopt.exception`` subclasses
# (``nlopt.runtime_error`` is not a RuntimeError); earlier versions Python's RuntimeError/ValueError.
NLOPT_FAILURES: tuple[type[BaseException], ...] = (
    nlopt.RoundoffLimited,
    nlopt.ForcedStop,
    RuntimeError,
    ValueError,
    *((nlopt.exception,) if hasattr(nlopt, "exception") else ()),
)

__all__ = [
    "HEADING",
    "NLOPT_FAILURES",
    "HorizonData",
    "MpcSetup",
    "X",
    "Y",
    "Z",
    "ZSolveResult",
    "build_setup",
    "convex_plan",
    "hold_output",
    "horizon_data",
    "initial_states",
    "mpc_ne_step",
    "newton_minimise",
    "output_from_plan",
    "references",
    "shifted_plan",
    "solve_z",
    "start_states",
    "validate_inputs",
]

FloatArray = npt.NDArray[np.float64]

X, Y, Z, HEADING = 0, 1, 2, 3
_WAIT_MARGIN_M = 0.3  # the cold-start "wait" candidate aims this far above h_d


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


# -------------------------------------------------------------------------------------------------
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
    return HorizonData(
        t_s=times, deck_z_ned_m=deck_z, deck_vz_ned_m_s=deck_vz, tilt_sq_rad2=roll * roll + pitch * pitch
    )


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


# -------------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True, eq=False)
class ZSolveResult:
    """The z plan U (M_c,), its J (J1 + J2 + envelope), the evaluations spent, the winning start and
    the part of J that J2 and the envelope contribute."""

    u: FloatArray
    cost: float
    n_evals: int
    start: str
    landing_cost: float = 0.0


def _nlopt_minimise(
    setup: MpcSetup, objective: WhitenedObjective, w_start: FloatArray, max_evals: int
) -> tuple[FloatArray, float, int]:
    """Run NLopt on J1_z + J2 from ``w_start`` in whitened coordinates; returns (w, J, evaluations).

    The solve runs in whitened coordinates ``w = R U`` (R the Cholesky factor of J1's Hessian), in
    which the quadratic part is isotropic: L-BFGS then needs a few tens of evaluations instead of
    hundreds (J1's Hessian in U has a condition number ~1e3). The bounds are a penalty inside the
    solve (a box on U is not a box on w); the caller clips the answer to them. Returns the best point
    evaluated (NLopt may stop on round-off with a usable point).
    """
    evaluate = objective.fun
    best_w = [w_start]
    best_cost = [math.inf]

    def fun(w: FloatArray, grad: FloatArray) -> float:
        cost, g = evaluate(w)
        if grad.size > 0:
            grad[:] = g
        if cost < best_cost[0]:
            best_w[0] = w.copy()
            best_cost[0] = cost
        return cost

    opt = nlopt.opt(setup.nlopt_algorithm, w_start.size)
    opt.set_min_objective(fun)
    opt.set_ftol_rel(setup.cfg.z_ftol_rel)
    opt.set_maxeval(max_evals)
    if setup.cfg.z_vector_storage > 0:
        opt.set_vector_storage(setup.cfg.z_vector_storage)
    with contextlib.suppress(*NLOPT_FAILURES):
        opt.optimize(w_start)
    return best_w[0], best_cost[0], int(opt.get_numevals())


def newton_minimise(
    setup: MpcSetup, u_start: FloatArray, s0: FloatArray, ref: FloatArray, u0: float, landing: LandingTerm
) -> tuple[FloatArray, float, int]:
    """Damped Newton on J1_z + J2 from ``u_start``; returns (U, J, evaluations).

    The Hessian is exact for J1 and drops J2's negative curvature (:meth:`AxisProblem.hessian`), so
    each step is a descent direction; a backtracking (Armijo) line search keeps J decreasing. Stops
    when an iteration lowers J by less than ``z_ftol_rel``·|J| or after ``z_max_evals`` evaluations.
    """
    problem = setup.z
    cfg = setup.cfg
    u_max = problem.weights.u_max
    u = np.clip(u_start, -u_max, u_max)
    cost, grad, y = problem.cost_grad(u, s0, ref, u0, landing)
    evals = 1
    while evals < cfg.z_max_evals:
        hess = problem.hessian(u, y, landing)
        try:
            step = -scipy.linalg.cho_solve(scipy.linalg.cho_factor(hess), grad)
        except np.linalg.LinAlgError:
            step = -grad / max(float(np.max(np.diag(hess))), 1e-12)
        slope = float(grad @ step)
        if slope >= 0.0:
            break
        t = 1.0
        accepted = False
        while evals < cfg.z_max_evals:
            u_new = u + t * step
            cost_new, grad_new, y_new = problem.cost_grad(u_new, s0, ref, u0, landing)
            evals += 1
            if cost_new <= cost + 1e-4 * t * slope:
                accepted = True
                break
            t *= 0.5
            if t < 1e-6:
                break
        if not accepted:
            break
        decrease = cost - cost_new
        u, cost, grad, y = u_new, cost_new, grad_new, y_new
        if decrease <= cfg.z_ftol_rel * max(abs(cost), 1e-12):
            break
    u_out = np.clip(u, -u_max, u_max)
    if not np.array_equal(u_out, u):
        cost = problem.cost_grad(u_out, s0, ref, u0, landing)[0]
    return np.asarray(u_out, dtype=np.float64), cost, evals


def solve_z(
    setup: MpcSetup,
    s0: FloatArray,
    ref: FloatArray,
    u0: float,
    landing: LandingTerm,
    warm: FloatArray | None,
) -> ZSolveResult:
    """Minimise J1_z + J2 (eq. 16-18) from several starts and keep the best.

    Starts: the warm start (shifted previous plan) when there is one; the "descend now" candidate
    (the closed-form minimiser of J1 alone, towards the deck); the "wait" candidate (J1 alone towards
    h_d + 0.3 m above the deck) on a cold start, and on every step when ``z_wait_start_always``
    (the default). The candidates ask for jerks far beyond the bound, so their J starts ~1e4 times
    the optimum's; scaled into the bound they converge faster (fewer evaluations, lower J on single
    problems), but in closed loop the unscaled "descend now" start finds the descent more often
    (numerical harsh landings, h_d 0.6 m: 97.5 % within 10 deg against 90 %), so they are kept as they
    are. The first start gets ``z_max_evals`` evaluations, each further one
    ``z_extra_start_max_evals``: the warm start carries the previous steps' optimisation on, the
    others only probe the other basin (one that wins is refined as the next step's warm start).
    NLopt runs in whitened coordinates on the fused objective
    (:mod:`companion.core.control.whitened`); the answer is clipped to the input bounds.
    """
    problem, cfg = setup.z, setup.cfg
    u_max = problem.weights.u_max
    objective = whitened_objective(problem, s0, ref, u0, landing)
    starts: list[tuple[str, FloatArray]] = []
    if warm is not None:
        starts.append(("warm", objective.w_from_u(warm)))
    starts.append(("descend", -objective.beta))
    if warm is None or setup.cfg.z_wait_start_always:
        n_p = setup.horizon_steps
        wait_ref = ref.copy()
        wait_ref[:n_p] = landing.deck_z_ned_m - (landing.h_d_m + _WAIT_MARGIN_M)
        starts.append(("wait", objective.w_from_u(problem.solve_unconstrained(s0, wait_ref, u0))))
    best = ZSolveResult(
        u=np.clip(objective.u_from_w(starts[0][1]), -u_max, u_max),
        cost=math.inf,
        n_evals=0,
        start=starts[0][0],
    )
    total = 0
    for k, (name, w_start) in enumerate(starts):
        if setup.nlopt_algorithm < 0:
            u, cost, n = newton_minimise(setup, objective.u_from_w(w_start), s0, ref, u0, landing)
        else:
            max_evals = cfg.z_max_evals if k == 0 else cfg.z_extra_start_max_evals
            w, cost, n = _nlopt_minimise(setup, objective, w_start, max_evals)
            u_raw = objective.u_from_w(w)
            u = np.clip(u_raw, -u_max, u_max)
            if not math.isfinite(cost) or not np.array_equal(u, u_raw):  # clipped, or never evaluated
                cost = objective.fun(objective.w_from_u(u))[0]
        total += n
        if cost < best.cost:
            best = ZSolveResult(u=u, cost=cost, n_evals=0, start=name)
    return replace(best, n_evals=total, landing_cost=objective.landing_cost(objective.w_from_u(best.u)))


# -------------------------------------------------------------------------------------------------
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
    **state_changes: float | None,
) -> ControlOutput:
    """Turn an optimal plan (4, M_c) into the setpoint (eq. 13: the predicted state
    ``setpoint_lead_steps`` ahead; its velocities and heading rate) and the predicted trajectory."""
    lifted, lifted_z = setup.lifted, setup.lifted_z
    n_p = setup.horizon_steps
    lead = setup.lead_steps
    command_z: FloatArray | None = None  # (v_c, a_c) of z at steps 1..M_p, with the lag modelled
    if lifted_z is lifted:  # the paper's model on every axis: one product for all four rollouts
        ys = np.asarray(s0) @ lifted.psi.T + plan @ lifted.g.T  # (4, 3 M_p)
    else:
        ys = np.stack(
            [lifted_z.rollout(s0[a], plan[a]) if a == Z else lifted.rollout(s0[a], plan[a]) for a in range(4)]
        )
        command_z = lifted_z.command(s0[Z], plan[Z]).reshape(2, n_p)
    finite_cmd = command_z is None or bool(np.all(np.isfinite(command_z)))
    if not (np.all(np.isfinite(ys)) and np.all(np.isfinite(plan)) and finite_cmd):
        return hold_output(state, t_s, HoldReason.SOLVER_FAILURE)
    v = ys[:, n_p + lead - 1]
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
    new_state = replace(
        state,
        plan=plan,
        plan_t_s=t_s,
        z_command=command_z,
        **state_changes,  # type: ignore[arg-type]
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


def patient_tilt_sq(cfg: ControlConfig, tilt_sq_rad2: FloatArray, waited_s: float) -> FloatArray:
    """The tilt² J2 charges after J2 has been on for ``waited_s``: max(tilt² - allowance², 0), the
    allowance growing at ``patience_rate_deg_s`` after ``patience_delay_s`` up to ``patience_max_deg``
    (our addition: a drone that has waited long for a level window takes a less level one). Off
    (``patience_rate_deg_s`` = 0) or before the delay, ``tilt_sq_rad2`` itself."""
    grow_s = waited_s - cfg.patience_delay_s
    if cfg.patience_rate_deg_s <= 0.0 or grow_s <= 0.0:
        return tilt_sq_rad2
    allowance = math.radians(min(cfg.patience_rate_deg_s * grow_s, cfg.patience_max_deg))
    return np.asarray(np.maximum(tilt_sq_rad2 - allowance * allowance, 0.0), dtype=np.float64)


def mpc_ne_step(
    setup: MpcSetup,
    state: ControllerState,
    uav: UavState,
    ref: ControlReference,
    prediction: DeckPrediction | None,
    j2_enabled: bool,
    t_s: float,
) -> ControlOutput:
    """One MPC-NE iteration at time ``t_s``.

    ``j2_enabled`` (the mission's landing flag) switches the vertical target from the hover height to
    the deck and adds J2. Bad inputs (non-finite state or reference, missing or stale prediction)
    give the hold setpoint and a :class:`HoldReason`; the output never carries NaN.
    """
    reason = validate_inputs(setup, uav, ref, prediction, t_s)
    if reason is not HoldReason.NONE or prediction is None:
        return hold_output(state, t_s, reason if reason is not HoldReason.NONE else HoldReason.NO_PREDICTION)
    hz = horizon_data(setup, prediction, t_s)
    s0 = start_states(setup, state, uav, ref, t_s)
    warm, u_now = shifted_plan(setup, state, t_s)
    refs = references(setup, ref, hz, j2_enabled, ref.yaw_rad)
    use_j2 = j2_enabled and setup.cfg.alpha_l > 0.0
    plan, cost = convex_plan(setup, s0, refs, u_now, (X, Y, HEADING) if use_j2 else (X, Y, Z, HEADING))
    j2_cost = 0.0
    n_evals = 0
    j2_since: float | None = None  # J2 off: forgotten
    if use_j2:
        j2_since = state.j2_since_s if state.j2_since_s is not None else t_s
        landing = LandingTerm(
            deck_z_ned_m=hz.deck_z_ned_m,
            tilt_sq_rad2=patient_tilt_sq(setup.cfg, hz.tilt_sq_rad2, t_s - j2_since),
            alpha_l=setup.cfg.alpha_l,
            h_d_m=setup.cfg.h_d_m,
            w_envelope=setup.cfg.w_touchdown_envelope,
            # the envelope is on the gear's height above the deck, z̃ - gear: v_td + k(z̃ - gear)
            touchdown_speed_m_s=setup.cfg.touchdown_speed_m_s
            - setup.cfg.touchdown_envelope_gain_1_s * setup.cfg.gear_height_m,
            envelope_gain_1_s=setup.cfg.touchdown_envelope_gain_1_s,
            envelope_lag_s=setup.cfg.touchdown_envelope_lag_s,
            deck_vz_ned_m_s=hz.deck_vz_ned_m_s,
            alpha_contact=setup.cfg.alpha_contact,
            contact_height_m=setup.cfg.gear_height_m,
            contact_width_m=setup.cfg.contact_width_m,
        )
        result = solve_z(
            setup, s0[Z], refs[Z], float(u_now[Z]), landing, warm[Z] if state.plan is not None else None
        )
        plan[Z] = result.u
        j2_cost = result.landing_cost
        cost += result.cost
        n_evals = result.n_evals
    return output_from_plan(setup, state, s0, plan, hz, t_s, cost, j2_cost, n_evals, j2_since_s=j2_since)
