"""The z axis' objective in whitened inputs, fused for the hot loop of the non-convex solve.

With J1's Hessian factored as hess0 = RᵀR (once per configuration) and b its gradient at U = 0
(:meth:`AxisProblem.linear_term`), the quadratic part of J1 in w = R U is exactly

    J1_quad(w) = J1_min + 0.5·|w + β|²,      β = R⁻ᵀ b,   J1_min = J1_quad(0) - 0.5·|β|²,

isotropic (so L-BFGS converges in tens of evaluations) and free to evaluate. Only the other terms
read the trajectory, and only parts of it, all affine in w: one product ``z = z0 + A w`` gives, per
horizon step (M_p rows per block):

- eq. 18's two sigmoid arguments s_upper = (h_d - z̃)/0.15 and s_lower = (z̃ - 0.1)/0.01 (z̃ the height
  above the predicted deck), so J2 = alpha_L Σ tilt²·sig(min(s_upper, s_lower)) needs no further algebra;
- the touchdown-envelope excess v - lag·a - v_td - k z̃ (when ``w_envelope`` > 0);
- v, a and U itself, for the soft limits and the input-bound penalty, whose terms are formed only when
  some row exceeds its limit.

The gradient is w + β + Aᵀ ∂J/∂z. The value and gradient equal :meth:`AxisProblem.cost_grad`'s (mapped
by w = R U, dJ/dw = R⁻ᵀ dJ/dU) to rounding; the tests hold them to 1e-9.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt
from scipy.special import expit

from companion.core.control.landing_cost import branch_coefficients, contact_cost
from companion.core.control.model import LiftedAxis
from companion.core.control.records import AxisWeights, LandingTerm

__all__ = ["QuadraticAxis", "WhitenedObjective", "WhitenedRows", "whitened_objective", "whitened_rows"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True, eq=False)
class WhitenedRows:
    """Blocks of the fused row matrix A, per axis and configuration.

    With Gw = G R⁻¹ (3 M_p, M_c): ``j2_t``: (M_c, 2 M_p) = [-slope_u·Gw_p; -slope_l·Gw_p]ᵀ (eq. 18's
    sigmoid arguments; the slopes do not depend on h_d); ``pos_t``/``vel_t``: (M_c, M_p) Gw_pᵀ, Gw_vᵀ;
    ``soft``: (2 M_p + M_c, M_c) = [Gw_v; Gw_a; R⁻¹] with ``soft_lim`` its limits [v_max; a_max; u_max];
    ``soft_t_2w``: 2·w_soft·softᵀ (the soft terms' gradient map); ``r_inv``/``r_inv_t``: R⁻¹ and R⁻ᵀ.
    """

    r_inv: FloatArray
    r_inv_t: FloatArray
    pos_t: FloatArray
    vel_t: FloatArray
    j2_t: FloatArray
    soft: FloatArray
    soft_t: FloatArray
    soft_t_2w: FloatArray
    soft_lim: FloatArray


def whitened_rows(lifted: LiftedAxis, weights: AxisWeights, r_inv: FloatArray) -> WhitenedRows:
    """Build :class:`WhitenedRows` for one axis (once per configuration)."""
    n_p, n_c = lifted.horizon_steps, lifted.control_steps
    gw = lifted.g @ r_inv
    (slope_u, _), (slope_l, _) = branch_coefficients(0.0)
    j2 = np.concatenate([-slope_u * gw[:n_p], -slope_l * gw[:n_p]])
    soft = np.ascontiguousarray(np.concatenate([gw[n_p:], r_inv]))
    lim = np.concatenate(
        [np.full(n_p, weights.v_max), np.full(n_p, weights.a_max), np.full(n_c, weights.u_max)]
    )
    return WhitenedRows(
        r_inv=r_inv,
        r_inv_t=np.ascontiguousarray(r_inv.T),
        pos_t=np.ascontiguousarray(gw[:n_p].T),
        vel_t=np.ascontiguousarray(gw[n_p : 2 * n_p].T),
        j2_t=np.ascontiguousarray(j2.T),
        soft=soft,
        soft_t=np.ascontiguousarray(soft.T),
        soft_t_2w=np.ascontiguousarray(2.0 * weights.w_soft * soft.T),
        soft_lim=lim,
    )


class QuadraticAxis(Protocol):
    """What :func:`whitened_objective` reads of an axis' factored quadratic part
    (:class:`companion.core.control.objective.AxisProblem` is one)."""

    @property
    def lifted(self) -> LiftedAxis: ...
    @property
    def weights(self) -> AxisWeights: ...
    @property
    def white(self) -> WhitenedRows: ...
    @property
    def w_diag(self) -> FloatArray: ...
    @property
    def gtw(self) -> FloatArray: ...
    @property
    def dlin_u0(self) -> FloatArray: ...
    @property
    def r_upper(self) -> FloatArray: ...
    @property
    def ridge(self) -> float: ...


@dataclass(frozen=True, kw_only=True, eq=False)
class WhitenedObjective:
    """One axis' J for fixed (s0, ref, u0, landing) in whitened inputs w = R U (module docstring).

    ``fun``: w (M_c,) -> (J, dJ/dw (M_c,)); ``landing_cost``: w -> the part of J that J2 and the
    touchdown envelope contribute (0 without ``landing``). ``beta``: (M_c,), the J1-only minimiser is
    w = -β; ``j1_min``: the minimum of J1's quadratic part, a lower bound of J (all other terms are >= 0).
    """

    fun: Callable[[FloatArray], tuple[float, FloatArray]]
    landing_cost: Callable[[FloatArray], float]
    beta: FloatArray
    j1_min: float
    r_inv: FloatArray
    r_upper: FloatArray

    def u_from_w(self, w: FloatArray) -> FloatArray:
        return np.asarray(self.r_inv @ w, dtype=np.float64)

    def w_from_u(self, u: FloatArray) -> FloatArray:
        return np.asarray(self.r_upper @ u, dtype=np.float64)


def whitened_objective(
    problem: QuadraticAxis, s0: FloatArray, ref: FloatArray, u0: float, landing: LandingTerm | None = None
) -> WhitenedObjective:
    """The fused J1 (+ J2 and the envelope when ``landing`` is given) of ``problem`` in w = R U.

    ``s0``: (3,) initial state; ``ref``: (3 M_p,) stacked reference; ``u0``: the input in force
    (eq. 16's u_0). The same function as :meth:`AxisProblem.cost_grad`. Assembling A costs ~30 µs;
    an evaluation 15-18 µs (M_p = 100, M_c = 40; ~45 µs for the U-space evaluator it replaces).
    """
    lifted, rows, wt = problem.lifted, problem.white, problem.weights
    n_p, n_c = lifted.horizon_steps, lifted.control_steps
    y0 = lifted.psi @ s0  # (3 M_p,) the trajectory with U = 0
    err0 = y0 - ref
    j1_at_zero = float(err0 @ (problem.w_diag * err0)) + wt.w_dinput * u0 * u0  # h_1 = -u0 at U = 0
    beta = rows.r_inv_t @ (problem.gtw @ err0 + problem.dlin_u0 * u0)
    j1_min = j1_at_zero - 0.5 * float(beta @ beta)
    blocks_t: list[FloatArray] = []
    offsets: list[FloatArray] = []
    tilt_weight = np.zeros(n_p)
    contact_weight = np.zeros(0)
    contact_tau0 = 0.0
    w_env = 0.0
    if landing is not None:
        (slope_u, icpt_u), (slope_l, icpt_l) = branch_coefficients(landing.h_d_m)
        zt0 = landing.deck_z_ned_m - y0[:n_p]  # z̃ = z̃0 - Gw_p w
        blocks_t.append(rows.j2_t)
        offsets += [slope_u * zt0 + icpt_u, slope_l * zt0 + icpt_l]
        tilt_weight = landing.alpha_l * landing.tilt_sq_rad2
        w_env = landing.w_envelope
        if w_env > 0.0:
            block, offset = _envelope_rows(rows, landing, y0, zt0)
            blocks_t.append(block)
            offsets.append(offset)
        if landing.alpha_contact > 0.0:  # s_c = (z̃ - contact)/width = offset - Gw_p w / width
            inv_w = 1.0 / landing.contact_width_m
            blocks_t.append(-inv_w * rows.pos_t)
            offsets.append((zt0 - landing.contact_height_m) * inv_w)
            contact_weight, contact_tau0 = landing.contact_weights()
    blocks_t.append(rows.soft_t)
    offsets += [y0[n_p:], np.zeros(n_c)]
    a_t = np.concatenate(blocks_t, axis=1)  # (M_c, n_rows)
    a_mat = a_t.T  # (n_rows, M_c), a Fortran-ordered view
    z0 = np.concatenate(offsets)
    n_j2 = 2 * n_p if landing is not None else 0
    fun = _fused(
        a_mat=a_mat,
        a_t=a_t,
        z0=z0,
        beta=beta,
        j1_min=j1_min,
        n_j2=n_j2,
        tilt_weight=tilt_weight,
        w_env=w_env,
        contact_weight=contact_weight,
        contact_tau0=contact_tau0,
        contact_dsdp=-1.0 / landing.contact_width_m if landing is not None else 0.0,
        w_soft=wt.w_soft,
        rows=rows,
        ridge=problem.ridge,
    )
    n_land = n_j2 + (n_p if w_env > 0.0 else 0)
    n_contact = contact_weight.shape[0]

    def landing_cost(w: FloatArray) -> float:
        if not n_j2:
            return 0.0
        z = a_mat[:n_land] @ w + z0[:n_land]
        cost = float(expit(np.minimum(z[:n_p], z[n_p:n_j2])) @ tilt_weight)
        ex_env = np.maximum(z[n_j2:n_land], 0.0)
        cost += w_env * float(ex_env @ ex_env)
        if n_contact:
            s_c = a_mat[n_land : n_land + n_contact] @ w + z0[n_land : n_land + n_contact]
            cost += contact_cost(s_c, contact_weight, contact_tau0)[0]
        return cost

    return WhitenedObjective(
        fun=fun,
        landing_cost=landing_cost,
        beta=beta,
        j1_min=j1_min,
        r_inv=rows.r_inv,
        r_upper=problem.r_upper,
    )


def _envelope_rows(
    rows: WhitenedRows, landing: LandingTerm, y0: FloatArray, zt0: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(Aᵀ block (M_c, M_p), offset (M_p,)) of the envelope excess v - lag·a - v_td - k z̃, affine in w:
    (Gw_v - lag·Gw_a + k·Gw_p) w + const; ``y0``/``zt0`` the trajectory and height with w = 0."""
    n_p = zt0.shape[0]
    lag = landing.envelope_lag_s
    block = rows.vel_t + landing.envelope_gain_1_s * rows.pos_t
    if lag > 0.0:
        block = block - lag * rows.soft_t[:, n_p : 2 * n_p]  # the soft rows are [Gw_v; Gw_a; R⁻¹]
    return block, landing.envelope_excess(y0, zt0)


def _fused(
    *,
    a_mat: FloatArray,
    a_t: FloatArray,
    z0: FloatArray,
    beta: FloatArray,
    j1_min: float,
    n_j2: int,
    tilt_weight: FloatArray,
    w_env: float,
    contact_weight: FloatArray,
    contact_tau0: float,
    contact_dsdp: float,
    w_soft: float,
    rows: WhitenedRows,
    ridge: float,
) -> Callable[[FloatArray], tuple[float, FloatArray]]:
    """The evaluation closure of :func:`whitened_objective` (the hot loop: ~25 numpy calls)."""
    n_p = n_j2 // 2
    has_env = w_env > 0.0
    n_env1 = n_j2 + (n_p if has_env else 0)
    n_contact = contact_weight.shape[0]
    n_conv0 = n_env1 + n_contact  # first soft-limit row
    pos_t = rows.pos_t
    # dJ2/dw = Gw_pᵀ (dJ2/ds · ds/dp): ds/dp = -slope of the active branch (z̃ = deck - p), times alpha_L tilt²
    (slope_u, _), (slope_l, _) = branch_coefficients(0.0)
    dsdp_w_upper = -slope_u * tilt_weight
    dsdp_w_lower = -slope_l * tilt_weight
    env_t2 = 2.0 * w_env * a_t[:, n_j2:n_env1]
    soft_t2 = rows.soft_t_2w
    lim = rows.soft_lim
    r_inv_t = rows.r_inv_t
    n_c = beta.shape[0]
    peak = np.maximum.reduce

    def fun(w: FloatArray) -> tuple[float, FloatArray]:
        z = a_mat @ w
        z += z0
        grad = w + beta
        cost = j1_min + 0.5 * float(grad @ grad)
        if n_j2:
            s_u = z[:n_p]
            s_l = z[n_p:n_j2]
            f = expit(np.minimum(s_u, s_l))
            cost += float(f @ tilt_weight)
            grad += pos_t @ ((f - f * f) * np.where(s_u <= s_l, dsdp_w_upper, dsdp_w_lower))
        if has_env:
            e = z[n_j2:n_env1]
            if peak(e) > 0.0:
                ex_env = np.maximum(e, 0.0)
                cost += w_env * float(ex_env @ ex_env)
                grad += env_t2 @ ex_env
        if n_contact:  # s_c = (z̃ - contact)/width, z̃ = deck - p: ds_c/dp = -1/width
            j_c, dj_ds = contact_cost(z[n_env1:n_conv0], contact_weight, contact_tau0)
            if dj_ds is not None:
                cost += j_c
                grad += pos_t @ (dj_ds * contact_dsdp)
        if w_soft > 0.0:
            va_u = z[n_conv0:]
            excess = np.abs(va_u) - lim
            if peak(excess) > 0.0:
                ex = np.maximum(excess, 0.0)
                cost += w_soft * float(ex @ ex)
                grad += soft_t2 @ (ex * np.sign(va_u))
        if ridge > 0.0:  # hess0 carries a ridge that J1 does not have
            u = z[-n_c:]
            cost -= 0.5 * ridge * float(u @ u)
            grad -= ridge * (r_inv_t @ u)
        return cost, grad

    return fun
