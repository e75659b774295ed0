"""UAV prediction model (paper eq. 13-15) and its lifted form over the horizon.

Per axis (x, y, z, heading) the state is ``s = [p, v, a]`` and the input the jerk ``u``:
``s_{k+1} = D' s_k + E' u_k`` (eq. 14-15), and for the whole drone ``D = I4 ⊗ D'``, ``E = I4 ⊗ E'``.

Over the horizon (eq. 16) the M_c free inputs ``U = [u_1 .. u_Mc]`` drive M_p steps, the input being
held at ``u_Mc`` after step M_c. Every predicted position, velocity and acceleration is then affine
in the initial state and U: ``Y = Psi @ s0 + G @ U`` with the rows of Y stacked as
``[p_1..p_Mp, v_1..v_Mp, a_1..a_Mp]``; these matrices are built once per configuration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.control.errors import ControlConfigError

__all__ = ["LiftedAxis", "axis_matrices", "lift_axis", "uav_model_matrices"]

FloatArray = npt.NDArray[np.float64]


def axis_matrices(dt_s: float) -> tuple[FloatArray, FloatArray]:
    """D' (3, 3) and E' (3, 1) of eq. 14-15 for one axis, step ``dt_s`` seconds."""
    if not dt_s > 0.0:
        raise ControlConfigError(f"the prediction step must be > 0 s, got {dt_s!r}")
    d = np.array([[1.0, dt_s, dt_s**2 / 2.0], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])
    e = np.array([[dt_s**3 / 6.0], [dt_s**2 / 2.0], [dt_s]])
    return d, e


def uav_model_matrices(dt_s: float) -> tuple[FloatArray, FloatArray]:
    """D (12, 12) = I4 ⊗ D' and E (12, 4) = I4 ⊗ E' of eq. 13-15; state order x, y, z, heading."""
    d, e = axis_matrices(dt_s)
    return (
        np.asarray(np.kron(np.eye(4), d), dtype=np.float64),
        np.asarray(np.kron(np.eye(4), e), dtype=np.float64),
    )


@dataclass(frozen=True, kw_only=True, eq=False)
class LiftedAxis:
    """The horizon of one axis as affine maps of (s0, U).

    ``psi``: (3*M_p, 3) response to s0; ``g``: (3*M_p, M_c) response to U; rows stacked as positions,
    velocities, accelerations at steps 1..M_p. ``diff``: (M_c, M_c) first-difference matrix L with
    ``h = L @ U - e1 * u0`` (eq. 16's h_m; h_m = 0 after M_c since the input is held).
    """

    dt_s: float
    horizon_steps: int
    control_steps: int
    psi: FloatArray
    g: FloatArray
    diff: FloatArray

    @property
    def pos(self) -> slice:
        return slice(0, self.horizon_steps)

    @property
    def vel(self) -> slice:
        return slice(self.horizon_steps, 2 * self.horizon_steps)

    @property
    def acc(self) -> slice:
        return slice(2 * self.horizon_steps, 3 * self.horizon_steps)

    def rollout(self, s0: FloatArray, u: FloatArray) -> FloatArray:
        """Stacked (3*M_p,) positions, velocities, accelerations for s0 (3,) and U (M_c,)."""
        return np.asarray(self.psi @ s0 + self.g @ u, dtype=np.float64)

    def state_at(self, step: int, s0: FloatArray, u: FloatArray) -> FloatArray:
        """The predicted state [p, v, a] (3,) after ``step`` (1..M_p) model steps."""
        if not 1 <= step <= self.horizon_steps:
            raise ControlConfigError(f"step must be in 1..{self.horizon_steps}, got {step}")
        rows = [step - 1, self.horizon_steps + step - 1, 2 * self.horizon_steps + step - 1]
        return np.asarray(self.psi[rows] @ s0 + self.g[rows] @ u, dtype=np.float64)


def lift_axis(dt_s: float, horizon_steps: int, control_steps: int) -> LiftedAxis:
    """Build the lifted matrices of one axis by stepping eq. 13 (done once per configuration)."""
    if not 1 <= control_steps <= horizon_steps:
        raise ControlConfigError(f"need 1 <= M_c <= M_p, got M_c={control_steps}, M_p={horizon_steps}")
    d, e = axis_matrices(dt_s)
    n_p, n_c = horizon_steps, control_steps
    # input step m (1-based) uses U[min(m, M_c) - 1]
    sel = np.zeros((n_p, n_c))
    sel[np.arange(n_p), np.minimum(np.arange(n_p), n_c - 1)] = 1.0
    psi = np.zeros((3 * n_p, 3))
    g = np.zeros((3 * n_p, n_c))
    s_free = np.eye(3)
    s_forced = np.zeros((3, n_c))
    for m in range(n_p):
        s_free = d @ s_free
        s_forced = d @ s_forced + e @ sel[m : m + 1]
        for k in range(3):
            psi[k * n_p + m] = s_free[k]
            g[k * n_p + m] = s_forced[k]
    diff = np.eye(n_c) - np.eye(n_c, k=-1)
    return LiftedAxis(dt_s=dt_s, horizon_steps=n_p, control_steps=n_c, psi=psi, g=g, diff=diff)
