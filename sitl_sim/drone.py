"""The quadrotor: rigid-body translation, first-order attitude, drag; and PX4's velocity controller.

Everything is scalar float arithmetic (no small numpy arrays): one physics step must cost a few
microseconds for lockstep campaigns to run hundreds of times faster than real time.

Velocity controller (PX4 ``PositionControl`` in spirit): acceleration set point
a_sp = K_p (v_sp - v) + K_i integral(v_sp - v), the P part limited horizontally to MPC_ACC_HOR, the sum
vertically to [-MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX]; thrust vector T = m (a_sp - g), its tilt limited to
MPC_TILTMAX_AIR by shrinking the horizontal part; roll/pitch set points follow from T and the heading.
The horizontal integrator winds up against the tilt limit only (tracking anti-windup), so it can hold
the drag of a strong wind: freezing it whenever the P part met MPC_ACC_HOR left a drone blown off
station at 12 m/s unable ever to build the lean it needed.
Plant: attitude follows its set point with time constant ``attitude_tau_s``; acceleration
a = -(|T|/m) z_body + g - (k_q |v_air| + k_l) v_air / m, v_air = v - wind; semi-implicit Euler.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.config.sections.sim import SimConfig

__all__ = [
    "GRAVITY_M_S2",
    "AttitudeCommand",
    "DroneState",
    "VelocityController",
    "WindLimits",
    "step_drone",
    "wind_limits",
]

GRAVITY_M_S2 = 9.80665


@dataclass(slots=True)
class DroneState:
    """Mutable physics state of the drone (NED world frame, FRD body, Z-Y-X Euler angles)."""

    n_m: float = 0.0
    e_m: float = 0.0
    d_m: float = 0.0
    vn_m_s: float = 0.0
    ve_m_s: float = 0.0
    vd_m_s: float = 0.0
    an_m_s2: float = 0.0
    ae_m_s2: float = 0.0
    ad_m_s2: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    roll_rate_rad_s: float = 0.0
    pitch_rate_rad_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    thrust_n: float = 0.0


@dataclass(frozen=True, kw_only=True, slots=True)
class WindLimits:
    """What a steady wind asks of the drone (:func:`wind_limits`)."""

    wind_m_s: float
    drag_m_s2: float  # drag of the wind on the drone at zero ground speed, per unit mass
    trim_tilt_rad: float  # lean that holds it
    trim_thrust_ratio: float  # thrust then, over the maximum
    margin_m_s2: float  # horizontal acceleration left for manoeuvring within MPC_TILTMAX_AIR and thrust
    max_wind_m_s: float  # the strongest steady wind the drone can hold station in at all


def wind_limits(cfg: SimConfig, wind_m_s: float) -> WindLimits:
    """The drag of a steady ``wind_m_s`` on the drone, the lean and thrust holding it, what is left of
    the tilt (MPC_TILTMAX_AIR) and thrust (thrust_to_weight) limits, and the strongest holdable wind."""
    m = cfg.mass_kg

    def drag(v: float) -> float:
        return (cfg.drag_quadratic_n_s2_m2 * v * v + cfg.drag_linear_n_s_m * v) / m

    a_tilt = GRAVITY_M_S2 * math.tan(cfg.mpc_tiltmax_air_rad)
    a_thrust = GRAVITY_M_S2 * math.sqrt(max(cfg.thrust_to_weight**2 - 1.0, 0.0))
    a_max = min(a_tilt, a_thrust)
    d = drag(wind_m_s)
    qa, qb = cfg.drag_quadratic_n_s2_m2 / m, cfg.drag_linear_n_s_m / m
    v_max = a_max / qb if qa == 0.0 else (-qb + math.sqrt(qb * qb + 4.0 * qa * a_max)) / (2.0 * qa)
    return WindLimits(
        wind_m_s=wind_m_s,
        drag_m_s2=d,
        trim_tilt_rad=math.atan2(d, GRAVITY_M_S2),
        trim_thrust_ratio=math.hypot(d, GRAVITY_M_S2) / (cfg.thrust_to_weight * GRAVITY_M_S2),
        margin_m_s2=a_max - d,
        max_wind_m_s=v_max,
    )


@dataclass(frozen=True, slots=True)
class AttitudeCommand:
    """What the velocity controller asks of the attitude loop and the motors."""

    roll_rad: float
    pitch_rad: float
    yaw_rate_rad_s: float
    thrust_n: float


class VelocityController:
    """PX4-like velocity -> acceleration -> thrust-vector controller with integrators and limits."""

    __slots__ = (
        "_cfg",
        "_mass_kg",
        "_max_thrust_n",
        "_tan_tilt",
        "i_d",
        "i_e",
        "i_n",
        "sat_acc_hor",
        "sat_thrust",
        "sat_tilt",
    )

    def __init__(self, cfg: SimConfig) -> None:
        self._cfg = cfg
        self._mass_kg = cfg.mass_kg
        self._max_thrust_n = cfg.thrust_to_weight * cfg.mass_kg * GRAVITY_M_S2
        self._tan_tilt = math.tan(cfg.mpc_tiltmax_air_rad)
        self.i_n = 0.0
        self.i_e = 0.0
        self.i_d = 0.0
        # which limit the last update met (diagnostics: MPC_ACC_HOR, MPC_TILTMAX_AIR, full thrust)
        self.sat_acc_hor = False
        self.sat_tilt = False
        self.sat_thrust = False

    def reset(self) -> None:
        """Forget the integrators (PX4 does this on the ground)."""
        self.i_n = self.i_e = self.i_d = 0.0

    def trim(self, s: DroneState, wind_n: float, wind_e: float) -> None:
        """Start in trim: the integrators holding the drag of a steady horizontal wind at zero ground
        speed, and the attitude leaning into it (a drone that has been hovering in this wind)."""
        c = self._cfg
        k = (c.drag_quadratic_n_s2_m2 * math.hypot(wind_n, wind_e) + c.drag_linear_n_s_m) / self._mass_kg
        self.i_n, self.i_e = -k * wind_n, -k * wind_e
        cmd = self.update(s, s.vn_m_s, s.ve_m_s, s.vd_m_s, 0.0, 0.0)
        s.roll_rad, s.pitch_rad = cmd.roll_rad, cmd.pitch_rad

    def limit_velocity(self, vn: float, ve: float, vd: float) -> tuple[float, float, float]:
        """Clamp a velocity set point to MPC_XY_VEL_MAX and MPC_Z_VEL_MAX_UP/_DN."""
        c = self._cfg
        h = math.hypot(vn, ve)
        if h > c.mpc_xy_vel_max_m_s:
            k = c.mpc_xy_vel_max_m_s / h
            vn, ve = vn * k, ve * k
        vd = min(max(vd, -c.mpc_z_vel_max_up_m_s), c.mpc_z_vel_max_dn_m_s)
        return vn, ve, vd

    def update(
        self, s: DroneState, vn_sp: float, ve_sp: float, vd_sp: float, yaw_rate_sp: float, dt_s: float
    ) -> AttitudeCommand:
        """One controller step towards the (already limited) velocity set point."""
        c = self._cfg
        en, ee, ed = vn_sp - s.vn_m_s, ve_sp - s.ve_m_s, vd_sp - s.vd_m_s
        # MPC_ACC_HOR bounds the manoeuvre (the P term); the integrator's wind and drag compensation
        # comes on top, bounded by the tilt limit below, as in PX4 where the tilt is the hard bound.
        pn, pe = c.mpc_xy_vel_p_acc * en, c.mpc_xy_vel_p_acc * ee
        ph = math.hypot(pn, pe)
        sat_xy = ph > c.mpc_acc_hor_m_s2
        if sat_xy:
            k = c.mpc_acc_hor_m_s2 / ph
            pn, pe = pn * k, pe * k
        an, ae = pn + self.i_n, pe + self.i_e
        ad = c.mpc_z_vel_p_acc * ed + self.i_d
        sat_z = not (-c.mpc_acc_up_max_m_s2 <= ad <= c.mpc_acc_down_max_m_s2)
        ad = min(max(ad, -c.mpc_acc_up_max_m_s2), c.mpc_acc_down_max_m_s2)
        if not sat_z:
            self.i_d += c.mpc_z_vel_i_acc * ed * dt_s
        m = self._mass_kg
        tn, te, td = m * an, m * ae, m * (ad - GRAVITY_M_S2)
        td = min(td, -0.1 * m * GRAVITY_M_S2)  # always keep some upward thrust in the air
        th = math.hypot(tn, te)
        th_max = -td * self._tan_tilt
        self.sat_tilt = th > th_max
        if self.sat_tilt:
            k = th_max / th
            tn, te = tn * k, te * k
        # Tracking anti-windup against the tilt limit only (the hard bound, as in PX4): the integrator
        # learns the wind's drag while the P part is held to MPC_ACC_HOR, and is pulled back by
        # (2 / K_p) x the acceleration the tilt limit cut off.
        arw = 2.0 / c.mpc_xy_vel_p_acc
        cut_n, cut_e = an - tn / m, ae - te / m
        self.i_n += c.mpc_xy_vel_i_acc * (en - arw * cut_n) * dt_s
        self.i_e += c.mpc_xy_vel_i_acc * (ee - arw * cut_e) * dt_s
        mag = math.sqrt(tn * tn + te * te + td * td)
        self.sat_thrust = mag > self._max_thrust_n
        self.sat_acc_hor = sat_xy
        mag = min(mag, self._max_thrust_n)
        cy, sy = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        tx = cy * tn + sy * te  # heading frame
        ty = -sy * tn + cy * te
        norm = math.sqrt(tn * tn + te * te + td * td)
        roll = math.asin(max(-1.0, min(1.0, ty / norm)))
        pitch = math.atan2(-tx, -td)
        yaw_rate = max(-c.mpc_yawrauto_max_rad_s, min(c.mpc_yawrauto_max_rad_s, yaw_rate_sp))
        return AttitudeCommand(roll_rad=roll, pitch_rad=pitch, yaw_rate_rad_s=yaw_rate, thrust_n=mag)


def step_drone(
    s: DroneState,
    cmd: AttitudeCommand,
    wind_n: float,
    wind_e: float,
    wind_d: float,
    dt_s: float,
    cfg: SimConfig,
) -> None:
    """Advance the free-flying drone by ``dt_s`` under ``cmd`` in the given wind (in place)."""
    a_att = 1.0 - math.exp(-dt_s / cfg.attitude_tau_s)
    a_yaw = 1.0 - math.exp(-dt_s / cfg.yaw_rate_tau_s)
    d_roll = (cmd.roll_rad - s.roll_rad) * a_att
    d_pitch = (cmd.pitch_rad - s.pitch_rad) * a_att
    s.roll_rad += d_roll
    s.pitch_rad += d_pitch
    s.roll_rate_rad_s = d_roll / dt_s
    s.pitch_rate_rad_s = d_pitch / dt_s
    s.yaw_rate_rad_s += (cmd.yaw_rate_rad_s - s.yaw_rate_rad_s) * a_yaw
    s.yaw_rad = (s.yaw_rad + s.yaw_rate_rad_s * dt_s + math.pi) % (2.0 * math.pi) - math.pi
    s.thrust_n = cmd.thrust_n
    cr, sr = math.cos(s.roll_rad), math.sin(s.roll_rad)
    cp, sp = math.cos(s.pitch_rad), math.sin(s.pitch_rad)
    cy, sy = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
    zn = cy * sp * cr + sy * sr  # body z axis (down) in NED
    ze = sy * sp * cr - cy * sr
    zd = cp * cr
    m = cfg.mass_kg
    un, ue, ud = s.vn_m_s - wind_n, s.ve_m_s - wind_e, s.vd_m_s - wind_d
    speed = math.sqrt(un * un + ue * ue + ud * ud)
    k = (cfg.drag_quadratic_n_s2_m2 * speed + cfg.drag_linear_n_s_m) / m
    f = cmd.thrust_n / m
    s.an_m_s2 = -f * zn - k * un
    s.ae_m_s2 = -f * ze - k * ue
    s.ad_m_s2 = -f * zd + GRAVITY_M_S2 - k * ud
    s.vn_m_s += s.an_m_s2 * dt_s
    s.ve_m_s += s.ae_m_s2 * dt_s
    s.vd_m_s += s.ad_m_s2 * dt_s
    s.n_m += s.vn_m_s * dt_s
    s.e_m += s.ve_m_s * dt_s
    s.d_m += s.vd_m_s * dt_s
