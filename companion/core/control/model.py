"""UAV prediction model (paper eq. 13-15) and its lifted form over the horizon.

Per axis (x, y, z, heading) the state is ``s = [p, v, a]`` and the input the jerk ``u``:
``s_{k+1} = D' s_k + E' u_k`` (eq. 14-15), and for the whole drone ``D = I4 ⊗ D'``, ``E = I4 ⊗ E'``.

Over the horizon (eq. 16) the M_c free inputs ``U = [u_1 .. u_Mc]`` drive M_p steps, the input being
held at ``u_Mc`` after step M_c. Every predicted position, velocity and acceleration is then affine
in the initial state and U: ``Y = Psi @ s0 + G @ U`` with the rows of Y stacked as
``[p_1..p_Mp, v_1..v_Mp, a_1..a_Mp]``; these matrices are built once per configuration.

With an autopilot lag τ > 0 (:func:`lift_axis` ``lag_s``; our addition, not in the paper) the axis'
state is ``s = [p, w, v_c, a_c]``: the triple integrator of eq. 14-15 describes the *commanded*
velocity v_c (the setpoint) and its derivative a_c, and the vehicle's velocity w follows the command
as a first-order lag, ``ẇ = (v_c - w)/τ``, ``ṗ = w`` (discretised exactly, the jerk held over each
step). The stacked rows are then the vehicle's own position, velocity and acceleration
``(v_c - w)/τ``, so every cost (J1, J2, the limits, the touchdown envelope) is charged on what the
vehicle will do rather than on what it is told; :attr:`LiftedAxis.cmd_psi` / ``cmd_g`` give the
commanded velocities and accelerations the setpoint is taken from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from companion.core.control.errors import ControlConfigError

__all__ = ["LiftedAxis", "axis_matrices", "lagged_axis_matrices", "lift_axis", "uav_model_matrices"]

FloatArray = npt.NDArray[np.float64]


def axis_matrices(dt_s: float) -> tuple[FloatArray, FloatArray]:
    """D' (3, 3) and E' (3, 1) of eq. 14-15 for one axis, step ``dt_s`` seconds."""
    if not dt_s > 0.0:
        raise ControlConfigError(f"the prediction step must be > 0 s, got {dt_s!r}")
    d = np.array([[1.0, dt_s, dt_s**2 / 2.0], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])
    e = np.array([[dt_s**3 / 6.0], [dt_s**2 / 2.0], [dt_s]])
    return d, e


def lagged_axis_matrices(dt_s: float, lag_s: float) -> tuple[FloatArray, FloatArray]:
    """(4, 4) and (4, 1) step matrices of the lagged axis ``[p, w, v_c, a_c]`` (module docstring):
    the exact discretisation of ṗ = w, ẇ = (v_c - w)/τ, v̇_c = a_c, ȧ_c = u with u held over ``dt_s``."""
    if not dt_s > 0.0:
        raise ControlConfigError(f"the prediction step must be > 0 s, got {dt_s!r}")
    if not lag_s > 0.0:
        raise ControlConfigError(f"the autopilot lag must be > 0 s, got {lag_s!r}")
    cont = np.zeros((5, 5))  # [A B; 0 0] for the state and the held input
    cont[0, 1] = 1.0
    cont[1, 1] = -1.0 / lag_s
    cont[1, 2] = 1.0 / lag_s
    cont[2, 3] = 1.0
    cont[3, 4] = 1.0
    disc = scipy.linalg.expm(cont * dt_s)
    return np.asarray(disc[:4, :4], dtype=np.float64), np.asarray(disc[:4, 4:5], dtype=np.float64)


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

    ``psi``: (3*M_p, n) response to s0 (n = 3 states, or 4 with a lag); ``g``: (3*M_p, M_c) response
    to U; rows stacked as positions, velocities, accelerations at steps 1..M_p. ``diff``: (M_c, M_c)
    first-difference matrix L with ``h = L @ U - e1 * u0`` (eq. 16's h_m; h_m = 0 after M_c since the
    input is held). ``cmd_psi`` (2*M_p, n) and ``cmd_g`` (2*M_p, M_c): the commanded velocities and
    accelerations at steps 1..M_p; without a lag (``lag_s`` = 0) they are the velocity and
    acceleration rows themselves.
    """

    dt_s: float
    horizon_steps: int
    control_steps: int
    psi: FloatArray
    g: FloatArray
    diff: FloatArray
    cmd_psi: FloatArray
    cmd_g: FloatArray
    lag_s: float = 0.0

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

    def command(self, s0: FloatArray, u: FloatArray) -> FloatArray:
        """Stacked (2*M_p,) commanded velocities and accelerations for s0 and U (M_c,)."""
        return np.asarray(self.cmd_psi @ s0 + self.cmd_g @ u, dtype=np.float64)

    def state_at(self, step: int, s0: FloatArray, u: FloatArray) -> FloatArray:
        """The predicted [p, v, a] (3,) after ``step`` (1..M_p) model steps (the vehicle's, with a lag)."""
        if not 1 <= step <= self.horizon_steps:
            raise ControlConfigError(f"step must be in 1..{self.horizon_steps}, got {step}")
        rows = [step - 1, self.horizon_steps + step - 1, 2 * self.horizon_steps + step - 1]
        return np.asarray(self.psi[rows] @ s0 + self.g[rows] @ u, dtype=np.float64)


def lift_axis(dt_s: float, horizon_steps: int, control_steps: int, lag_s: float = 0.0) -> LiftedAxis:
    """Build the lifted matrices of one axis by stepping eq. 13 (done once per configuration); with
    ``lag_s`` > 0 the lagged axis of the module docstring."""
    if not 1 <= control_steps <= horizon_steps:
        raise ControlConfigError(f"need 1 <= M_c <= M_p, got M_c={control_steps}, M_p={horizon_steps}")
    if lag_s < 0.0:
        raise ControlConfigError(f"the autopilot lag must be >= 0 s, got {lag_s!r}")
    d, e = axis_matrices(dt_s) if lag_s == 0.0 else lagged_axis_matrices(dt_s, lag_s)
    n = d.shape[0]
    # rows of the state giving (position, velocity, acceleration) and (command velocity, acceleration)
    if lag_s == 0.0:
        out = np.eye(3)
        cmd = out[1:]
    else:
        out = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, -1.0 / lag_s, 1.0 / lag_s, 0.0]])
        cmd = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    n_p, n_c = horizon_steps, control_steps
    # input step m (1-based) uses U[min(m, M_c) - 1]
    sel = np.zeros((n_p, n_c))
    sel[np.arange(n_p), np.minimum(np.arange(n_p), n_c - 1)] = 1.0
    psi = np.zeros((3 * n_p, n))
    g = np.zeros((3 * n_p, n_c))
    cmd_psi = np.zeros((2 * n_p, n))
    cmd_g = np.zeros((2 * n_p, n_c))
    s_free = np.eye(n)
    s_forced = np.zeros((n, n_c))
    for m in range(n_p):
        s_free = d @ s_free
        s_forced = d @ s_forced + e @ sel[m : m + 1]
        for k in range(3):
            psi[k * n_p + m] = out[k] @ s_free
            g[k * n_p + m] = out[k] @ s_forced
        for k in range(2):
            cmd_psi[k * n_p + m] = cmd[k] @ s_free
            cmd_g[k * n_p + m] = cmd[k] @ s_forced
    diff = np.eye(n_c) - np.eye(n_c, k=-1)
    return LiftedAxis(
        dt_s=dt_s,
        horizon_steps=n_p,
        control_steps=n_c,
        psi=psi,
        g=g,
        diff=diff,
        cmd_psi=cmd_psi,
        cmd_g=cmd_g,
        lag_s=lag_s,
    )
