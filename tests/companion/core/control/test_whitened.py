"""The z solve's fused objective in whitened inputs is the same function as cost_grad."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.sections.control import ControlConfig
from companion.core.control.model import lift_axis
from companion.core.control.objective import AxisProblem, axis_problem
from companion.core.control.records import AxisWeights, LandingTerm
from companion.core.control.tracker import build_setup
from companion.core.control.whitened import whitened_objective

CFG = ControlConfig()
SETUP = build_setup(CFG)
N_P = CFG.horizon_steps


def _case(
    seed: int, landing_kind: int, input_scale: float
) -> tuple[np.ndarray, np.ndarray, float, LandingTerm | None, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(1, N_P + 1) * CFG.dt_pred_s
    deck = 0.3 * np.sin(1.7 * t + rng.uniform(0, 6))
    landing: LandingTerm | None = None
    if landing_kind > 0:
        landing = LandingTerm(
            deck_z_ned_m=deck,
            tilt_sq_rad2=(0.3 * np.sin(3.0 * t + rng.uniform(0, 6))) ** 2,
            alpha_l=CFG.alpha_l,
            h_d_m=float(rng.uniform(0.3, 1.5)),
            w_envelope=CFG.w_touchdown_envelope if landing_kind == 2 else 0.0,
            deck_vz_ned_m_s=np.gradient(deck, CFG.dt_pred_s) if landing_kind == 2 else None,
            envelope_lag_s=0.15 if landing_kind == 2 else 0.0,
            alpha_contact=1e5 if landing_kind == 2 else 0.0,
            contact_height_m=CFG.gear_height_m,
        )
    # from 3 m above to just below the deck, at up to 3 m/s either way
    s0 = np.array([-rng.uniform(-0.1, 3.0), rng.uniform(-3.0, 3.0), rng.uniform(-5.0, 5.0)])
    ref = np.zeros(3 * N_P)
    ref[:N_P] = deck + 0.2
    ref[N_P : 2 * N_P] = np.gradient(deck, CFG.dt_pred_s)
    u = rng.normal(scale=input_scale, size=CFG.control_steps)
    return s0, ref, float(rng.normal(scale=5.0)), landing, u


def _assert_same(
    problem: AxisProblem,
    s0: np.ndarray,
    ref: np.ndarray,
    u0: float,
    landing: LandingTerm | None,
    u: np.ndarray,
) -> None:
    cost, grad_u, _ = problem.cost_grad(u, s0, ref, u0, landing)
    objective = whitened_objective(problem, s0, ref, u0, landing)
    w = objective.w_from_u(u)
    np.testing.assert_allclose(objective.u_from_w(w), u, rtol=1e-12, atol=1e-12)
    fused_cost, grad_w = objective.fun(w)
    assert abs(fused_cost - cost) <= 1e-9 * max(1.0, abs(cost)), f"J {fused_cost!r} vs {cost!r}"
    # dJ/dU = Rᵀ dJ/dw
    np.testing.assert_allclose(
        problem.r_upper.T @ grad_w, grad_u, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(grad_u).max())
    )
    assert objective.j1_min <= fused_cost + 1e-9 * abs(fused_cost), "J1_min must bound J from below"
    # the landing part: J2 + envelope = J - J1
    j1 = problem.cost_grad(u, s0, ref, u0)[0]
    assert abs(objective.landing_cost(w) - (cost - j1)) <= 1e-9 * max(1.0, abs(cost))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(min_value=0, max_value=2**32 - 1),
    landing_kind=st.integers(min_value=0, max_value=2),
    input_scale=st.sampled_from([0.5, 5.0, 40.0]),
)
def test_fused_objective_equals_cost_grad(seed: int, landing_kind: int, input_scale: float) -> None:
    """Value and gradient to 1e-9 with J2 on or off, with or without the envelope and the contact-tilt
    term, with soft limits
    and input bounds inactive (small inputs) or active (40 m/s³ jerks)."""
    _assert_same(SETUP.z, *_case(seed, landing_kind, input_scale))


def test_the_cases_exercise_every_term() -> None:
    """The random cases reach the soft limits, the input bounds, the envelope, a contact within the
    horizon and both branches of eq. 18 (else the equality test above could pass with a term missing)."""
    seen = dict.fromkeys(("soft", "bound", "envelope", "lag", "lower branch", "contact"), False)
    for seed in range(40):
        s0, _ref, _, landing, u = _case(seed, 2, 40.0 if seed % 2 else 5.0)
        assert landing is not None
        y = SETUP.z.lifted.rollout(s0, u)
        z_tilde = landing.deck_z_ned_m - y[:N_P]
        seen["soft"] |= bool(np.any(np.abs(y[N_P : 2 * N_P]) > CFG.v_max_z_m_s))
        seen["bound"] |= bool(np.any(np.abs(u) > CFG.jerk_max_z_m_s3))
        v_eff = y[N_P : 2 * N_P] - landing.envelope_lag_s * y[2 * N_P :]
        excess = v_eff - landing.envelope_speed_m_s() - CFG.touchdown_envelope_gain_1_s * z_tilde
        seen["envelope"] |= bool(np.any(excess > 0.0))
        seen["lag"] |= bool(np.any(np.abs(y[2 * N_P :]) > 1.0))  # the lag term moves the excess
        seen["lower branch"] |= bool(np.any(z_tilde < 0.15))
        # the contact term's value moves: the plan crosses the contact height within the horizon
        gear = z_tilde - CFG.gear_height_m
        seen["contact"] |= bool(gear[0] > 0.05 and np.any(gear < -0.05))
    assert all(seen.values()), seen


def test_j1_only_and_the_descend_start() -> None:
    """Without J2 the fused objective is J1, and w = -β is its closed-form minimiser (zero gradient
    when no soft limit is active), the "descend now" start of the z solve."""
    s0 = np.array([-0.4, 0.1, 0.0])
    ref = np.zeros(3 * N_P)
    objective = whitened_objective(SETUP.z, s0, ref, 0.0)
    u_star = SETUP.z.solve_unconstrained(s0, ref, 0.0)
    np.testing.assert_allclose(objective.u_from_w(-objective.beta), u_star, rtol=1e-9, atol=1e-9)
    cost, grad = objective.fun(-objective.beta)
    assert np.abs(grad).max() < 1e-9 * max(1.0, cost)
    assert abs(cost - objective.j1_min) < 1e-9 * max(1.0, cost)
    _assert_same(SETUP.z, s0, ref, 0.0, None, u_star)


def test_degenerate_weights_use_a_ridge_and_stay_exact() -> None:
    """Every weight zero: J1's Hessian is singular, a tiny ridge is added to factor it, and the
    fused objective subtracts it again, so it still equals cost_grad."""
    lifted = lift_axis(CFG.dt_pred_s, N_P, CFG.control_steps)
    zero = AxisWeights(
        w_pos=0.0, w_vel=0.0, w_acc=0.0, w_dinput=0.0, v_max=2.0, a_max=3.0, w_soft=1000.0, u_max=30.0
    )
    problem = axis_problem(lifted, zero)
    assert problem.ridge > 0.0
    assert problem.ridge == 1e-15  # the trace is zero
    rng = np.random.default_rng(3)
    u = rng.normal(scale=40.0, size=CFG.control_steps)
    s0, ref, u0, landing, _ = _case(5, 2, 1.0)
    _assert_same(problem, s0, ref, u0, landing, u)


def test_normal_weights_need_no_ridge() -> None:
    assert SETUP.z.ridge == 0.0
    assert SETUP.xy.ridge == 0.0
    assert build_setup(replace(CFG, w_djerk_z=0.0, w_vel_z=0.0, w_acc_z=0.0)).z.ridge == 0.0
