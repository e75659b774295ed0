"""The one simulated world: drone + autopilot + wind + boat + contact + camera + battery + LiDAR.

Both drivers step this object: the lockstep API (:mod:`sitl_sim.lockstep`) directly in simulated
time, the real-time driver (:mod:`sitl_sim.realtime`) to the wall clock. ``advance(dt_s)`` splits the
interval into physics steps of at most ``sim.physics_dt_s`` and at every camera capture instant, so a
frame is taken of the exact state at its capture time.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.config.model import Config
from companion.core.frames import rotation_ned_from_body
from companion.core.records import UavState
from sitl_sim.airwake import AirWake
from sitl_sim.autopilot import Autopilot, Px4Mode
from sitl_sim.boat import Boat, DeckMotionLike, PadPose
from sitl_sim.camera import CameraPoseInputs, SimCamera, SimFrame
from sitl_sim.contact import Surface, Touchdown, classify_touchdown, gear_in_pad_frame
from sitl_sim.drone import GRAVITY_M_S2, DroneState, step_drone
from sitl_sim.errors import SitlConfigError, SitlStateError
from sitl_sim.wind import WindField

__all__ = ["BatteryState", "SitlWorld", "make_deck"]

_NEAR_DECK_M = 6.0  # the deck is sampled every step only when the drone is this close above it
# The boat's horizontal drift (sitl_sim.boat) is three sinusoids per axis of amplitude sqrt(2/3) std
# each: at most 3 sqrt(2/3) std per axis, 2 sqrt(3) std horizontally.
_DRIFT_BOUND_STD = 2.0 * math.sqrt(3.0)
_LIFTOFF_RATIO = 1.05


@dataclass(frozen=True, kw_only=True, slots=True)
class BatteryState:
    """The battery as BATTERY_STATUS reports it."""

    voltage_v: float
    current_a: float
    consumed_mah: float
    remaining_frac: float


def make_deck(cfg: Config) -> DeckMotionLike:
    """The deck motion of ``cfg.sim.scenario`` with ``cfg.sim.seed`` (from :mod:`sitl_sim.seas`)."""
    from sitl_sim.seas import SeaError, make_deck_motion

    try:
        return make_deck_motion(cfg.sim.scenario, cfg.sim.seed)
    except SeaError as err:
        raise SitlConfigError(f"cannot build deck motion {cfg.sim.scenario!r}: {err}") from err


class SitlWorld:
    """All simulated state; ``advance`` moves it forward, the rest reads it."""

    def __init__(
        self, cfg: Config, *, deck: DeckMotionLike | None = None, camera_mode: str | None = None
    ) -> None:
        self.cfg = cfg
        c = cfg.sim
        self.t_s = 0.0
        self.drone = DroneState()
        airborne = c.start_alt_m > 0.0
        self.drone.d_m = -c.start_alt_m if airborne else -c.gear_height_m
        self.drone.thrust_n = c.mass_kg * GRAVITY_M_S2 if airborne else 0.0
        self.autopilot = Autopilot(c, t_s=0.0, airborne=airborne)
        self.wind = WindField(c, seed=c.seed)
        self.airwake = AirWake(c, seed=c.seed) if c.airwake else None
        b = c.boat_pos_ned_m
        self._pad_mean_ned_m = (b[0], b[1], b[2])
        if airborne:  # hovering in this wind already, not released into it from rest
            w = self.wind.wind_ned_m_s
            self.autopilot.controller.trim(self.drone, w[0], w[1])
        self.boat = Boat(c, deck if deck is not None else make_deck(cfg), seed=c.seed)
        mode = c.camera_mode if camera_mode is None else camera_mode
        self.camera = None if mode == "off" else SimCamera(cfg, mode=mode, seed=c.seed)
        self._pending: deque[SimFrame] = deque()
        self.touchdowns: list[Touchdown] = []
        self.attached: Surface | None = None if airborne else Surface.HOME
        self._attach_xy = (0.0, 0.0)
        self.consumed_mah = 0.0
        self._current_a = 0.0
        self._rng = np.random.default_rng([c.seed, 0x11DA])
        self.steps = 0
        # constants of the per-step checks (the config is frozen)
        self._weight_n = c.mass_kg * GRAVITY_M_S2
        self._high_above_d_m = min(0.0, c.boat_pos_ned_m[2]) - _NEAR_DECK_M
        self._near_deck_d_m = c.boat_pos_ned_m[2] - _NEAR_DECK_M
        self._deck_reach_m = 0.75 * c.deck_size_m

    # ------------------------------------------------------------------ stepping
    def advance(self, dt_s: float) -> None:
        """Advance simulated time by ``dt_s`` >= 0 seconds."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise SitlStateError(f"step must be finite and >= 0, got {dt_s!r} s")
        t_end = self.t_s + dt_s
        max_h = self.cfg.sim.physics_dt_s
        cam = self.camera
        while self.t_s < t_end - 1e-12:
            h = min(max_h, t_end - self.t_s)
            if cam is not None and cam.next_capture_s <= self.t_s + h:
                s = self.drone
                before = (self.t_s, s.n_m, s.e_m, s.d_m, s.roll_rad, s.pitch_rad, s.yaw_rad)
                self._physics_step(h)
                while cam.next_capture_s <= self.t_s:
                    self._capture(cam, before)
            else:
                self._physics_step(h)

    def _physics_step(self, h: float) -> None:
        c = self.cfg.sim
        s = self.drone
        t_new = self.t_s + h
        wn, we, wd = self.wind.step(t_new, h, c.sea_z_ned_m - s.d_m)
        if self.airwake is not None:
            an, ae, ad = self.airwake.step(
                h, (s.n_m, s.e_m, s.d_m), self._pad_mean_ned_m, c.boat_yaw_rad, (wn, we, wd)
            )
            wn, we, wd = wn + an, we + ae, wd + ad
        cmd = self.autopilot.update(t_new, h, s, self.attached is not None)
        self.t_s = t_new
        self.steps += 1
        weight = self._weight_n
        self._current_a = c.battery_hover_current_a * (cmd.thrust_n / weight) ** 1.5
        self.consumed_mah += self._current_a * h / 3.6
        if self.attached is not None:
            if self.autopilot.armed and cmd.thrust_n > _LIFTOFF_RATIO * weight:
                self.attached = None  # lift-off: fly from the surface's velocity
            else:
                self._pin(self.attached)
                s.thrust_n = cmd.thrust_n
                return
        step_drone(s, cmd, wn, we, wd, h, c)
        self._check_touchdown()

    def _surface_pose(self, surface: Surface) -> PadPose:
        if surface in (Surface.PAD, Surface.DECK):
            return self.boat.pose(self.t_s)
        z = 0.0 if surface == Surface.HOME else self.cfg.sim.sea_z_ned_m
        return PadPose(
            t_s=self.t_s,
            pos_ned_m=(0.0, 0.0, z),
            vel_ned_m_s=(0.0, 0.0, 0.0),
            roll_rad=0.0,
            pitch_rad=0.0,
            yaw_rad=0.0,
        )

    def _pin(self, surface: Surface) -> None:
        s = self.drone
        g = self.cfg.sim.gear_height_m
        if surface in (Surface.PAD, Surface.DECK):
            pad = self.boat.pose(self.t_s)
            r = rotation_ned_from_body(pad.roll_rad, pad.pitch_rad, pad.yaw_rad)
            x, y = self._attach_xy
            p = r @ np.array([x, y, -g])
            s.n_m, s.e_m, s.d_m = pad.pos_ned_m[0] + p[0], pad.pos_ned_m[1] + p[1], pad.pos_ned_m[2] + p[2]
            s.vn_m_s, s.ve_m_s, s.vd_m_s = pad.vel_ned_m_s
            # the drone sits flat on the deck: its body z is the deck normal, its heading its own
            r_pad_body = rotation_ned_from_body(0.0, 0.0, s.yaw_rad - pad.yaw_rad)
            roll, pitch = _roll_pitch(r @ r_pad_body)
            s.roll_rate_rad_s = (roll - s.roll_rad) / max(self.cfg.sim.physics_dt_s, 1e-6)
            s.pitch_rate_rad_s = (pitch - s.pitch_rad) / max(self.cfg.sim.physics_dt_s, 1e-6)
            s.roll_rad, s.pitch_rad = roll, pitch
        else:
            s.d_m = (0.0 if surface == Surface.HOME else self.cfg.sim.sea_z_ned_m) - g
            s.vn_m_s = s.ve_m_s = s.vd_m_s = 0.0
            s.roll_rad = s.pitch_rad = 0.0
            s.roll_rate_rad_s = s.pitch_rate_rad_s = 0.0
        s.an_m_s2 = s.ae_m_s2 = s.ad_m_s2 = 0.0
        s.yaw_rate_rad_s = 0.0

    def _surface_below(self) -> tuple[Surface, PadPose | None]:
        """The surface under the drone and, for the deck, the pad pose now."""
        surface, pad, _ = self._surface_below_in_pad_frame()
        return surface, pad

    def _surface_below_in_pad_frame(
        self,
    ) -> tuple[Surface, PadPose | None, tuple[float, float, float]]:
        """:meth:`_surface_below` plus, over the deck, the drone's centre of gravity in the pad frame
        (zeros otherwise)."""
        c = self.cfg.sim
        s = self.drone
        if s.d_m > self._near_deck_d_m:
            dn, de = s.n_m - c.boat_pos_ned_m[0], s.e_m - c.boat_pos_ned_m[1]
            if math.hypot(dn, de) < self._deck_reach_m:
                pad = self.boat.pose(self.t_s)
                xyz = gear_in_pad_frame((s.n_m, s.e_m, s.d_m), pad)
                x, y = xyz[0], xyz[1]
                half_deck = 0.5 * c.deck_size_m
                if abs(x) <= half_deck and abs(y) <= half_deck:
                    half_pad = 0.5 * self.cfg.vision.pad_size_m
                    on_pad = abs(x) <= half_pad and abs(y) <= half_pad
                    return (Surface.PAD if on_pad else Surface.DECK), pad, xyz
        if math.hypot(s.n_m, s.e_m) <= c.home_platform_radius_m:
            return Surface.HOME, None, (0.0, 0.0, 0.0)
        return Surface.SEA, None, (0.0, 0.0, 0.0)

    def _check_touchdown(self) -> None:
        c = self.cfg.sim
        s = self.drone
        if s.d_m < self._high_above_d_m:
            return  # high above everything: nothing to touch
        gear_d = s.d_m + c.gear_height_m
        dist = math.hypot(s.n_m - c.boat_pos_ned_m[0], s.e_m - c.boat_pos_ned_m[1])
        if dist < self._deck_reach_m:  # cheap bounds first: most steps near the deck touch nothing
            radius = dist + _DRIFT_BOUND_STD * c.boat_drift_std_m + 0.5
            top = self.boat.deck_top_bound_ned_m(self.t_s, radius)
            home = 0.0 if math.hypot(s.n_m, s.e_m) <= c.home_platform_radius_m else math.inf
            below_home_and_sea = gear_d < min(home, c.sea_z_ned_m) - 0.02
            if below_home_and_sea and (gear_d < top - 0.02 or self._clear_of_deck_plane(s.d_m, radius)):
                return
        surface, pad, (x, y, z) = self._surface_below_in_pad_frame()
        if pad is not None:
            if z + c.gear_height_m < 0.0:
                return
        else:
            if s.d_m + c.gear_height_m < (0.0 if surface == Surface.HOME else c.sea_z_ned_m):
                return
            pad = self._surface_pose(surface)
            x, y = s.n_m, s.e_m
        td = classify_touchdown(
            t_s=self.t_s,
            surface=surface,
            drone_pos_ned_m=(s.n_m, s.e_m, s.d_m),
            drone_vel_ned_m_s=(s.vn_m_s, s.ve_m_s, s.vd_m_s),
            drone_rpy_rad=(s.roll_rad, s.pitch_rad, s.yaw_rad),
            pad=pad,
            cfg=c,
            pad_size_m=self.cfg.vision.pad_size_m,
        )
        self.touchdowns.append(td)
        self.attached = surface
        self._attach_xy = (x, y)
        self._pin(surface)

    def _clear_of_deck_plane(self, d_m: float, radius_m: float) -> bool:
        """True when a centre of gravity at down coordinate ``d_m`` is more than the gear height
        (along the normal) above the deck's plane everywhere within ``radius_m`` of the pad centre
        now, so :func:`gear_in_pad_frame` would put it above the deck: z_pad_frame + gear < 0.

        The deck's tilt at this instant, not its block-wide maximum: with n the deck normal,
        z_pad_frame = n_h . d_h + n_z dD <= |n_h| radius + n_z dD; it is below -gear when
        dD + gear / n_z < -radius tan(tilt) (n_z = cos(tilt)). 0.02 m spare for round-off.
        """
        c = self.cfg.sim
        roll, pitch, z, _ = self.boat.deck_at(self.t_s)
        n_z = math.cos(roll) * math.cos(pitch)
        if n_z < 0.1:
            return False  # a deck on its side: let the exact check decide
        tan_tilt = math.sqrt(max(0.0, 1.0 - n_z * n_z)) / n_z
        pad_d_m = c.boat_pos_ned_m[2] + z
        return d_m + c.gear_height_m / n_z < pad_d_m - radius_m * tan_tilt - 0.02

    def _capture(self, cam: SimCamera, before: tuple[float, ...]) -> None:
        """Take the frame due at ``cam.next_capture_s`` inside the step just made, the drone's pose
        interpolated linearly between the step's ends (the deck is exact at the capture time)."""
        s = self.drone
        t_cap = cam.next_capture_s
        t0 = before[0]
        f = 1.0 if self.t_s <= t0 else (t_cap - t0) / (self.t_s - t0)
        n = before[1] + f * (s.n_m - before[1])
        e = before[2] + f * (s.e_m - before[2])
        d = before[3] + f * (s.d_m - before[3])
        roll = before[4] + f * (s.roll_rad - before[4])
        pitch = before[5] + f * (s.pitch_rad - before[5])
        dyaw = (s.yaw_rad - before[6] + math.pi) % (2.0 * math.pi) - math.pi
        yaw = before[6] + f * dyaw
        pad = self.boat.pose(t_cap)
        rate = math.sqrt(s.roll_rate_rad_s**2 + s.pitch_rate_rad_s**2 + s.yaw_rate_rad_s**2)
        frame = cam.capture(
            t_cap,
            CameraPoseInputs(
                uav_pos_ned_m=(n, e, d),
                uav_rpy_rad=(roll, pitch, yaw),
                uav_body_rate_rad_s=rate,
                pad_pos_ned_m=pad.pos_ned_m,
                pad_rpy_rad=(pad.roll_rad, pad.pitch_rad, pad.yaw_rad),
                uav_roll_rate_rad_s=s.roll_rate_rad_s,
                uav_pitch_rate_rad_s=s.pitch_rate_rad_s,
            ),
        )
        if frame is not None:
            self._pending.append(frame)

    # ------------------------------------------------------------------ reading
    def delivered_frames(self, *, render: bool = True) -> list[SimFrame]:
        """Camera outputs whose delivery time has passed, oldest first (each returned once).

        Image-mode frames come rendered; with ``render=False`` they keep their ``render_job`` for the
        caller to render (the real-time driver does it on a worker thread).
        """
        out: list[SimFrame] = []
        while self._pending and self._pending[0].t_delivery_s <= self.t_s + 1e-9:
            frame = self._pending.popleft()
            if render and frame.render_job is not None and self.camera is not None:
                frame = dataclasses.replace(
                    frame, image=self.camera.render(frame.render_job), render_job=None
                )
            out.append(frame)
        return out

    def captured_frames(self) -> list[SimFrame]:
        """Frames captured and not yet delivered, oldest first (not consumed): lets the real-time
        driver start rendering at capture time."""
        return list(self._pending)

    def next_delivery_s(self) -> float:
        """When the next pending frame is delivered (inf when none is pending)."""
        return self._pending[0].t_delivery_s if self._pending else math.inf

    def uav_state(self) -> UavState:
        """The drone's true state now (the autopilot's estimate is the truth in this SITL)."""
        s = self.drone
        return UavState(
            t_s=self.t_s,
            pos_ned_m=(s.n_m, s.e_m, s.d_m),
            vel_ned_m_s=(s.vn_m_s, s.ve_m_s, s.vd_m_s),
            roll_rad=s.roll_rad,
            pitch_rad=s.pitch_rad,
            yaw_rad=s.yaw_rad,
            yaw_rate_rad_s=s.yaw_rate_rad_s,
            acc_ned_m_s2=(s.an_m_s2, s.ae_m_s2, s.ad_m_s2),
        )

    def gimbal_tilt_rad(self) -> tuple[float, float] | None:
        """The gimballed camera platform's true (roll, pitch) in NED now (see
        :meth:`SimCamera.platform_tilt_rad`); None without a camera on a stabilised gimbal."""
        cam = self.camera
        if cam is None or self.cfg.sim.gimbal_mode != "stabilised":
            return None
        s = self.drone
        return cam.platform_tilt_rad(
            CameraPoseInputs(
                uav_pos_ned_m=(s.n_m, s.e_m, s.d_m),
                uav_rpy_rad=(s.roll_rad, s.pitch_rad, s.yaw_rad),
                uav_body_rate_rad_s=0.0,
                pad_pos_ned_m=self._pad_mean_ned_m,
                pad_rpy_rad=(0.0, 0.0, 0.0),
                uav_roll_rate_rad_s=s.roll_rate_rad_s,
                uav_pitch_rate_rad_s=s.pitch_rate_rad_s,
            )
        )

    def pad_pose(self) -> PadPose:
        """The landing pad's true pose now."""
        return self.boat.pose(self.t_s)

    def lidar_range_m(self) -> float:
        """Downward LiDAR range to the surface below along the body z axis, with noise, clipped."""
        c = self.cfg.sim
        s = self.drone
        surface, pad = self._surface_below()
        if pad is not None:
            r = rotation_ned_from_body(pad.roll_rad, pad.pitch_rad, pad.yaw_rad)
            nrm = r[:, 2]
            z_surf = (
                pad.pos_ned_m[2]
                - (nrm[0] * (s.n_m - pad.pos_ned_m[0]) + nrm[1] * (s.e_m - pad.pos_ned_m[1])) / nrm[2]
            )
        else:
            z_surf = 0.0 if surface == Surface.HOME else c.sea_z_ned_m
        cos_tilt = max(0.2, math.cos(s.roll_rad) * math.cos(s.pitch_rad))
        rng_m = (z_surf - s.d_m) / cos_tilt + float(self._rng.normal(0.0, c.lidar_noise_m))
        return float(min(max(rng_m, 0.05), c.lidar_max_m))

    def battery(self) -> BatteryState:
        """The battery now: remaining charge, voltage under load, current."""
        c = self.cfg.sim
        remaining = max(0.0, 1.0 - self.consumed_mah / c.battery_capacity_mah)
        voltage = c.battery_cells * (3.5 + 0.7 * remaining) - 0.002 * c.battery_cells * self._current_a
        return BatteryState(
            voltage_v=voltage,
            current_a=self._current_a,
            consumed_mah=self.consumed_mah,
            remaining_frac=remaining,
        )

    @property
    def mode(self) -> Px4Mode:
        return self.autopilot.mode


def _roll_pitch(r: npt.NDArray[np.float64]) -> tuple[float, float]:
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    return roll, pitch
