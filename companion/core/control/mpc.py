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
from dataclasses import dataclass, replace

import nlopt
import numpy as np
import numpy.typing as npt
import scipy.linalg

from companion.config.sections.control import ControlConfig
from companion.core.control.follow import landing_horizon
from companion.core.control.records import (
    ControllerState,
    ControlOutput,
    ControlReference,
    HoldReason,
    LandingTerm,
)
from companion.core.control.tracker import (
    HEADING,
    MpcSetup,
    X,
    Y,
    Z,
    convex_plan,
    hold_output,
    horizon_data,
    output_from_plan,
    references,
    reused_plan_output,
    shifted_plan,
    start_states,
    validate_inputs,
)
from companion.core.control.whitened import WhitenedObjective, whitened_objective
from companion.core.records import DeckPrediction, UavState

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
    "NLOPT_FAILURES",
    "ZSolveResult",
    "mpc_ne_step",
    "newton_minimise",
    "patient_tilt_sq",
    "solve_z",
]

FloatArray = npt.NDArray[np.float64]

_WAIT_MARGIN_M = 0.3  # the cold-start "wait" candidate aims this far above h_d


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
    probe: str | None = None,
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
    ``probe`` (``control.z_alternate_probes``): with a warm start, the one other start to try,
    ``"descend"`` or ``"wait"`` (None: each that applies).
    """
    problem, cfg = setup.z, setup.cfg
    u_max = problem.weights.u_max
    objective = whitened_objective(problem, s0, ref, u0, landing)
    starts: list[tuple[str, FloatArray]] = []
    if warm is not None:
        starts.append(("warm", objective.w_from_u(warm)))
    probing = None if warm is None else probe
    if probing in (None, "descend"):
        starts.append(("descend", -objective.beta))
    if warm is None or (setup.cfg.z_wait_start_always and probing in (None, "wait")):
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


def _probe(cfg: ControlConfig, j2_on_s: float) -> str | None:
    """``control.z_alternate_probes``: the other z basin this step probes besides the warm start,
    "descend" on even steps since J2 came on (``j2_on_s`` ago) and "wait" on odd ones (always
    "descend" without ``z_wait_start_always``); None (probe both) with the option off."""
    if not cfg.z_alternate_probes:
        return None
    if not cfg.z_wait_start_always:
        return "descend"
    return "descend" if round(j2_on_s * cfg.rate_hz) % 2 == 0 else "wait"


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
    use_j2 = j2_enabled and setup.cfg.alpha_l > 0.0
    if use_j2:
        hz = landing_horizon(setup.cfg, hz, prediction)
    s0 = start_states(setup, state, uav, ref, t_s)
    if not use_j2 and (reused := reused_plan_output(setup, state, s0, hz, t_s)) is not None:
        return reused
    warm, u_now = shifted_plan(setup, state, t_s)
    refs = references(setup, ref, hz, j2_enabled, ref.yaw_rad)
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
            setup,
            s0[Z],
            refs[Z],
            float(u_now[Z]),
            landing,
            warm[Z] if state.plan is not None else None,
            probe=_probe(setup.cfg, t_s - j2_since),
        )
        plan[Z] = result.u
        j2_cost = result.landing_cost
        cost += result.cost
        n_evals = result.n_evals
    return output_from_plan(
        setup, state, s0, plan, hz, t_s, cost, j2_cost, n_evals, far=not use_j2, j2_since_s=j2_since
    )
