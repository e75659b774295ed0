"""[control]: the MPC-NE controller (paper sec. III-B..D)."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["ControlConfig"]


@dataclass(frozen=True, kw_only=True)
class ControlConfig:
    rate_hz: float = param(20.0, unit="Hz", min=1.0, max=100.0, description="MPC iteration rate")
    budget_s: float = param(
        0.05, unit="s", min=0.001, max=1.0, description="Hard compute budget of one MPC iteration"
    )
    dt_pred_s: float = param(
        0.01, unit="s", min=0.001, max=0.1, description="Prediction step of the UAV model (eq. 14-15)"
    )
    horizon_steps: int = param(100, unit="-", min=10, max=1000, description="Prediction horizon M_p (eq. 16)")
    control_steps: int = param(
        40, unit="-", min=1, max=1000, description="Control horizon M_c: free inputs (eq. 16)"
    )
    alpha_l: float = param(
        1200.0, unit="1/rad^2", min=0.0, max=1e6, description="Weight of the landing cost J2 (eq. 16)"
    )
    h_d_m: float = param(
        1.1, unit="m", min=0.2, max=10.0, description="Waiting height of the landing barrier (eq. 18)"
    )
