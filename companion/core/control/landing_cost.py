"""The landing cost J2 (paper eq. 17-18), in the continuous reading this project uses.

Eq. 18 as printed is discontinuous at z̃ = 0.16 m and almost zero above it. We read it as a plateau
of height one between the deck barrier and the waiting height (see shared/DESIGN.md)::

    f(z̃) = sig((h_d - z̃)/0.15)   above the switch,     f(z̃) = sig((z̃ - 0.1)/0.01)   below it,

sig(s) = 1/(1 + e^-s). DESIGN.md switches at z̃ = 0.16 m, where the two branches differ by ~6e-4 (for
h_d = 1.1 m). We switch where the branches meet instead, which makes f exactly continuous and
changes nothing else: since sig is increasing, f = sig(min((h_d - z̃)/0.15, (z̃ - 0.1)/0.01)); the
branches meet at z̃_s = (0.01·h_d + 0.15·0.1)/0.16 = 0.1625 m for h_d = 1.1 m. f ≈ 1 on the plateau
(0.1 m < z̃ < h_d: being there while the deck is tilted is expensive), falls to 0.5 at h_d and
towards 0 above (the waiting region), and to 0 at the deck (the touchdown is free).

J2 = alpha_L Σ_m f(z̃_m)·(b4,m² + b5,m²) (eq. 16-17), z̃ the height above the predicted deck.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.special import expit

__all__ = [
    "BARRIER_CENTER_M",
    "BARRIER_WIDTH_M",
    "UPPER_WIDTH_M",
    "branch_coefficients",
    "contact_cost",
    "landing_f",
    "switch_height_m",
]

FloatArray = npt.NDArray[np.float64]

UPPER_WIDTH_M = 0.15  # eq. 18, upper sigmoid scale
BARRIER_CENTER_M = 0.1  # eq. 18, lower sigmoid centre
BARRIER_WIDTH_M = 0.01  # eq. 18, lower sigmoid scale


def switch_height_m(h_d_m: float) -> float:
    """The height where the two branches of eq. 18 meet (0.1625 m for h_d = 1.1 m)."""
    return (BARRIER_WIDTH_M * h_d_m + UPPER_WIDTH_M * BARRIER_CENTER_M) / (UPPER_WIDTH_M + BARRIER_WIDTH_M)


def branch_coefficients(h_d_m: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """The two sigmoid arguments of eq. 18 as affine maps of z̃: ((slope, intercept) upper, lower).

    s_upper = (h_d - z̃)/0.15 and s_lower = (z̃ - 0.1)/0.01, slopes in 1/m; f = sig(min(s_upper, s_lower)).
    :func:`landing_f` and the z solve's fused objective both use these, so they cannot drift apart.
    """
    upper = (-1.0 / UPPER_WIDTH_M, h_d_m / UPPER_WIDTH_M)
    lower = (1.0 / BARRIER_WIDTH_M, -BARRIER_CENTER_M / BARRIER_WIDTH_M)
    return upper, lower


def landing_f(z_tilde_m: FloatArray, h_d_m: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """f(z̃) of eq. 18 (continuous reading) and its first and second derivatives in z̃.

    ``z_tilde_m``: heights above the deck, any shape, metres. Returns (f, df/dz̃ [1/m], d²f/dz̃² [1/m²]),
    each shaped like the input. At the switch height f has a small kink (the one-sided slopes are
    -0.013 and +0.19 1/m for h_d = 1.1 m); the returned slope there is the upper branch's.
    """
    z = np.asarray(z_tilde_m, dtype=np.float64)
    (slope_u, icpt_u), (slope_l, icpt_l) = branch_coefficients(h_d_m)
    upper = z * slope_u + icpt_u
    lower = z * slope_l + icpt_l
    use_upper = upper <= lower
    ds = np.where(use_upper, slope_u, slope_l)
    f = np.asarray(expit(np.minimum(upper, lower)), dtype=np.float64)
    df_ds = f * (1.0 - f)
    d2f_ds2 = df_ds * (1.0 - 2.0 * f)
    return f, df_ds * ds, d2f_ds2 * ds * ds


CONTACT_ACTIVE_S = 20.0  # a plan whose s_c stays above this never nears the deck: J_c = 0 (to ~1e-8 tau)


def contact_cost(s_c: FloatArray, d: FloatArray, tau0: float) -> tuple[float, FloatArray | None]:
    """The contact-tilt term (our addition to the paper) and its derivative in ``s_c``.

    ``s_c``: (M_p,) = (z̃_m - contact)/width, the gear's scaled height above the deck. With the lowest
    height reached so far S_m = min_(j<=m) s_j, P_m = sig(S_m) is the smooth indicator that the gear
    has not met the deck by step m: P_(m-1) - P_m >= 0 weights the step where the plan first reaches
    the deck, whatever its descent rate, and a plan that dips and climbs again gains nothing. (A
    product of per-step sigmoids would count a slow descent's contact several steps early; a smooth
    running minimum costs twice the time per evaluation and landed the same in the numerical
    benchmark.) With tau the weighted tilt² per step, J_c = Σ_m tau_m (P_(m-1) - P_m) = tau_0 +
    Σ_m d_m P_m (summed by parts; ``d`` and ``tau0`` from :meth:`LandingTerm.contact_weights`),
    0 for a plan that stays above the deck. Returns (J_c, dJ_c/ds_c (M_p,)): step m's d_m sig'(S_m)
    goes to the step that set its running minimum (a kink where the minimum changes hands, as in a
    max()). A plan whose gear stays above ``CONTACT_ACTIVE_S`` widths (0.4 m at 0.02 m) gives (0, None):
    the terms telescope to zero (the waiting plans, most of the solver's evaluations).
    """
    if float(s_c.min()) > CONTACT_ACTIVE_S:
        return 0.0, None
    low = np.minimum.accumulate(s_c)
    p = expit(low)
    dp = d * p
    weights = dp - dp * p
    sets_min = s_c <= low
    if sets_min.all():  # a plan going only down: every step sets its own minimum
        return tau0 + float(dp.sum()), weights
    setter = np.maximum.accumulate(np.where(sets_min, np.arange(s_c.shape[0]), 0))
    grad = np.bincount(setter, weights=weights, minlength=s_c.shape[0])
    return tau0 + float(dp.sum()), np.asarray(grad, dtype=np.float64)
