"""The MPC-NE objective (paper eq. 16-18), one axis at a time, with analytic gradients.

The cost of eq. 16 separates by axis: J1 is a sum over x, y, z and heading of

    J1_axis(U) = Σ_m w·(y_m - r_m)² + t·Σ_m h_m²
                 + w_soft·Σ_m [relu(|v_m| - v_max)² + relu(|a_m| - a_max)²] + w_soft·Σ_m relu(|u_m| - u_max)²

with y the stacked predicted (position, velocity, acceleration) of :mod:`companion.core.control.model`,
r its reference and h the input changes; the soft limits are the paper's "high penalty when v >= v_max,
a >= a_max". The input bounds u_min <= u <= u_max are hard for the convex axes (active set); inside the
non-linear z solve they are a penalty of the same weight and the answer is clipped to them.
Only the z axis also meets J2 (eq. 17-18, :mod:`companion.core.control.landing_cost`).
So x, y and heading are convex piecewise-quadratic problems in M_c inputs, solved in closed form
(:meth:`AxisProblem.solve_convex`), and z alone is the small non-convex problem for NLopt.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg
import scipy.optimize

from companion.core.control.landing_cost import contact_cost, landing_f
from companion.core.control.model import LiftedAxis
from companion.core.control.records import AxisWeights, LandingTerm
from companion.core.control.whitened import WhitenedRows, whitened_objective, whitened_rows

__all__ = ["AxisProblem", "AxisWeights", "LandingTerm", "axis_problem"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_MAX_NEWTON_ITERATIONS = 30
_NEWTON_GTOL = 1e-6  # |dJ/dU| relative to 1 + J where the Newton iteration stops
_ARMIJO = 1e-4  # sufficient decrease of the Newton line search
_MIN_STEP = 1e-6
_KKT_RTOL = 1e-4  # projected gradient, relative to 1 + J: above it the Newton answer is polished
_POLISH_MAX_ITERATIONS = 30


@dataclass(frozen=True, kw_only=True, eq=False)
class AxisProblem:
    """One axis' lifted model and weights, with the quadratic part factored once per configuration.

    ``w_diag``: (3 M_p,) the diagonal of S over the horizon; ``hess0``: (M_c, M_c) the Hessian of the
    quadratic part, 2(Gᵀ W G + t LᵀL) (plus ``ridge``·I only if that is singular, i.e. every weight is
    zero); ``chol``: its Cholesky factor; ``gtw``: (M_c, 3 M_p) = 2 Gᵀ W; ``r_upper``/``r_inv``: the
    upper factor R (hess0 = RᵀR) and its inverse; ``hess_inv``: hess0⁻¹ = R⁻¹R⁻ᵀ; ``white``: the
    trajectory's response to the whitened inputs w = R U (:mod:`companion.core.control.whitened`).
    """

    lifted: LiftedAxis
    weights: AxisWeights
    w_diag: FloatArray
    hess0: FloatArray
    chol: tuple[FloatArray, bool]
    gtw: FloatArray
    gtw_psi: FloatArray
    dlin_u0: FloatArray  # d(linear term)/d u0, (M_c,)
    r_inv: FloatArray  # (M_c, M_c) inverse of the upper Cholesky factor R of hess0 (hess0 = RᵀR)
    r_upper: FloatArray  # (M_c, M_c) R
    ridge: float  # 0 unless hess0 needed one to be factored
    hess_inv: FloatArray  # (M_c, M_c)
    white: WhitenedRows

    @property
    def n_inputs(self) -> int:
        return self.lifted.control_steps

    # ---------------------------------------------------------------------------------------------
    def linear_term(self, s0: FloatArray, ref: FloatArray, u0: float) -> FloatArray:
        """Gradient of the quadratic part at U = 0: 2GᵀW(Ψ s0 - r) - 2t Lᵀ e1 u0, shape (M_c,)."""
        return np.asarray(self.gtw_psi @ s0 - self.gtw @ ref + self.dlin_u0 * u0, dtype=np.float64)

    def solve_unconstrained(self, s0: FloatArray, ref: FloatArray, u0: float) -> FloatArray:
        """The closed-form minimiser of the quadratic part alone (no soft limits, no bounds), (M_c,)."""
        b = self.linear_term(s0, ref, u0)
        return np.asarray(-(self.hess_inv @ b), dtype=np.float64)

    def cost_grad(
        self, u: FloatArray, s0: FloatArray, ref: FloatArray, u0: float, landing: LandingTerm | None = None
    ) -> tuple[float, FloatArray, FloatArray]:
        """J1 of this axis (plus J2 when ``landing`` is given) at U (M_c,); returns (J, dJ/dU, y).

        ``ref``: (3 M_p,) stacked position/velocity/acceleration reference; ``u0``: the input applied
        before the horizon (eq. 16, u_0); y: (3 M_p,) the predicted stacked trajectory.
        """
        lifted, wt = self.lifted, self.weights
        y = lifted.psi @ s0 + lifted.g @ u
        err = y - ref
        werr = self.w_diag * err
        h = lifted.diff @ u
        h[0] -= u0
        cost = float(err @ werr) + wt.w_dinput * float(h @ h)
        gy = 2.0 * werr
        n_p = lifted.horizon_steps
        if wt.w_soft > 0.0:
            va = y[n_p:]
            lim = np.empty(2 * n_p)
            lim[:n_p] = wt.v_max
            lim[n_p:] = wt.a_max
            excess = np.abs(va) - lim
            over = excess > 0.0
            if over.any():
                ex = np.where(over, excess, 0.0)
                cost += wt.w_soft * float(ex @ ex)
                gy[n_p:] += 2.0 * wt.w_soft * ex * np.sign(va)
        out = np.abs(u) - wt.u_max
        bound_grad = None
        if (out > 0.0).any():
            ex_u = np.where(out > 0.0, out, 0.0)
            cost += wt.w_soft * float(ex_u @ ex_u)
            bound_grad = 2.0 * wt.w_soft * ex_u * np.sign(u)
        if landing is not None:
            z_tilde = landing.deck_z_ned_m - y[:n_p]
            f, df, _ = landing_f(z_tilde, landing.h_d_m)
            cost += landing.alpha_l * float(f @ landing.tilt_sq_rad2)
            gy[:n_p] -= landing.alpha_l * df * landing.tilt_sq_rad2
            if landing.w_envelope > 0.0:
                k, lag = landing.envelope_gain_1_s, landing.envelope_lag_s
                ex_env = np.maximum(landing.envelope_excess(y, z_tilde), 0.0)
                cost += landing.w_envelope * float(ex_env @ ex_env)
                gy[n_p : 2 * n_p] += 2.0 * landing.w_envelope * ex_env
                if lag > 0.0:
                    gy[2 * n_p :] -= 2.0 * landing.w_envelope * lag * ex_env
                gy[:n_p] += 2.0 * landing.w_envelope * k * ex_env
            if landing.alpha_contact > 0.0:
                j_c, dj_ds = contact_cost(
                    (z_tilde - landing.contact_height_m) / landing.contact_width_m, *landing.contact_weights()
                )
                if dj_ds is not None:
                    cost += j_c
                    gy[:n_p] -= dj_ds / landing.contact_width_m
        grad = lifted.g.T @ gy + 2.0 * wt.w_dinput * (lifted.diff.T @ h)
        if bound_grad is not None:
            grad += bound_grad
        return cost, np.asarray(grad, dtype=np.float64), np.asarray(y, dtype=np.float64)

    def evaluator(
        self, s0: FloatArray, ref: FloatArray, u0: float, landing: LandingTerm | None = None
    ) -> Callable[[FloatArray], tuple[float, FloatArray]]:
        """A fast ``U -> (J, dJ/dU)`` for fixed (s0, ref, u0, landing): the same function as
        :meth:`cost_grad` through the fused whitened objective of the z solve
        (:func:`companion.core.control.whitened.whitened_objective`; dJ/dU = Rᵀ dJ/dw)."""
        objective = whitened_objective(self, s0, ref, u0, landing)
        r_upper = self.r_upper

        def fun(u: FloatArray) -> tuple[float, FloatArray]:
            cost, grad_w = objective.fun(r_upper @ u)
            return cost, np.asarray(r_upper.T @ grad_w, dtype=np.float64)

        return fun

    def hessian(self, u: FloatArray, y: FloatArray, landing: LandingTerm | None = None) -> FloatArray:
        """The Hessian of :meth:`cost_grad` at U (M_c,) with trajectory y, (M_c, M_c), convexified.

        Exact for J1 (with the soft limits and bound penalties active at U); J2 contributes
        Gpᵀ diag(alpha_L·tilt²·max(f'', 0)) Gp, i.e. its negative curvature is dropped, so the matrix
        is positive definite and a Newton step is a descent direction. The contact-tilt term's
        curvature is left out altogether (the matrix stays positive definite; its gradient is in
        :meth:`cost_grad`).
        """
        lifted, wt = self.lifted, self.weights
        n_p = lifted.horizon_steps
        hess = self.hess0.copy()
        if wt.w_soft > 0.0:
            va = y[n_p:]
            over = np.abs(va) > np.concatenate([np.full(n_p, wt.v_max), np.full(n_p, wt.a_max)])
            if over.any():
                ga = lifted.g[n_p:][over]
                hess += 2.0 * wt.w_soft * (ga.T @ ga)
            out = np.abs(u) > wt.u_max
            if out.any():
                hess[np.diag_indices_from(hess)] += 2.0 * wt.w_soft * out
        if landing is not None:
            _, _, d2f = landing_f(landing.deck_z_ned_m - y[:n_p], landing.h_d_m)
            curv = landing.alpha_l * landing.tilt_sq_rad2 * np.maximum(d2f, 0.0)
            active = curv > 1e-9 * landing.alpha_l
            if active.any():
                gp = lifted.g[:n_p][active]
                hess += gp.T @ (curv[active, None] * gp)
            if landing.w_envelope > 0.0:
                k, lag = landing.envelope_gain_1_s, landing.envelope_lag_s
                on = landing.envelope_excess(y, landing.deck_z_ned_m - y[:n_p]) > 0.0
                if on.any():
                    g = lifted.g
                    ge = g[n_p : 2 * n_p][on] + k * g[:n_p][on]
                    if lag > 0.0:
                        ge -= lag * g[2 * n_p :][on]
                    hess += 2.0 * landing.w_envelope * (ge.T @ ge)
        return hess

    # ---------------------------------------------------------------------------------------------
    def closed_form_many(
        self, s0s: FloatArray, refs: FloatArray, u0s: FloatArray
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """The closed-form minimiser of the quadratic part for k problems at once, with its J1.

        ``s0s``: (k, 3) initial states, ``refs``: (k, 3 M_p), ``u0s``: (k,). Returns U (k, M_c), J1 (k,)
        and ``final`` (k,): True where no soft limit or input bound is active at U, so U is
        :meth:`solve_convex`'s answer and J1 its exact cost (0.5·bᵀU + J1(0) at the minimiser; the
        soft terms are zero). Where ``final`` is False both must come from :meth:`solve_convex`.
        """
        lifted, wt = self.lifted, self.weights
        n_p = lifted.horizon_steps
        b = s0s @ self.gtw_psi.T - refs @ self.gtw.T + u0s[:, None] * self.dlin_u0  # (k, M_c)
        u = -(b @ self.hess_inv)  # hess_inv is symmetric
        va = s0s @ lifted.psi[n_p:].T + u @ lifted.g[n_p:].T  # (k, 2 M_p)
        over = np.abs(u) > wt.u_max * (1.0 + 1e-9)
        if wt.w_soft > 0.0:
            over_va = np.abs(va) > self.white.soft_lim[: 2 * n_p]  # [v_max; a_max]
            final = ~(over.any(axis=1) | over_va.any(axis=1))
        else:
            final = ~over.any(axis=1)
        err0 = s0s @ lifted.psi.T - refs  # (k, 3 M_p) the errors at U = 0
        j1_at_zero = (err0 * err0) @ self.w_diag + wt.w_dinput * u0s * u0s
        cost = j1_at_zero + 0.5 * (b * u).sum(axis=1)
        if self.ridge > 0.0:
            cost -= 0.5 * self.ridge * (u * u).sum(axis=1)
        return (
            np.asarray(u, dtype=np.float64),
            np.asarray(cost, dtype=np.float64),
            np.asarray(final, dtype=bool),
        )

    def solve_convex(self, s0: FloatArray, ref: FloatArray, u0: float) -> FloatArray:
        """Minimise J1 of this axis within the input bounds; returns U (M_c,).

        Without active soft limits or bounds the answer is the closed form U = -H⁻¹ b with the
        factor computed once. Otherwise a damped semi-smooth Newton iteration on J1 as
        :meth:`cost_grad` defines it, where the input bound is a penalty like the soft limits (J1 is
        then convex and once differentiable: squared hinges). Each round solves with the Hessian of
        the terms active at U and backtracks until J1 falls enough (Armijo); at most 30 rounds.
        The answer is clipped to the bounds and checked (:meth:`_verified`).

        A full step without the line search overshoots when the soft limits weigh 1000 (the active
        sets swing between all inputs at +bound and all at -bound), and fixing inputs at the bounds
        as an active set fails the same way with the clipping (the earlier iteration here returned
        plans up to 12 times the minimum in standard MPC's descents).
        """
        lifted, wt = self.lifted, self.weights
        b = self.linear_term(s0, ref, u0)
        u = np.asarray(-(self.hess_inv @ b), dtype=np.float64)
        n_p = lifted.horizon_steps
        lim = self.white.soft_lim[: 2 * n_p]  # [v_max; a_max]
        g_va = lifted.g[n_p:]
        soft_on = wt.w_soft > 0.0
        cost, grad, y = self.cost_grad(u, s0, ref, u0)
        if not (np.abs(u) > wt.u_max).any() and not (soft_on and (np.abs(y[n_p:]) > lim).any()):
            return u
        diag = np.diag_indices(u.shape[0])
        for _ in range(_MAX_NEWTON_ITERATIONS):
            if float(np.abs(grad).max()) <= _NEWTON_GTOL * (1.0 + abs(cost)):
                break
            hess = self.hess0.copy()
            if soft_on:
                soft = np.abs(y[n_p:]) > lim  # the velocities and accelerations of U
                if soft.any():
                    ga = g_va[soft]
                    hess += 2.0 * wt.w_soft * (ga.T @ ga)
                hess[diag] += 2.0 * wt.w_soft * (np.abs(u) > wt.u_max)
            step = -np.linalg.solve(hess, grad)
            slope = float(grad @ step)
            t = 1.0
            trial = u + step
            trial_cost, trial_grad, trial_y = self.cost_grad(trial, s0, ref, u0)
            while trial_cost > cost + _ARMIJO * t * slope and t > _MIN_STEP:
                t *= 0.5
                trial = u + t * step
                trial_cost, trial_grad, trial_y = self.cost_grad(trial, s0, ref, u0)
            if trial_cost >= cost:
                break  # no descent left along the Newton direction
            u, cost, grad, y = trial, trial_cost, trial_grad, trial_y
        return self._verified(np.clip(u, -wt.u_max, wt.u_max), s0, ref, u0)

    def _verified(self, u: FloatArray, s0: FloatArray, ref: FloatArray, u0: float) -> FloatArray:
        """``u`` if it is a minimiser of J1 within the input bounds (projected gradient ~0), else the
        bounded quasi-Newton minimum started from it.

        A guard for the Newton iteration, which may stop after its 30 rounds or, with the autopilot's
        lag in the z model, slow down. (Without a check, the earlier iteration's poor plans gave
        standard MPC's descent with the lag a runaway command from step to step: setpoints of
        8.9 m/s down.) The check costs one gradient; the polish runs only when it fails and is capped
        at 30 iterations (60 evaluations, a few ms): uncapped, in the SITL it took up to 0.6 s for gains
        below 1e-8 of J1 (the Newton answers there are within 1e-4 of the minimum).
        """
        wt = self.weights
        cost, grad, _ = self.cost_grad(u, s0, ref, u0)
        at_upper = u >= wt.u_max * (1.0 - 1e-9)
        at_lower = u <= -wt.u_max * (1.0 - 1e-9)
        projected = np.where(at_upper, np.maximum(grad, 0.0), np.where(at_lower, np.minimum(grad, 0.0), grad))
        if float(np.abs(projected).max()) <= _KKT_RTOL * (1.0 + abs(cost)):
            return u
        result = scipy.optimize.minimize(
            lambda v: self.cost_grad(v, s0, ref, u0)[:2],
            u,
            jac=True,
            method="L-BFGS-B",
            bounds=scipy.optimize.Bounds(-wt.u_max, wt.u_max),
            options={"maxiter": _POLISH_MAX_ITERATIONS, "maxfun": 2 * _POLISH_MAX_ITERATIONS},
        )
        polished = np.clip(np.asarray(result.x, dtype=np.float64), -wt.u_max, wt.u_max)
        return polished if self.cost_grad(polished, s0, ref, u0)[0] < cost else u


def axis_problem(lifted: LiftedAxis, weights: AxisWeights) -> AxisProblem:
    """Precompute the quadratic part of one axis' J1 (once per configuration)."""
    n_p = lifted.horizon_steps
    w_diag = np.concatenate(
        [np.full(n_p, weights.w_pos), np.full(n_p, weights.w_vel), np.full(n_p, weights.w_acc)]
    )
    gtw = 2.0 * lifted.g.T * w_diag
    hess0 = gtw @ lifted.g + 2.0 * weights.w_dinput * (lifted.diff.T @ lifted.diff)
    try:
        r_upper = scipy.linalg.cholesky(hess0, lower=False)
        ridge = 0.0
    except np.linalg.LinAlgError:
        # singular only when every weight is zero: a tiny ridge keeps the factor defined
        ridge = 1e-12 * float(np.trace(hess0)) / hess0.shape[0] + 1e-15
        hess0 = hess0 + ridge * np.eye(hess0.shape[0])
        r_upper = scipy.linalg.cholesky(hess0, lower=False)
    chol = (np.asarray(r_upper, dtype=np.float64), False)
    r_inv = scipy.linalg.solve_triangular(r_upper, np.eye(hess0.shape[0]), lower=False)
    e1 = np.zeros(lifted.control_steps)
    e1[0] = 1.0
    dlin_u0 = -2.0 * weights.w_dinput * (lifted.diff.T @ e1)
    return AxisProblem(
        lifted=lifted,
        weights=weights,
        w_diag=w_diag,
        hess0=hess0,
        chol=chol,
        gtw=gtw,
        gtw_psi=gtw @ lifted.psi,
        dlin_u0=dlin_u0,
        r_inv=np.asarray(r_inv, dtype=np.float64),
        r_upper=np.asarray(r_upper, dtype=np.float64),
        ridge=ridge,
        hess_inv=np.asarray(r_inv @ r_inv.T, dtype=np.float64),
        white=whitened_rows(lifted, weights, np.asarray(r_inv, dtype=np.float64)),
    )
