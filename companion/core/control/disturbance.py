"""Wind-disturbance observer, the feed-forward it offers the velocity set point, and the yaw policy.

Two horizontal accelerations are estimated from telemetry alone (NED, m/s^2), each low-passed with
time constant ``wind.observer_tau_s``. The acceleration is the difference of successive velocities
(LOCAL_POSITION_NED carries none), so the observer runs on whatever rate it is called at (the control
tick's 20 Hz):

``drag``: what the air does to the drone, from attitude and acceleration. In level-height flight the
    thrust's vertical part carries the weight, so the specific thrust is f = (g - a_d) / z_d and its
    horizontal part -f (z_n, z_e) (z = the body's down axis in NED); drag = a_h + f (z_n, z_e). It points
    downwind; its size grows with the wind (about 3.5 m/s^2 at 12 m/s on the default 4 kg drone).
``residual``: what the autopilot's velocity loop has not yet rejected. The loop is modelled as
    a_h = sat(K_p (v_sp - v)) + r, where K_p is MPC_XY_VEL_P_ACC, sat the MPC_ACC_HOR cap and r everything
    else (its integrator plus the disturbance); r -> 0 once the integrator holds the wind, and a gust
    shows in r before the integrator (time constant K_p / K_i, ~4.5 s with PX4's defaults) catches up.

Feed-forward: adding -r / K_p to the velocity set point makes the loop's P term cancel r at once
(offset-free tracking of the plan's velocity while the integrator catches up), capped at
``wind.feed_forward_max_m_s``. The residual is computed against the set point actually sent, feed-forward
included, so the compensation does not feed on itself.

Yaw policy: nose into the observed drag (the camera's long image axis along the wind, the axis the
drone leans on) once the drag exceeds ``wind.yaw_min_drag_m_s2``; the heading rate is proportional
to the heading error and capped.

Upwind hold: the camera looks along the body's down axis, which a drone holding against the wind
tilts downwind; in level flight its horizontal part over its vertical one is drag / g. From height h a
drone directly over the pad sees it h x drag / g from the axis's ground point, at the trim lean of
15 m/s (about 30 deg) near the long image edge (34 deg half field of view), and a gust's extra lean
takes it out of view. Holding h x drag / g upwind of the pad puts the pad on the axis at the trim
lean, with the whole half field of view as margin for the gusts; the point, from the drag's slow
mean, stays put through them, and closes on the pad as the drone descends.

Gusts: the drag's slow mean (``wind.lull_tau_s``) is the wind the drone has settled into; drag above it
by more than ``wind.lull_gust_fraction`` is a gust (:func:`in_gust`), in which ``wind.lull_gate`` holds
the final descent off until the lull.

Gales: the drag's gale mean (``wind.gale_tau_s``, a minute: a running average over the flight until
then) is the wind's strength, steady enough to tell a 15 m/s gale from a gusty 12 m/s wind, which the
slow mean cannot: Dryden turbulence near the deck has an intensity of about 20 % of the mean wind and a
time constant of about 2 s, so a 15 s mean of the drag (which grows with the square of the airspeed)
still wanders by some 20 %, a minute's mean by about half that. :func:`in_gale` is the test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from companion.config.sections.wind import WindConfig
from companion.core.records import UavState

__all__ = [
    "GRAVITY_M_S2",
    "WindEstimate",
    "drift_allowance_m",
    "feed_forward_m_s",
    "heading_into_wind_rad",
    "in_gale",
    "in_gust",
    "observe_disturbance",
    "upwind_hold_ne_m",
    "yaw_rate_into_wind_rad_s",
]

GRAVITY_M_S2 = 9.80665
_MIN_VERTICAL = 0.3  # body down axis more than ~73 deg from vertical: the thrust model is meaningless
_MAX_GAP_S = 0.5  # telemetry older than this apart restarts the filters


@dataclass(frozen=True, kw_only=True, slots=True)
class WindEstimate:
    """The observer's state at ``t_s``: filtered ``drag`` and ``residual`` (NED north, east; m/s^2), the
    velocity then (for the next difference), the horizontal velocity set point last sent (what the
    residual is measured against), the drag's slow mean (``wind.lull_tau_s``, the wind a gust is
    measured against) and its gale mean (``wind.gale_tau_s``, the wind's strength), over
    ``drag_observed_s`` of drag samples."""

    t_s: float
    vel_ned_m_s: tuple[float, float, float]
    drag_ned_m_s2: tuple[float, float] = (0.0, 0.0)
    residual_ned_m_s2: tuple[float, float] = (0.0, 0.0)
    last_setpoint_ne_m_s: tuple[float, float] | None = None
    drag_mean_ned_m_s2: tuple[float, float] = (0.0, 0.0)
    drag_observed_s: float = 0.0
    drag_gale_mean_ned_m_s2: tuple[float, float] = (0.0, 0.0)

    @property
    def drag_m_s2(self) -> float:
        return math.hypot(*self.drag_ned_m_s2)

    @property
    def drag_mean_m_s2(self) -> float:
        """The magnitude of the drag's slow mean (``wind.lull_tau_s``)."""
        return math.hypot(*self.drag_mean_ned_m_s2)

    @property
    def drag_gale_mean_m_s2(self) -> float:
        """The magnitude of the drag's gale mean (``wind.gale_tau_s``)."""
        return math.hypot(*self.drag_gale_mean_ned_m_s2)

    @property
    def gust_fraction(self) -> float:
        """How far the drag exceeds its slow mean (``wind.lull_tau_s``), as a share of the mean; 0 in
        still air or while the drag is below its mean."""
        mean = self.drag_mean_m_s2
        if not mean > 0.0:
            return 0.0
        return max(0.0, self.drag_m_s2 / mean - 1.0)


def _drag_sample(uav: UavState, acc: tuple[float, float, float]) -> tuple[float, float] | None:
    cr, sr = math.cos(uav.roll_rad), math.sin(uav.roll_rad)
    cp, sp = math.cos(uav.pitch_rad), math.sin(uav.pitch_rad)
    cy, sy = math.cos(uav.yaw_rad), math.sin(uav.yaw_rad)
    zn, ze, zd = cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr
    if zd < _MIN_VERTICAL:
        return None
    f = (GRAVITY_M_S2 - acc[2]) / zd
    return acc[0] + f * zn, acc[1] + f * ze


def _residual_sample(
    uav: UavState, acc: tuple[float, float, float], setpoint: tuple[float, float] | None, cfg: WindConfig
) -> tuple[float, float] | None:
    if setpoint is None:
        return None
    kp = cfg.autopilot_vel_p_1_s
    pn, pe = kp * (setpoint[0] - uav.vel_ned_m_s[0]), kp * (setpoint[1] - uav.vel_ned_m_s[1])
    ph = math.hypot(pn, pe)
    if ph > cfg.autopilot_acc_hor_m_s2:
        k = cfg.autopilot_acc_hor_m_s2 / ph
        pn, pe = pn * k, pe * k
    return acc[0] - pn, acc[1] - pe


def observe_disturbance(est: WindEstimate | None, uav: UavState, cfg: WindConfig) -> WindEstimate:
    """The estimate after telemetry sample ``uav`` (finite: :class:`UavState` checks). After the first
    sample, or one more than 0.5 s after the last (or before it), the next one is differenced against
    it and the filters keep their values."""
    sp = None if est is None else est.last_setpoint_ne_m_s
    if est is not None and uav.t_s == est.t_s:
        return est  # the same sample again
    if est is None:
        return WindEstimate(t_s=uav.t_s, vel_ned_m_s=uav.vel_ned_m_s)
    if not (0.0 < uav.t_s - est.t_s <= _MAX_GAP_S):  # no difference to take: keep the filters
        return replace(est, t_s=uav.t_s, vel_ned_m_s=uav.vel_ned_m_s)
    dt = uav.t_s - est.t_s
    v0 = est.vel_ned_m_s
    acc = (
        (uav.vel_ned_m_s[0] - v0[0]) / dt,
        (uav.vel_ned_m_s[1] - v0[1]) / dt,
        (uav.vel_ned_m_s[2] - v0[2]) / dt,
    )
    drag = _drag_sample(uav, acc)
    resid = _residual_sample(uav, acc, sp, cfg)
    w = 1.0 - math.exp(-dt / cfg.observer_tau_s)
    d0, r0, m0 = est.drag_ned_m_s2, est.residual_ned_m_s2, est.drag_mean_ned_m_s2
    new_drag = d0 if drag is None else (d0[0] + w * (drag[0] - d0[0]), d0[1] + w * (drag[1] - d0[1]))
    new_resid = r0 if resid is None else (r0[0] + w * (resid[0] - r0[0]), r0[1] + w * (resid[1] - r0[1]))
    observed_s = est.drag_observed_s + (0.0 if drag is None else dt)
    new_mean = _running_mean(m0, drag, dt, observed_s, cfg.lull_tau_s)
    new_gale = _running_mean(est.drag_gale_mean_ned_m_s2, drag, dt, observed_s, cfg.gale_tau_s)
    return WindEstimate(
        t_s=uav.t_s,
        vel_ned_m_s=uav.vel_ned_m_s,
        drag_ned_m_s2=new_drag,
        residual_ned_m_s2=new_resid,
        last_setpoint_ne_m_s=sp,
        drag_mean_ned_m_s2=new_mean,
        drag_observed_s=observed_s,
        drag_gale_mean_ned_m_s2=new_gale,
    )


def _running_mean(
    mean: tuple[float, float],
    sample: tuple[float, float] | None,
    dt_s: float,
    observed_s: float,
    tau_s: float,
) -> tuple[float, float]:
    """``mean`` after ``sample`` (None: unchanged): a running average until ``tau_s`` of samples have
    been observed (``observed_s``, this one's ``dt_s`` included), a low-pass with time constant
    ``tau_s`` after, so there is no start-up transient."""
    if sample is None:
        return mean
    w = 1.0 if observed_s <= 0.0 else max(1.0 - math.exp(-dt_s / tau_s), dt_s / observed_s)
    return mean[0] + w * (sample[0] - mean[0]), mean[1] + w * (sample[1] - mean[1])


def feed_forward_m_s(est: WindEstimate | None, cfg: WindConfig) -> tuple[float, float]:
    """The horizontal velocity (north, east; m/s) to add to the set point: -residual / K_p, capped."""
    if est is None:
        return 0.0, 0.0
    kp = cfg.autopilot_vel_p_1_s
    fn, fe = -est.residual_ned_m_s2[0] / kp, -est.residual_ned_m_s2[1] / kp
    h = math.hypot(fn, fe)
    cap = cfg.feed_forward_max_m_s
    if h > cap:
        fn, fe = fn * cap / h, fe * cap / h
    return fn, fe


def heading_into_wind_rad(est: WindEstimate | None, yaw_rad: float, cfg: WindConfig) -> float:
    """The heading to hold: nose into the observed drag, or ``yaw_rad`` (unchanged) in light air."""
    if est is None or est.drag_m_s2 < cfg.yaw_min_drag_m_s2 or not math.isfinite(est.drag_m_s2):
        return yaw_rad
    return math.atan2(-est.drag_ned_m_s2[1], -est.drag_ned_m_s2[0])


def yaw_rate_into_wind_rad_s(est: WindEstimate | None, yaw_rad: float, cfg: WindConfig) -> float:
    """Heading rate (rad/s) towards :func:`heading_into_wind_rad`: gain x error, capped."""
    target = heading_into_wind_rad(est, yaw_rad, cfg)
    err = (target - yaw_rad + math.pi) % (2.0 * math.pi) - math.pi
    rate = cfg.yaw_gain_1_s * err
    cap = cfg.yaw_rate_max_rad_s
    return max(-cap, min(cap, rate))


def upwind_hold_ne_m(
    est: WindEstimate | None, height_above_pad_m: float, cfg: WindConfig
) -> tuple[float, float]:
    """Where to hold relative to the pad (north, east; m): ``wind.upwind_hold_fraction`` x
    ``height_above_pad_m`` (clipped at 0) x drag / g against the drag's slow mean (the trim lean: the
    point stays put through turbulence and gusts, which the image margin absorbs), capped at
    ``wind.upwind_hold_max_m``; over the pad (0, 0) with the hold off, in light air (mean drag under
    ``wind.yaw_min_drag_m_s2``) or without an estimate."""
    if not cfg.upwind_hold or est is None or not math.isfinite(height_above_pad_m):
        return 0.0, 0.0
    mean_n, mean_e = est.drag_mean_ned_m_s2
    drag = est.drag_mean_m_s2
    if not math.isfinite(drag) or drag < cfg.yaw_min_drag_m_s2:
        return 0.0, 0.0
    k = cfg.upwind_hold_fraction * max(0.0, height_above_pad_m) / GRAVITY_M_S2
    hn, he = -k * mean_n, -k * mean_e
    dist = math.hypot(hn, he)
    cap = cfg.upwind_hold_max_m
    if dist > cap:
        hn, he = hn * cap / dist, he * cap / dist
    return hn, he


def in_gust(est: WindEstimate | None, cfg: WindConfig) -> bool:
    """A gust is on: the drag exceeds its slow mean by more than ``wind.lull_gust_fraction`` and is
    above ``wind.yaw_min_drag_m_s2`` (light air has no gusts worth waiting out). False without an
    estimate."""
    if est is None or not est.drag_m_s2 >= cfg.yaw_min_drag_m_s2:
        return False
    return est.gust_fraction > cfg.lull_gust_fraction


def in_gale(est: WindEstimate | None, cfg: WindConfig) -> bool:
    """A gale: the drag's gale mean (``wind.gale_tau_s``) is at or above ``wind.gale_drag_m_s2`` after
    at least ``wind.gale_min_observed_s`` of drag samples. False with the limit 0 (off), without an
    estimate or on a non-finite mean."""
    limit = cfg.gale_drag_m_s2
    if not limit > 0.0 or est is None or est.drag_observed_s < cfg.gale_min_observed_s:
        return False
    mean = est.drag_gale_mean_m_s2
    return math.isfinite(mean) and mean >= limit


def drift_allowance_m(est: WindEstimate | None, cfg: WindConfig) -> float:
    """How much further (m) than ``mission.land_offset_max_m`` LAND lets the drone drift before it
    climbs back: ``wind.drift_allowance_m_per_m_s2`` x the drag's slow mean above
    ``wind.drift_allowance_from_m_s2``, capped at ``wind.drift_allowance_max_m``; 0 without an estimate."""
    if est is None:
        return 0.0
    mean = est.drag_mean_m_s2
    if not math.isfinite(mean):
        return 0.0
    extra = cfg.drift_allowance_m_per_m_s2 * max(0.0, mean - cfg.drift_allowance_from_m_s2)
    return min(cfg.drift_allowance_max_m, extra)
