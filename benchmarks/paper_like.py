"""The paper-like formulation, kept as the solver baseline of `zerotilt bench mpc`.

All 4·M_c = 160 inputs in one NLopt problem over the full 12-state model (eq. 13-15, D = I4 ⊗ D'),
cost J1 + J2 (eq. 16-18), gradient by forward finite differences — as a straightforward
implementation of the paper would do it. The objective itself is vectorised (lifted Kronecker
matrices), so the comparison measures the formulation (coupling, numerical gradient), not Python
loops.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import nlopt
import numpy as np
import numpy.typing as npt

from companion.core.control.landing_cost import landing_f
from companion.core.control.mpc import NLOPT_FAILURES
from companion.core.control.records import LandingTerm
from companion.core.control.tracker import MpcSetup, Z

__all__ = ["PaperLikeResult", "solve_paper_like"]

FloatArray = npt.NDArray[np.float64]

_FD_STEP = 1e-6


@dataclass(frozen=True, kw_only=True, eq=False)
class PaperLikeResult:
    plan: FloatArray  # (4, M_c)
    cost: float
    n_evals: int


def solve_paper_like(
    setup: MpcSetup,
    s0: FloatArray,
    refs: FloatArray,
    u_now: FloatArray,
    landing: LandingTerm | None,
    start: FloatArray,
    max_evals: int = 100_000,
) -> PaperLikeResult:
    """Minimise the whole J over the 160 coupled inputs from ``start`` (4, M_c).

    ``s0``: (4, 3) per-axis initial states; ``refs``: (4, 3 M_p) references; ``u_now``: (4,) inputs
    in force. Uses LD_LBFGS with the relative tolerance of the production z solve; ``max_evals``
    counts objective evaluations, the finite differences included (161 per gradient).
    """
    n_c = setup.control_steps
    problems = setup.problems()
    # the coupled model: every axis' lifted response side by side (block structure of I4 ⊗ G)
    g_full = np.zeros((4 * 3 * setup.horizon_steps, 4 * n_c))
    offset = np.zeros(4 * 3 * setup.horizon_steps)
    n_rows = 3 * setup.horizon_steps
    for axis, problem in enumerate(problems):
        g_full[axis * n_rows : (axis + 1) * n_rows, axis * n_c : (axis + 1) * n_c] = problem.lifted.g
        offset[axis * n_rows : (axis + 1) * n_rows] = problem.lifted.psi @ s0[axis]
    w_full = np.concatenate([p.w_diag for p in problems])
    ref_full = refs.reshape(-1)
    n_p = setup.horizon_steps
    lims = [np.concatenate([np.full(n_p, p.weights.v_max), np.full(n_p, p.weights.a_max)]) for p in problems]
    evals = [0]

    def cost(u_flat: FloatArray) -> float:
        evals[0] += 1
        y = offset + g_full @ u_flat
        err = y - ref_full
        total = float(err @ (w_full * err))
        for axis, problem in enumerate(problems):
            wt = problem.weights
            u = u_flat[axis * n_c : (axis + 1) * n_c]
            h = np.diff(u, prepend=u_now[axis])
            total += wt.w_dinput * float(h @ h)
            va = y[axis * n_rows + n_p : (axis + 1) * n_rows]
            ex = np.maximum(np.abs(va) - lims[axis], 0.0)
            total += wt.w_soft * float(ex @ ex)
            ex_u = np.maximum(np.abs(u) - wt.u_max, 0.0)
            total += wt.w_soft * float(ex_u @ ex_u)
        if landing is not None:
            z = y[Z * n_rows : Z * n_rows + n_p]
            f = landing_f(landing.deck_z_ned_m - z, landing.h_d_m)[0]
            total += landing.alpha_l * float(f @ landing.tilt_sq_rad2)
        return total

    best_u = [start.reshape(-1).copy()]
    best_cost = [math.inf]

    def fun(x: FloatArray, grad: FloatArray) -> float:
        u_flat = x.copy()
        c = cost(u_flat)
        if grad.size > 0:
            for i in range(u_flat.size):
                step = _FD_STEP * max(1.0, abs(u_flat[i]))
                u_flat[i] += step
                grad[i] = (cost(u_flat) - c) / step
                u_flat[i] -= step
        if c < best_cost[0]:
            best_u[0] = u_flat.copy()
            best_cost[0] = c
        return c

    opt = nlopt.opt(nlopt.LD_LBFGS, 4 * n_c)
    opt.set_min_objective(fun)
    opt.set_ftol_rel(setup.cfg.z_ftol_rel)
    opt.set_maxeval(max(max_evals // (4 * n_c + 1), 1))  # NLopt counts calls; each costs 161 evaluations
    with contextlib.suppress(*NLOPT_FAILURES):
        opt.optimize(start.reshape(-1).copy())
    return PaperLikeResult(plan=best_u[0].reshape(4, n_c), cost=best_cost[0], n_evals=evals[0])
