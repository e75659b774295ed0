"""Lockstep driver: the SITL as a plain Python API stepping simulated time, no sockets.

Campaigns, the app's lockstep runner and most tests use this. It drives the same
:class:`sitl_sim.world.SitlWorld` (physics + PX4-like autopilot) as the real-time driver; the MAVLink
layer is bypassed, but :meth:`LockstepSim.mavlink_exchange` offers it byte-for-byte for tests.

Typical use::

    sim = LockstepSim(cfg)
    sim.arm(); sim.takeoff(alt_m=5.0); sim.run_for(8.0)
    sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(1.0, 0.0, 0.0), yaw_rate_rad_s=0.0))
    sim.set_mode(Px4Mode.OFFBOARD)            # refused unless a fresh set point already arrived
    for _ in range(200):
        sim.offer_setpoint(...)               # >= 2 Hz or COM_OF_LOSS_T trips the failsafe
        sim.step(0.05)
        frames = sim.camera_output()          # PadPoseInCamera / images delivered by now
        state = sim.uav_state()               # UavState at sim.t_s (boot-time base)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.config.model import Config
from companion.core.records import UavState, VelocitySetpoint
from sitl_sim.autopilot import CommandResult, LandedState, OffboardSetpoint, Px4Mode, StatusText
from sitl_sim.boat import DeckMotionLike, PadPose
from sitl_sim.camera import ImageU8, SimFrame
from sitl_sim.contact import Touchdown
from sitl_sim.errors import SitlStateError
from sitl_sim.mavlink_link import Px4MavlinkLink
from sitl_sim.world import BatteryState, SitlWorld

__all__ = ["LockstepSim", "SitlTruth"]


@dataclass(frozen=True, kw_only=True, slots=True)
class SitlTruth:
    """What only the simulator knows, at ``t_s``."""

    t_s: float
    pad: PadPose
    wind_ned_m_s: tuple[float, float, float]
    touchdowns: tuple[Touchdown, ...]
    attached: str | None  # surface the drone rests on ("pad", "deck", "home", "sea") or None


class LockstepSim:
    """The SITL in simulated time. Every call is synchronous; time moves only in ``step``/``run_*``."""

    def __init__(
        self,
        cfg: Config,
        *,
        deck: DeckMotionLike | None = None,
        camera_mode: str | None = None,
    ) -> None:
        self.cfg = cfg
        self.world = SitlWorld(cfg, deck=deck, camera_mode=camera_mode)
        self._link: Px4MavlinkLink | None = None
        self._text_cursor = 0

    # ------------------------------------------------------------------ time
    @property
    def t_s(self) -> float:
        """Simulated time since boot, s (the base of MAVLink time_boot_ms and of capture times)."""
        return self.world.t_s

    def step(self, dt_s: float) -> None:
        """Advance simulated time by ``dt_s`` seconds."""
        self.world.advance(dt_s)

    def run_for(self, duration_s: float) -> None:
        """Advance by ``duration_s`` without set points (the autopilot's own modes fly)."""
        self.world.advance(duration_s)

    def run_until(self, t_s: float) -> None:
        """Advance to absolute simulated time ``t_s``."""
        if not math.isfinite(t_s) or t_s < self.t_s:
            raise SitlStateError(f"cannot run from {self.t_s!r} s back to {t_s!r} s")
        self.world.advance(t_s - self.t_s)

    # ------------------------------------------------------------------ commands (COMMAND_LONG equivalents)
    def arm(self, *, force: bool = False) -> CommandResult:
        return self.world.autopilot.arm(self.t_s, force=force)

    def disarm(self, *, force: bool = False) -> CommandResult:
        return self.world.autopilot.disarm(self.t_s, force=force)

    def set_mode(self, mode: Px4Mode) -> CommandResult:
        """DO_SET_MODE; OFFBOARD is TEMPORARILY_REJECTED without a set point within COM_OF_LOSS_T."""
        return self.world.autopilot.set_mode(mode, self.t_s, self.world.drone)

    def takeoff(self, *, alt_m: float | None = None) -> CommandResult:
        """NAV_TAKEOFF to ``alt_m`` above the current point (default MIS_TAKEOFF_ALT)."""
        return self.world.autopilot.takeoff(self.t_s, self.world.drone, alt_m=alt_m)

    def land(self) -> CommandResult:
        return self.world.autopilot.land(self.t_s, self.world.drone)

    # ------------------------------------------------------------------ set points
    def offer_setpoint(self, sp: VelocitySetpoint) -> None:
        """A velocity + yaw-rate set point (what the companion streams, type_mask 1479), stamped now."""
        self.world.autopilot.offer_setpoint(
            OffboardSetpoint(t_s=self.t_s, vel_ned_m_s=sp.vel_ned_m_s, yaw_rate_rad_s=sp.yaw_rate_rad_s)
        )

    def offer_position_setpoint(
        self, pos_ned_m: tuple[float, float, float], yaw_rad: float | None = None
    ) -> None:
        """A local-NED position set point (optionally with a heading)."""
        if not all(math.isfinite(v) for v in pos_ned_m) or (
            yaw_rad is not None and not math.isfinite(yaw_rad)
        ):
            raise SitlStateError(f"position set point must be finite, got {pos_ned_m!r}, yaw {yaw_rad!r}")
        self.world.autopilot.offer_setpoint(
            OffboardSetpoint(t_s=self.t_s, pos_ned_m=pos_ned_m, yaw_rad=yaw_rad)
        )

    # ------------------------------------------------------------------ telemetry
    def uav_state(self) -> UavState:
        """Telemetry as the companion sees it (ATTITUDE + LOCAL_POSITION_NED), at ``t_s``."""
        return self.world.uav_state()

    @property
    def armed(self) -> bool:
        return self.world.autopilot.armed

    @property
    def mode(self) -> Px4Mode:
        return self.world.autopilot.mode

    @property
    def landed_state(self) -> LandedState:
        """EXTENDED_SYS_STATE.landed_state."""
        return self.world.autopilot.landed_state

    @property
    def failsafe(self) -> bool:
        """True after the offboard-loss failsafe engaged (until the next mode change)."""
        return self.world.autopilot.failsafe

    def battery(self) -> BatteryState:
        return self.world.battery()

    def distance_m(self) -> float:
        """DISTANCE_SENSOR: downward LiDAR range, m."""
        return self.world.lidar_range_m()

    def statustexts(self) -> list[StatusText]:
        """STATUSTEXTs announced since the last call."""
        texts, self._text_cursor = self.world.autopilot.statustexts_after(self._text_cursor)
        return texts

    # ------------------------------------------------------------------ camera and truth
    def camera_output(self, *, render: bool = True) -> list[SimFrame]:
        """Frames delivered by now (capture time + latency <= t_s), each once, oldest first; with
        ``render=False`` image-mode frames keep their ``render_job`` (render them with
        :meth:`render_frame`, e.g. only where the detector will look)."""
        return self.world.delivered_frames(render=render)

    def render_frame(self, frame: SimFrame, *, window: tuple[int, int, int, int] | None = None) -> ImageU8:
        """The image of an unrendered frame (:meth:`sitl_sim.camera.SimCamera.render`: exact inside
        ``window``, flat grey outside)."""
        camera = self.world.camera
        if camera is None or frame.render_job is None:
            raise ValueError("render_frame() needs an image-mode frame that has not been rendered")
        return camera.render(frame.render_job, window=window)

    def next_frame_delivery_s(self) -> float:
        """Delivery time of the next frame already captured (inf if none)."""
        return self.world.next_delivery_s()

    def truth(self) -> SitlTruth:
        w = self.world
        return SitlTruth(
            t_s=w.t_s,
            pad=w.pad_pose(),
            wind_ned_m_s=w.wind.wind_ned_m_s,
            touchdowns=tuple(w.touchdowns),
            attached=None if w.attached is None else w.attached.value,
        )

    # ------------------------------------------------------------------ MAVLink, byte for byte
    def mavlink_exchange(self, data: bytes) -> list[bytes]:
        """Feed bytes as if received over UDP; return the autopilot's immediate replies and any telemetry
        due by now (packets, in order). The same link object the real-time driver uses."""
        if self._link is None:
            self._link = Px4MavlinkLink(self.world)
        out = self._link.receive(data)
        out.extend(self._link.poll())
        return out

    @property
    def link(self) -> Px4MavlinkLink:
        """The MAVLink layer over this world (created on first use)."""
        if self._link is None:
            self._link = Px4MavlinkLink(self.world)
        return self._link
