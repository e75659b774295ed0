"""[wind]: the companion's wind handling: the disturbance observer, its feed-forward and the yaw policy.

The observer (companion.core.control.disturbance) reads only telemetry: attitude, acceleration and
velocity, and the velocity set points the companion itself sent. ``autopilot_vel_p_1_s`` and
``autopilot_acc_hor_m_s2`` must match the autopilot's MPC_XY_VEL_P_ACC and MPC_ACC_HOR: the
feed-forward is expressed through the autopilot's velocity P term.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["WindConfig"]


@dataclass(frozen=True, kw_only=True)
class WindConfig:
    observer_tau_s: float = param(
        0.5,
        unit="s",
        min=0.05,
        max=10.0,
        description="Time constant of the disturbance observer's low-pass filters",
    )
    feed_forward: bool = param(
        True,
        unit="-",
        description="Add the observed unrejected disturbance to the horizontal velocity set point, "
        "through the autopilot's velocity P gain (offset-free tracking while its integrator catches up)",
    )
    feed_forward_max_m_s: float = param(
        2.0, unit="m/s", min=0.0, max=10.0, description="Cap on the feed-forward's horizontal velocity"
    )
    autopilot_vel_p_1_s: float = param(
        1.8, unit="1/s", min=0.1, max=10.0, description="The autopilot's MPC_XY_VEL_P_ACC"
    )
    autopilot_acc_hor_m_s2: float = param(
        3.0, unit="m/s^2", min=0.5, max=15.0, description="The autopilot's MPC_ACC_HOR"
    )
    yaw_into_wind: bool = param(
        True,
        unit="-",
        description="Turn the nose into the observed wind (the camera's long image axis along it, the "
        "axis the drone leans on) while tracking and station keeping",
    )
    yaw_min_drag_m_s2: float = param(
        0.5,
        unit="m/s^2",
        min=0.0,
        max=10.0,
        description="Observed wind drag below which the heading is left alone (about 5 m/s of wind on "
        "the default 4 kg drone)",
    )
    yaw_gain_1_s: float = param(
        1.0, unit="1/s", min=0.0, max=10.0, description="Heading-rate command per radian of heading error"
    )
    yaw_rate_max_rad_s: float = param(
        0.5, unit="rad/s", min=0.0, max=6.0, description="Cap on the wind-yaw heading rate (PX4: 0.785)"
    )
    approach_from_downwind: bool = param(
        False,
        unit="-",
        description="ALIGN comes in from downwind: first to a point approach_offset_m downwind of the pad "
        "(along the observed wind, once its drag exceeds yaw_min_drag_m_s2), then onto the pad into the wind",
    )
    approach_offset_m: float = param(
        1.0,
        unit="m",
        min=0.1,
        max=20.0,
        description="How far downwind of the pad the approach from downwind begins",
    )
    upwind_hold: bool = param(
        False,
        unit="-",
        description="While tracking the pad (ALIGN, GATHER, LAND, REACQUIRE), hold a point upwind of it, "
        "upwind_hold_fraction x the height above the pad x the observed drag / g away, so the camera, "
        "tilted downwind by the lean into the wind, sees the pad near the image centre instead of at its "
        "edge; the point meets the pad at touchdown (false: hold over the pad)",
    )
    upwind_hold_descent: bool = param(
        True,
        unit="-",
        description="Keep the upwind hold in LAND's descent too, the point closing on the pad ahead of the "
        "plan's height (false: LAND tracks the pad itself)",
    )
    upwind_hold_fraction: float = param(
        1.0,
        unit="-",
        min=0.0,
        max=2.0,
        description="Share of the lean's image offset the upwind hold takes out (1: the pad on the "
        "camera's axis at the trim lean; 0: over the pad)",
    )
    upwind_hold_max_m: float = param(
        2.5,
        unit="m",
        min=0.0,
        max=20.0,
        description="Cap on the upwind hold's horizontal distance from the pad",
    )
    lull_gate: bool = param(
        False,
        unit="-",
        description="Descend only in a lull: in LAND above lull_commit_height_m the landing cost (J2) is "
        "held off, the drone waiting at land_wait_height_m, while the observed drag exceeds its slow mean "
        "by more than lull_gust_fraction (a gust: the lean grows, the pad nears the image edge); below "
        "that height the descent is committed",
    )
    lull_tau_s: float = param(
        15.0,
        unit="s",
        min=1.0,
        max=300.0,
        description="Time constant of the observed drag's slow mean, the wind a gust is measured against",
    )
    lull_gust_fraction: float = param(
        0.25,
        unit="-",
        min=0.0,
        max=5.0,
        description="Drag above its slow mean by this share counts as a gust (drag grows with the square "
        "of the airspeed: 0.25 is about 12 % more wind)",
    )
    lull_commit_height_m: float = param(
        0.8,
        unit="m",
        min=0.0,
        max=10.0,
        description="Below this height above the pad a gust no longer holds the descent off",
    )
    gale_tau_s: float = param(
        60.0,
        unit="s",
        min=5.0,
        max=600.0,
        description="Time constant of the observed drag's gale mean (a running average over the flight until "
        "this long), the wind's strength that gale_drag_m_s2 is compared with: steadier than lull_tau_s's "
        "slow mean, which turbulence moves by some 20 %",
    )
    gale_drag_m_s2: float = param(
        4.8,
        unit="m/s^2",
        min=0.0,
        max=20.0,
        description="Gale mean drag (gale_tau_s) at or above which MPC-NE's descent gate "
        "(mission.descent_gate) does not wait for a level window and the drone descends as without the "
        "gate: in a gale the wait lets gusts carry the drone past LAND's drift limit and the lean turn the "
        "camera off the pad, and each climb back spends a retry. 4.8 m/s^2 lies between the gale means "
        "seen at the landing gate at 12 and at 15 m/s of wind on the default 4 kg drone (0: off)",
    )
    gale_min_observed_s: float = param(
        20.0,
        unit="s",
        min=0.0,
        max=600.0,
        description="Seconds of drag samples before the gale mean may count as a gale (a shorter mean is "
        "mostly turbulence)",
    )
    drift_allowance_m_per_m_s2: float = param(
        0.1,
        unit="m/(m/s^2)",
        min=0.0,
        max=1.0,
        description="LAND's drift limit (mission.land_offset_max_m) grows by this much per m/s^2 of the "
        "drag's slow mean above drift_allowance_from_m_s2: in a gale the turbulence moves the drone further "
        "than in a breeze, and a 2 m pad takes it (0: the limit as configured)",
    )
    drift_allowance_from_m_s2: float = param(
        2.0,
        unit="m/s^2",
        min=0.0,
        max=20.0,
        description="Mean drag above which the drift allowance starts (2 m/s^2: about 9 m/s of wind on the "
        "default 4 kg drone)",
    )
    drift_allowance_max_m: float = param(
        0.4, unit="m", min=0.0, max=5.0, description="Cap on the drift allowance"
    )
    lean_ride_out_s: float = param(
        3.0,
        unit="s",
        min=0.0,
        max=30.0,
        description="Ride out a pad loss the drone's own lean explains: while the filtered pad lies outside "
        "the fixed camera's image at the drone's current attitude (a gust tilts the camera off it), the "
        "mission waits this long (instead of mission.pad_lost_align_s / pad_lost_descent_s) before it "
        "searches or climbs back, tracking the filtered pad and still checking the drift against it; a loss "
        "the attitude does not explain keeps the configured limits (0: off; no effect with a gimbal). "
        "3 s: with rendered frames the tag leaves the leaning camera's view in the last half metre, and "
        "climbing away from a deck rising into the drone made gentle contacts into bounces",
    )
