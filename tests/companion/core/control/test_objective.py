"""The objective's analytic gradient, the closed-form axes and the soft limits."""

from __future__ import annotations

from dataclasses import replace

import nlopt
import numpy as np
import pytest
from scipy.optimize import Bounds, minimize

from companion.config.sections.control import ControlConfig
from companion.core.control.records import LandingTerm
from companion.core.control.tracker import build_setup, convex_plan

CFG = ControlConfig()
SETUP = build_setup(CFG)
N_P = CFG.horizon_steps


def _landing(rng: np.random.Generator) -> LandingTerm:
    t = np.arange(1, N_P + 1) * CFG.dt_pred_s
    return LandingTerm(
        deck_z_ned_m=0.2 * np.sin(2.0 * t),
        tilt_sq_rad2=(0.3 * np.sin(3.0 * t + rng.uniform(0, 6))) ** 2,
        alpha_l=CFG.alpha_l,
        h_d_m=CFG.h_d_m,
    )


def test_gradient_matches_finite_differences_with_j2_soft_limits_and_bounds() -> None:
    rng = np.random.default_rng(7)
    problem = SETUP.z
    landing = _landing(rng)
    checked_soft = False
    for trial in range(6):
        s0 = np.array([-rng.uniform(0.3, 2.0), rng.uniform(-1.5, 1.5), rng.uniform(-2, 2)])
        ref = np.zeros(3 * N_P)
        ref[:N_P] = landing.deck_z_ned_m + 0.2
        u = rng.normal(scale=15.0 if trial % 2 else 3.0, size=problem.n_inputs)
        cost, grad, y = problem.cost_grad(u, s0, ref, 1.0, landing)
        checked_soft |= bool(np.any(np.abs(y[N_P : 2 * N_P]) > CFG.v_max_z_m_s))
        eps = 1e-6
        fd = np.array(
            [
                (
                    problem.cost_grad(u + eps * e, s0, ref, 1.0, landing)[0]
                    - problem.cost_grad(u - eps * e, s0, ref, 1.0, landing)[0]
                )
                / (2 * eps)
                for e in np.eye(problem.n_inputs)
            ]
        )
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(grad).max()))
        fast_cost, fast_grad = problem.evaluator(s0, ref, 1.0, landing)(u)
        assert abs(fast_cost - cost) <= 1e-9 * max(1.0, abs(cost))
        np.testing.assert_allclose(fast_grad, grad, rtol=1e-9, atol=1e-9)
    assert checked_soft, "no trial exercised the velocity soft limit"


def test_convex_axis_is_the_exact_minimiser() -> None:
    problem = SETUP.xy
    s0 = np.array([0.3, -0.2, 0.1])
    ref = np.zeros(3 * N_P)
    u = problem.solve_convex(s0, ref, 0.0)
    _, grad, y = problem.cost_grad(u, s0, ref, 0.0)
    assert np.abs(y[N_P:]).max() < CFG.v_max_xy_m_s  # no limit active: closed form
    assert np.abs(grad).max() < 1e-8


def test_soft_velocity_limit_bites() -> None:
    """A 10 m step: with the soft limit the plan stays near v_max; without it, it does not."""
    s0 = np.array([-10.0, 0.0, 0.0])
    ref = np.zeros(3 * N_P)
    limited = SETUP.xy.lifted.rollout(s0, SETUP.xy.solve_convex(s0, ref, 0.0))
    free_setup = build_setup(replace(CFG, w_soft_limit=0.0))
    free = free_setup.xy.lifted.rollout(s0, free_setup.xy.solve_convex(s0, ref, 0.0))
    v_lim = np.abs(limited[N_P : 2 * N_P]).max()
    v_free = np.abs(free[N_P : 2 * N_P]).max()
    assert v_free > 1.5 * CFG.v_max_xy_m_s, f"unconstrained plan peaks at {v_free:.2f} m/s"
    assert v_lim < 1.1 * CFG.v_max_xy_m_s, f"soft-limited plan peaks at {v_lim:.2f} m/s"


def test_input_bounds_hold_on_convex_axes() -> None:
    s0 = np.array([-10.0, 0.0, 0.0])
    ref = np.zeros(3 * N_P)
    tight = build_setup(replace(CFG, jerk_max_xy_m_s3=2.0))
    u = tight.xy.solve_convex(s0, ref, 0.0)
    assert np.abs(u).max() <= 2.0 + 1e-9
    assert np.abs(u).max() > 1.9  # the bound is active, not trivially satisfied


@pytest.mark.parametrize("lag_s", [0.0, 0.25])
def test_convex_solve_with_active_limits_and_bounds_reaches_the_minimum(lag_s: float) -> None:
    """Standard MPC starting its 3 m descent while climbing with the deck: soft limits and jerk bounds
    both active. The answer matches a long bounded quasi-Newton run on the same J1 (the active-set
    iteration this replaced gave 2.5 and 1.7 times the minimum here)."""
    setup = build_setup(replace(CFG, z_autopilot_lag_s=lag_s))
    problem = setup.z
    s0 = np.array([-3.21, -0.36, -0.69, -0.29]) if lag_s > 0.0 else np.array([-3.21, -0.36, -0.29])
    ref = np.zeros(3 * N_P)
    ref[:N_P] = -0.3 + 0.002 * np.arange(N_P)  # the deck (plus the sink) heaving down past 0.3 m up
    u_max = problem.weights.u_max
    unconstrained = problem.solve_unconstrained(s0, ref, 0.0)
    assert np.abs(unconstrained).max() > u_max  # the closed form breaks the bounds ...
    y_free = problem.lifted.rollout(s0, unconstrained)
    assert np.abs(y_free[N_P : 2 * N_P]).max() > CFG.v_max_z_m_s  # ... and the soft limit
    u = problem.solve_convex(s0, ref, 0.0)
    assert np.abs(u).max() <= u_max

    def fun(v: np.ndarray) -> tuple[float, np.ndarray]:
        cost, grad, _ = problem.cost_grad(v, s0, ref, 0.0)
        return cost, grad

    reference = minimize(
        fun,
        np.zeros_like(u),
        jac=True,
        method="L-BFGS-B",
        bounds=Bounds(-u_max, u_max),
        options={"maxiter": 20000, "ftol": 1e-15, "gtol": 1e-10},
    )
    cost = fun(u)[0]
    assert cost <= reference.fun * (1.0 + 1e-4), f"J1 {cost:.3f} against the minimum {reference.fun:.3f}"


def _enveloped(rng: np.random.Generator) -> LandingTerm:
    base = _landing(rng)
    deck_vz = np.gradient(base.deck_z_ned_m, CFG.dt_pred_s)
    return replace(base, w_envelope=CFG.w_touchdown_envelope, deck_vz_ned_m_s=deck_vz)


@pytest.mark.parametrize("lag_s", [0.0, 0.15])
def test_envelope_gradient_and_hessian_match_finite_differences(lag_s: float) -> None:
    rng = np.random.default_rng(11)
    problem = SETUP.z
    landing = replace(_enveloped(rng), envelope_lag_s=lag_s)
    s0 = np.array([-0.5, 1.5, 0.0])  # 0.5 m above the deck, already sinking at 1.5 m/s: envelope active
    ref = np.zeros(3 * N_P)
    ref[:N_P] = landing.deck_z_ned_m + 0.2
    u = rng.normal(scale=3.0, size=problem.n_inputs)
    cost, grad, y = problem.cost_grad(u, s0, ref, 0.0, landing)
    z_tilde = landing.deck_z_ned_m - y[:N_P]
    v_eff = y[N_P : 2 * N_P] - lag_s * y[2 * N_P :]
    excess = v_eff - landing.envelope_speed_m_s() - CFG.touchdown_envelope_gain_1_s * z_tilde
    assert (excess > 0.0).any(), "the trial did not exercise the envelope"
    eps = 1e-6
    fd = np.array(
        [
            (
                problem.cost_grad(u + eps * e, s0, ref, 0.0, landing)[0]
                - problem.cost_grad(u - eps * e, s0, ref, 0.0, landing)[0]
            )
            / (2 * eps)
            for e in np.eye(problem.n_inputs)
        ]
    )
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(grad).max()))
    fast_cost, fast_grad = problem.evaluator(s0, ref, 0.0, landing)(u)
    assert abs(fast_cost - cost) <= 1e-9 * max(1.0, abs(cost))
    np.testing.assert_allclose(fast_grad, grad, rtol=1e-9, atol=1e-9)


def test_envelope_slows_the_arrival_at_the_deck() -> None:
    """Descending onto a level deck from 0.5 m: with the envelope the plan reaches the deck at about
    touchdown_speed_m_s; the paper's J2 alone lets J1 pull it in faster."""
    t = np.arange(1, N_P + 1) * CFG.dt_pred_s
    flat = LandingTerm(
        deck_z_ned_m=np.zeros(N_P), tilt_sq_rad2=np.zeros(N_P), alpha_l=CFG.alpha_l, h_d_m=CFG.h_d_m
    )
    s0 = np.array([-0.5, 0.8, 0.0])
    ref = np.zeros(3 * N_P)
    ref[:N_P] = CFG.landing_sink_m

    def arrival_speed(term: LandingTerm) -> float:
        u = SETUP.z.solve_convex(s0, ref, 0.0)
        fun = SETUP.z.evaluator(s0, ref, 0.0, term)
        opt = nlopt.opt(nlopt.LD_LBFGS, u.size)

        def f(x: np.ndarray, g: np.ndarray) -> float:
            c, gr = fun(x)
            if g.size:
                g[:] = gr
            return c

        opt.set_min_objective(f)
        opt.set_maxeval(400)
        x = opt.optimize(u)
        y = SETUP.z.lifted.rollout(s0, x)
        crossing = np.flatnonzero(y[:N_P] >= 0.0)
        assert crossing.size, f"the plan never reached the deck within {t[-1]:.1f} s"
        return float(y[N_P + crossing[0]])

    free = arrival_speed(flat)
    enveloped = arrival_speed(replace(flat, w_envelope=CFG.w_touchdown_envelope))
    assert enveloped < free
    assert enveloped < CFG.touchdown_speed_m_s + 0.25, f"arrives at {enveloped:.2f} m/s"


def test_convex_plan_batch_equals_the_per_axis_solves() -> None:
    """convex_plan's batched closed form gives solve_convex's plan and cost_grad's J1 per axis, both
    when no limit is active (closed form final) and when one is (active-set fallback)."""
    rng = np.random.default_rng(5)
    hit_limit = hit_free = False
    for trial in range(12):
        scale = 6.0 if trial % 2 else 0.3
        s0 = np.column_stack(
            [rng.normal(scale=scale, size=4), rng.normal(scale=scale / 3, size=4), rng.normal(size=4) * 0.2]
        )
        refs = np.zeros((4, 3 * N_P))
        refs[:, :N_P] = rng.normal(scale=0.2, size=(4, 1))
        u_now = rng.normal(size=4)
        plan, cost = convex_plan(SETUP, s0, refs, u_now)
        expected_cost = 0.0
        for axis, problem in enumerate(SETUP.problems()):
            u = problem.solve_convex(s0[axis], refs[axis], float(u_now[axis]))
            np.testing.assert_allclose(plan[axis], u, rtol=1e-8, atol=1e-8 * max(1.0, np.abs(u).max()))
            expected_cost += problem.cost_grad(u, s0[axis], refs[axis], float(u_now[axis]))[0]
            _, _, final = problem.closed_form_many(
                s0[axis : axis + 1], refs[axis : axis + 1], u_now[axis : axis + 1]
            )
            hit_limit |= not bool(final[0])
            hit_free |= bool(final[0])
        assert abs(cost - expected_cost) <= 1e-9 * max(1.0, expected_cost)
    assert hit_limit, "no trial exercised the active-set fallback"
    assert hit_free, "no trial exercised the final closed form"
