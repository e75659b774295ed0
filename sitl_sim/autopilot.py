"""PX4-like commander and navigator: arming, modes, offboard set points and their failsafe, take-off,
landing and the land detector. No MAVLink here: :mod:`sitl_sim.mavlink_link` translates messages into
these calls, and the lockstep API calls them directly, so both drivers share one behaviour.

PX4 custom mode (HEARTBEAT.custom_mode): main mode in bits 16-23, sub mode in bits 24-31.
Main modes used: POSCTL 3, AUTO 4 (sub LOITER 3, TAKEOFF 2, RTL 5, LAND 6), OFFBOARD 6.

Return to launch: climb (or stay) at least ``_RTL_ALT_M`` above home (the local origin), fly there at
the hold controller's speed, then land (PX4's RTL with RTL_RETURN_ALT = 10 m, no loiter).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from companion.config.sections.sim import SimConfig
from companion.io.mavlink.px4 import ARM_FORCE_MAGIC, Px4AutoSubMode, Px4MainMode, custom_mode
from sitl_sim.drone import GRAVITY_M_S2, AttitudeCommand, DroneState, VelocityController

__all__ = [
    "Autopilot",
    "CommandResult",
    "LandedState",
    "OffboardSetpoint",
    "Px4Mode",
    "StatusText",
    "custom_mode_of",
    "mode_from_custom",
]

_HOLD_XY_VEL_MAX_M_S = 5.0  # PX4 MPC_XY_CRUISE
_MAX_TEXTS = 1000  # STATUSTEXTs kept for the readers' cursors
_RTL_ALT_M = 10.0  # PX4 RTL_RETURN_ALT (its default is 60 m; a short return keeps tests short)
_RTL_ARRIVED_M = 1.0  # horizontal distance to home at which RTL starts to land


class Px4Mode(enum.Enum):
    """Flight modes, valued by PX4's (main mode, sub mode)."""

    POSCTL = (Px4MainMode.POSCTL, 0)
    HOLD = (Px4MainMode.AUTO, Px4AutoSubMode.LOITER)
    TAKEOFF = (Px4MainMode.AUTO, Px4AutoSubMode.TAKEOFF)
    LAND = (Px4MainMode.AUTO, Px4AutoSubMode.LAND)
    RTL = (Px4MainMode.AUTO, Px4AutoSubMode.RTL)
    OFFBOARD = (Px4MainMode.OFFBOARD, 0)


def custom_mode_of(mode: Px4Mode) -> int:
    """HEARTBEAT.custom_mode of a PX4 mode."""
    return custom_mode(*mode.value)


def mode_from_custom(main: int, sub: int) -> Px4Mode | None:
    """The mode a DO_SET_MODE asks for (POSCTL and OFFBOARD ignore the sub mode), or None."""
    for mode in Px4Mode:
        m, s = mode.value
        if m == main and (s == sub or m in (Px4MainMode.POSCTL, Px4MainMode.OFFBOARD)):
            return mode
    return None


class CommandResult(enum.IntEnum):
    """MAV_RESULT values."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class LandedState(enum.IntEnum):
    """MAV_LANDED_STATE values."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True, kw_only=True, slots=True)
class OffboardSetpoint:
    """One offboard set point in the local NED frame; None fields are ignored (type_mask bits)."""

    t_s: float
    vel_ned_m_s: tuple[float, float, float] | None = None
    pos_ned_m: tuple[float, float, float] | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class StatusText:
    """A STATUSTEXT the autopilot announced (severity is MAV_SEVERITY: 4 warning, 6 info)."""

    t_s: float
    severity: int
    text: str


class Autopilot:
    """The commander's state machine plus the navigator's set-point generation."""

    def __init__(self, cfg: SimConfig, *, t_s: float = 0.0, airborne: bool = False) -> None:
        self._cfg = cfg
        self.controller = VelocityController(cfg)
        self.armed = airborne
        self.mode = Px4Mode.HOLD
        self.landed_state = LandedState.IN_AIR if airborne else LandedState.ON_GROUND
        self.failsafe = False
        self._setpoint: OffboardSetpoint | None = None
        self._hold_ned: tuple[float, float, float] | None = None
        self._hold_yaw_rad: float | None = None
        self._takeoff_target_d_m = 0.0
        self._rtl_cruising = False
        self._contact_since_s: float | None = None if airborne else t_s
        self._landed_since_s: float | None = None if airborne else t_s
        self._flew_since_arming = airborne
        self._texts: list[StatusText] = []
        self._texts_base = 0
        self.last_thrust_ratio = 0.0

    # ---------------------------------------------------------------- announcements
    def _say(self, t_s: float, severity: int, text: str) -> None:
        self._texts.append(StatusText(t_s=t_s, severity=severity, text=text))
        if len(self._texts) > _MAX_TEXTS:
            drop = len(self._texts) - _MAX_TEXTS
            del self._texts[:drop]
            self._texts_base += drop

    def statustexts_after(self, cursor: int) -> tuple[list[StatusText], int]:
        """STATUSTEXTs numbered ``cursor`` onwards (oldest first) and the cursor for the next call.

        Each reader (the lockstep API, the MAVLink link) keeps its own cursor; the oldest texts beyond
        the last ``_MAX_TEXTS`` are forgotten.
        """
        start = max(cursor, self._texts_base)
        return self._texts[start - self._texts_base :], self._texts_base + len(self._texts)

    # ---------------------------------------------------------------- commands
    @property
    def landed(self) -> bool:
        return self.landed_state == LandedState.ON_GROUND

    def arm(self, t_s: float, *, force: bool = False) -> CommandResult:
        """MAV_CMD_COMPONENT_ARM_DISARM param1=1. Refused in the air unless forced."""
        if self.armed:
            return CommandResult.ACCEPTED
        if not self.landed and not force:
            self._say(t_s, 4, "Arming denied: not landed")
            return CommandResult.DENIED
        self.armed = True
        self._flew_since_arming = False
        self._landed_since_s = t_s
        self.controller.reset()
        self.mode = Px4Mode.HOLD if self.mode not in (Px4Mode.POSCTL, Px4Mode.OFFBOARD) else self.mode
        self._hold_ned = None
        self._say(t_s, 6, "Armed")
        return CommandResult.ACCEPTED

    def disarm(self, t_s: float, *, force: bool = False) -> CommandResult:
        """MAV_CMD_COMPONENT_ARM_DISARM param1=0. Refused in the air unless forced."""
        if not self.armed:
            return CommandResult.ACCEPTED
        if not self.landed and not force:
            self._say(t_s, 4, "Disarming denied: not landed")
            return CommandResult.DENIED
        self.armed = False
        self.failsafe = False
        self._say(t_s, 6, "Disarmed")
        return CommandResult.ACCEPTED

    def arm_disarm(self, t_s: float, param1: float, param2: float) -> CommandResult:
        """The command's parameter decoding (param1 1/0, param2 21196 forces)."""
        if not (math.isfinite(param1) and param1 in (0.0, 1.0)):
            return CommandResult.DENIED
        force = math.isfinite(param2) and param2 == ARM_FORCE_MAGIC
        return self.arm(t_s, force=force) if param1 == 1.0 else self.disarm(t_s, force=force)

    def setpoint_fresh(self, t_s: float) -> bool:
        """A set point arrived within COM_OF_LOSS_T."""
        sp = self._setpoint
        return sp is not None and t_s - sp.t_s <= self._cfg.com_of_loss_t_s

    def set_mode(self, mode: Px4Mode, t_s: float, drone: DroneState) -> CommandResult:
        """MAV_CMD_DO_SET_MODE: OFFBOARD needs a fresh set-point stream already arriving."""
        if mode == self.mode:
            return CommandResult.ACCEPTED
        if mode == Px4Mode.OFFBOARD and not self.setpoint_fresh(t_s):
            self._say(t_s, 4, "Switching to Offboard rejected: no offboard set points")
            return CommandResult.TEMPORARILY_REJECTED
        if mode == Px4Mode.TAKEOFF:
            return self.takeoff(t_s, drone, alt_m=None)
        if mode == Px4Mode.LAND:
            return self.land(t_s, drone)
        if mode == Px4Mode.RTL:
            return self.return_to_launch(t_s, drone)
        self._enter(mode, drone)
        return CommandResult.ACCEPTED

    def takeoff(self, t_s: float, drone: DroneState, *, alt_m: float | None) -> CommandResult:
        """MAV_CMD_NAV_TAKEOFF: climb ``alt_m`` (default MIS_TAKEOFF_ALT) above the current point."""
        if not self.armed:
            self._say(t_s, 4, "Takeoff denied: disarmed")
            return CommandResult.DENIED
        alt = self._cfg.mis_takeoff_alt_m if alt_m is None else alt_m
        if not (math.isfinite(alt) and 0.0 < alt <= 500.0):
            return CommandResult.DENIED
        self._enter(Px4Mode.TAKEOFF, drone)
        self._takeoff_target_d_m = drone.d_m - alt
        self._say(t_s, 6, f"Takeoff to {alt:.1f} m")
        return CommandResult.ACCEPTED

    def land(self, t_s: float, drone: DroneState) -> CommandResult:
        """MAV_CMD_NAV_LAND: descend at MPC_LAND_SPEED over the current point."""
        if not self.armed:
            return CommandResult.DENIED
        self._enter(Px4Mode.LAND, drone)
        self._say(t_s, 6, "Landing at current position")
        return CommandResult.ACCEPTED

    def return_to_launch(self, t_s: float, drone: DroneState) -> CommandResult:
        """MAV_CMD_NAV_RETURN_TO_LAUNCH / AUTO.RTL: home at no less than RTL_RETURN_ALT, then land."""
        if not self.armed or self.landed:
            self._say(t_s, 4, "RTL denied: not flying")
            return CommandResult.DENIED
        self._enter(Px4Mode.RTL, drone)
        self._rtl_cruising = False
        self._say(t_s, 6, "RTL: returning to launch")
        return CommandResult.ACCEPTED

    def _enter(self, mode: Px4Mode, drone: DroneState) -> None:
        self.mode = mode
        self.failsafe = False
        self._hold_ned = (drone.n_m, drone.e_m, drone.d_m)
        self._hold_yaw_rad = drone.yaw_rad

    def offer_setpoint(self, sp: OffboardSetpoint) -> None:
        """A set point from the companion (accepted in every mode; used in OFFBOARD)."""
        self._setpoint = sp

    # ---------------------------------------------------------------- the loop
    def update(self, t_s: float, dt_s: float, drone: DroneState, in_contact: bool) -> AttitudeCommand:
        """Land detector, failsafe, auto-disarm, then the set point of the current mode -> controller."""
        c = self._cfg
        self._update_land_detector(t_s, in_contact)
        if self.armed and self.landed and self._landed_since_s is not None:
            limit = c.com_disarm_land_s if self._flew_since_arming else 10.0  # COM_DISARM_PRFLT
            if limit > 0.0 and t_s - self._landed_since_s >= limit:
                self.armed = False
                self.failsafe = False
                self._say(t_s, 6, "Disarmed by auto disarm on land")
        if not self.armed:
            self.controller.reset()
            self.last_thrust_ratio = 0.0
            return AttitudeCommand(roll_rad=0.0, pitch_rad=0.0, yaw_rate_rad_s=0.0, thrust_n=0.0)
        if self.mode == Px4Mode.OFFBOARD and not self.setpoint_fresh(t_s):
            action = Px4Mode.LAND if c.com_obl_rc_act == "land" else Px4Mode.HOLD
            self._enter(action, drone)
            self.failsafe = True
            self._say(
                t_s,
                4,
                f"Failsafe: no offboard set point for {c.com_of_loss_t_s:.1f} s, {action.name.lower()}",
            )
        vn, ve, vd, yaw_rate = self._mode_velocity(t_s, drone)
        vn, ve, vd = self.controller.limit_velocity(vn, ve, vd)
        if self.landed and vd > -0.2:  # on the ground and not asked to climb: idle, as PX4 does
            self.controller.reset()
            thrust = 0.2 * c.mass_kg * GRAVITY_M_S2
            self.last_thrust_ratio = 0.2
            return AttitudeCommand(
                roll_rad=drone.roll_rad, pitch_rad=drone.pitch_rad, yaw_rate_rad_s=0.0, thrust_n=thrust
            )
        cmd = self.controller.update(drone, vn, ve, vd, yaw_rate, dt_s)
        self.last_thrust_ratio = cmd.thrust_n / (c.thrust_to_weight * c.mass_kg * GRAVITY_M_S2)
        return cmd

    def _update_land_detector(self, t_s: float, in_contact: bool) -> None:
        if in_contact:
            if self._contact_since_s is None:
                self._contact_since_s = t_s
            if not self.landed and t_s - self._contact_since_s >= self._cfg.land_detect_s:
                self.landed_state = LandedState.ON_GROUND
                self._landed_since_s = t_s
                self._say(t_s, 6, "Landing detected")
                if self.mode in (Px4Mode.LAND, Px4Mode.TAKEOFF, Px4Mode.RTL):
                    self.mode = Px4Mode.HOLD
                    self._hold_ned = None
            return
        self._contact_since_s = None
        if self.armed:
            self._flew_since_arming = True
            self._landed_since_s = None
            if self.mode == Px4Mode.TAKEOFF:
                self.landed_state = LandedState.TAKEOFF
            elif self.mode == Px4Mode.LAND:
                self.landed_state = LandedState.LANDING
            else:
                self.landed_state = LandedState.IN_AIR
        else:
            self.landed_state = LandedState.IN_AIR  # falling, motors off

    def _hold_velocity(
        self, drone: DroneState, target: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        c = self._cfg
        vn = c.mpc_xy_p * (target[0] - drone.n_m)
        ve = c.mpc_xy_p * (target[1] - drone.e_m)
        h = math.hypot(vn, ve)
        if h > _HOLD_XY_VEL_MAX_M_S:
            vn, ve = vn * _HOLD_XY_VEL_MAX_M_S / h, ve * _HOLD_XY_VEL_MAX_M_S / h
        vd = c.mpc_z_p * (target[2] - drone.d_m)
        return vn, ve, vd

    def _yaw_rate_to(self, drone: DroneState, yaw_rad: float | None) -> float:
        if yaw_rad is None:
            return 0.0
        err = (yaw_rad - drone.yaw_rad + math.pi) % (2.0 * math.pi) - math.pi
        return 2.0 * err

    def _rtl_velocity(self, t_s: float, drone: DroneState) -> tuple[float, float, float, float]:
        hold = self._hold_ned if self._hold_ned is not None else (drone.n_m, drone.e_m, drone.d_m)
        return_d_m = min(hold[2], -_RTL_ALT_M)
        away_m = math.hypot(drone.n_m, drone.e_m)
        if not self._rtl_cruising and drone.d_m > return_d_m + 0.5 and away_m > _RTL_ARRIVED_M:
            target = (hold[0], hold[1], return_d_m)  # climb where it is first
        else:
            self._rtl_cruising = True
            target = (0.0, 0.0, return_d_m)
        if away_m <= _RTL_ARRIVED_M:
            self._enter(Px4Mode.LAND, drone)
            self._say(t_s, 6, "RTL: landing at home")
        vn, ve, vd = self._hold_velocity(drone, target)
        return vn, ve, vd, self._yaw_rate_to(drone, self._hold_yaw_rad)

    def _mode_velocity(self, t_s: float, drone: DroneState) -> tuple[float, float, float, float]:
        c = self._cfg
        if self._hold_ned is None:
            self._hold_ned = (drone.n_m, drone.e_m, drone.d_m)
            self._hold_yaw_rad = drone.yaw_rad
        if self.mode == Px4Mode.OFFBOARD and self._setpoint is not None:
            sp = self._setpoint
            if sp.pos_ned_m is not None:
                vn, ve, vd = self._hold_velocity(drone, sp.pos_ned_m)
                if sp.vel_ned_m_s is not None:  # velocity as feed-forward
                    vn, ve, vd = vn + sp.vel_ned_m_s[0], ve + sp.vel_ned_m_s[1], vd + sp.vel_ned_m_s[2]
            elif sp.vel_ned_m_s is not None:
                vn, ve, vd = sp.vel_ned_m_s
            else:
                vn, ve, vd = 0.0, 0.0, 0.0
            if sp.yaw_rate_rad_s is not None:
                yaw_rate = sp.yaw_rate_rad_s
            else:
                yaw_rate = self._yaw_rate_to(drone, sp.yaw_rad)
            return vn, ve, vd, yaw_rate
        if self.mode == Px4Mode.TAKEOFF:
            hold = self._hold_ned
            vn, ve, _ = self._hold_velocity(drone, hold)
            err_d = self._takeoff_target_d_m - drone.d_m
            vd = max(-c.mpc_z_vel_max_up_m_s, c.mpc_z_p * err_d - 0.3)
            if err_d > -0.1:
                self._enter(Px4Mode.HOLD, drone)
                self._hold_ned = (hold[0], hold[1], self._takeoff_target_d_m)
            return vn, ve, vd, self._yaw_rate_to(drone, self._hold_yaw_rad)
        if self.mode == Px4Mode.LAND:
            vn, ve, _ = self._hold_velocity(drone, self._hold_ned)
            return vn, ve, c.mpc_land_speed_m_s, self._yaw_rate_to(drone, self._hold_yaw_rad)
        if self.mode == Px4Mode.RTL:
            return self._rtl_velocity(t_s, drone)
        vn, ve, vd = self._hold_velocity(drone, self._hold_ned)
        return vn, ve, vd, self._yaw_rate_to(drone, self._hold_yaw_rad)
