"""[sim]: the software-in-the-loop world: scenario, wind, drone, PX4-like autopilot, boat, contact, camera.

Parameters named after a PX4 parameter say so in their description (``PX4 MPC_XY_VEL_MAX``); their
defaults are PX4's multicopter defaults unless the description says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["SimConfig"]


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    # --- world --------------------------------------------------------------------------------
    scenario: str = param(
        "paper-gazebo",
        unit="-",
        choices=("calm", "paper-gazebo", "harsh", "irregular", "rough", "swell", "trace:"),
        description="Deck-motion scenario (sitl_sim.seas); trace:FILE plays a recorded deck (CSV, MCAP, "
        "ROS bag; FILE@/topic picks a pose topic)",
    )
    seed: int = param(0, unit="-", min=0, max=2**31 - 1, description="Seed of every random process")
    physics_dt_s: float = param(
        0.01, unit="s", min=0.001, max=0.05, description="Largest physics step (events split steps)"
    )
    # --- wind ---------------------------------------------------------------------------------
    wind_mean_m_s: float = param(
        7.0, unit="m/s", min=0.0, max=20.0, description="Mean wind speed (turbulence on top)"
    )
    wind_from_rad: float = param(
        0.0, unit="rad", min=-3.2, max=3.2, description="Direction the mean wind blows from (0 = north)"
    )
    turbulence_scale: float = param(
        1.0,
        unit="-",
        min=0.0,
        max=3.0,
        description="Multiplier on the Dryden low-altitude turbulence intensities (0 = no turbulence)",
    )
    gust_rate_hz: float = param(
        0.05, unit="Hz", min=0.0, max=1.0, description="Mean rate of discrete (1-cosine) gusts"
    )
    gust_max_fraction: float = param(
        0.4, unit="-", min=0.0, max=2.0, description="Largest gust amplitude as a fraction of the mean wind"
    )
    gust_duration_s: float = param(3.0, unit="s", min=0.2, max=30.0, description="Duration of one gust")
    # --- ship air-wake (sitl_sim.airwake: the model and its sources) ----------------------------
    airwake: bool = param(
        False,
        unit="-",
        description="Add the wake of a superstructure forward of the pad (shear layer, recirculation, "
        "updraft at its face, downdraft at reattachment, shear-layer turbulence) to the wind",
    )
    airwake_height_m: float = param(
        2.5, unit="m", min=0.5, max=30.0, description="Superstructure height above the deck (H)"
    )
    airwake_distance_m: float = param(
        4.0,
        unit="m",
        min=0.0,
        max=100.0,
        description="From the superstructure's aft face to the pad centre, along the boat's heading",
    )
    airwake_width_m: float = param(
        6.0, unit="m", min=0.5, max=50.0, description="Superstructure width (the wake's width)"
    )
    airwake_reattach_heights: float = param(
        1.5,
        unit="-",
        min=0.3,
        max=10.0,
        description="Where the shear layer reaches the deck, in superstructure heights aft of its face",
    )
    airwake_deficit: float = param(
        0.6,
        unit="-",
        min=0.0,
        max=1.2,
        description="Fraction of the headwind lost below the shear layer (above 1: reversed flow)",
    )
    airwake_updraft: float = param(
        0.10, unit="-", min=0.0, max=1.0, description="Updraft along the aft face, fraction of the wind"
    )
    airwake_downdraft: float = param(
        0.15, unit="-", min=0.0, max=1.0, description="Downdraft about reattachment, fraction of the wind"
    )
    airwake_turbulence: float = param(
        0.15, unit="-", min=0.0, max=1.0, description="Shear-layer turbulence std, fraction of the wind"
    )
    # --- drone --------------------------------------------------------------------------------
    mass_kg: float = param(4.0, unit="kg", min=3.6, max=4.5, description="Take-off mass of the quadrotor")
    thrust_to_weight: float = param(
        2.0,
        unit="-",
        min=1.2,
        max=5.0,
        description="Maximum collective thrust over weight (PX4 has no parameter for it; MPC_THR_MAX "
        "caps the fraction used). 2 is typical of a 2-4 kg survey quadrotor",
    )
    drag_quadratic_n_s2_m2: float = param(
        0.08,
        unit="N s^2/m^2",
        min=0.0,
        max=2.0,
        description="Air drag 0.5*rho*Cd*A on the air-relative speed (0.08: Cd*A ~ 0.13 m^2, a 4 kg "
        "quadrotor's frontal area; with the linear term, 12 m/s of wind costs 3.5 m/s^2 and 19.5 deg of "
        "lean, and the tilt limit holds station up to ~21 m/s: `zerotilt bench wind` prints the table)",
    )
    drag_linear_n_s_m: float = param(
        0.2, unit="N s/m", min=0.0, max=5.0, description="Rotor (induced) drag, linear in air speed"
    )
    attitude_tau_s: float = param(
        0.12, unit="s", min=0.01, max=1.0, description="Time constant of the first-order roll/pitch response"
    )
    yaw_rate_tau_s: float = param(
        0.2, unit="s", min=0.01, max=2.0, description="Time constant of the first-order yaw-rate response"
    )
    gear_height_m: float = param(
        0.2, unit="m", min=0.0, max=1.0, description="Landing gear contact below the centre of gravity"
    )
    start_alt_m: float = param(
        0.0,
        unit="m",
        min=0.0,
        max=100.0,
        description="0 = start landed and disarmed on the home platform; > 0 = start armed, hovering (HOLD)",
    )
    home_platform_radius_m: float = param(
        1.5, unit="m", min=0.2, max=20.0, description="Static take-off platform at the NED origin, z = 0"
    )
    # --- PX4 controller and commander (names are the PX4 parameters) ---------------------------
    mpc_xy_vel_max_m_s: float = param(12.0, unit="m/s", min=0.5, max=20.0, description="PX4 MPC_XY_VEL_MAX")
    mpc_z_vel_max_up_m_s: float = param(3.0, unit="m/s", min=0.5, max=8.0, description="PX4 MPC_Z_VEL_MAX_UP")
    mpc_z_vel_max_dn_m_s: float = param(1.5, unit="m/s", min=0.5, max=4.0, description="PX4 MPC_Z_VEL_MAX_DN")
    mpc_acc_hor_m_s2: float = param(3.0, unit="m/s^2", min=0.5, max=15.0, description="PX4 MPC_ACC_HOR")
    mpc_acc_up_max_m_s2: float = param(4.0, unit="m/s^2", min=1.0, max=15.0, description="PX4 MPC_ACC_UP_MAX")
    mpc_acc_down_max_m_s2: float = param(
        3.0, unit="m/s^2", min=1.0, max=15.0, description="PX4 MPC_ACC_DOWN_MAX"
    )
    mpc_tiltmax_air_rad: float = param(
        0.785, unit="rad", min=0.1, max=1.5, description="PX4 MPC_TILTMAX_AIR (45 deg)"
    )
    mpc_xy_vel_p_acc: float = param(1.8, unit="1/s", min=0.1, max=10.0, description="PX4 MPC_XY_VEL_P_ACC")
    mpc_xy_vel_i_acc: float = param(0.4, unit="1/s^2", min=0.0, max=10.0, description="PX4 MPC_XY_VEL_I_ACC")
    mpc_z_vel_p_acc: float = param(4.0, unit="1/s", min=0.1, max=20.0, description="PX4 MPC_Z_VEL_P_ACC")
    mpc_z_vel_i_acc: float = param(2.0, unit="1/s^2", min=0.0, max=10.0, description="PX4 MPC_Z_VEL_I_ACC")
    mpc_xy_p: float = param(0.95, unit="1/s", min=0.1, max=5.0, description="PX4 MPC_XY_P")
    mpc_z_p: float = param(1.0, unit="1/s", min=0.1, max=5.0, description="PX4 MPC_Z_P")
    mpc_land_speed_m_s: float = param(0.7, unit="m/s", min=0.2, max=3.0, description="PX4 MPC_LAND_SPEED")
    mpc_yawrauto_max_rad_s: float = param(
        0.785, unit="rad/s", min=0.1, max=6.0, description="PX4 MPC_YAWRAUTO_MAX (45 deg/s)"
    )
    mis_takeoff_alt_m: float = param(2.5, unit="m", min=0.5, max=50.0, description="PX4 MIS_TAKEOFF_ALT")
    com_of_loss_t_s: float = param(
        1.0, unit="s", min=0.1, max=60.0, description="PX4 COM_OF_LOSS_T: offboard setpoint timeout"
    )
    com_obl_rc_act: str = param(
        "hold",
        unit="-",
        choices=("hold", "land"),
        description="PX4 COM_OBL_RC_ACT: action when the offboard setpoints stop",
    )
    com_disarm_land_s: float = param(
        2.0, unit="s", min=0.0, max=20.0, description="PX4 COM_DISARM_LAND: auto-disarm after landing (0 off)"
    )
    land_detect_s: float = param(
        0.5, unit="s", min=0.05, max=5.0, description="Contact time before the land detector reports landed"
    )
    # --- battery ------------------------------------------------------------------------------
    battery_capacity_mah: float = param(
        16000.0, unit="mAh", min=500.0, max=100000.0, description="Battery capacity"
    )
    battery_cells: int = param(
        6, unit="-", min=1, max=14, description="Series cells (4.2 V full, 3.5 V empty)"
    )
    battery_hover_current_a: float = param(
        22.0, unit="A", min=1.0, max=200.0, description="Current drawn at hover thrust (scales with thrust)"
    )
    # --- MAVLink (PX4 SITL's onboard link) ------------------------------------------------------
    system_id: int = param(1, unit="-", min=1, max=255, description="Autopilot system id")
    component_id: int = param(1, unit="-", min=1, max=255, description="Autopilot component id")
    mavlink_bind_host: str = param("127.0.0.1", unit="-", description="Address the autopilot listens on")
    mavlink_bind_port: int = param(
        14580,
        unit="-",
        min=0,
        max=65535,
        description="UDP port the autopilot listens on (PX4 SITL: 14580; 0 = any free port)",
    )
    mavlink_remote_host: str = param(
        "127.0.0.1",
        unit="-",
        description="Where the autopilot sends until it hears a peer (then it replies to the peer)",
    )
    mavlink_remote_port: int = param(
        14540, unit="-", min=1, max=65535, description="UDP port of the companion (PX4 SITL: 14540)"
    )
    mavlink_signing_key_hex: str = param(
        "",
        unit="-",
        description="MAVLink 2 signing key, 64 hex digits; empty = no signing. When set the autopilot "
        "signs what it sends and drops unsigned or badly signed packets (counted)",
    )
    rate_heartbeat_hz: float = param(1.0, unit="Hz", min=0.0, max=10.0, description="HEARTBEAT rate")
    rate_attitude_hz: float = param(100.0, unit="Hz", min=0.0, max=250.0, description="ATTITUDE rate")
    rate_local_position_ned_hz: float = param(
        30.0, unit="Hz", min=0.0, max=250.0, description="LOCAL_POSITION_NED rate"
    )
    rate_odometry_hz: float = param(30.0, unit="Hz", min=0.0, max=250.0, description="ODOMETRY rate")
    rate_extended_sys_state_hz: float = param(
        5.0, unit="Hz", min=0.0, max=50.0, description="EXTENDED_SYS_STATE rate"
    )
    rate_distance_sensor_hz: float = param(
        10.0, unit="Hz", min=0.0, max=100.0, description="DISTANCE_SENSOR rate"
    )
    rate_sys_status_hz: float = param(1.0, unit="Hz", min=0.0, max=10.0, description="SYS_STATUS rate")
    rate_battery_status_hz: float = param(
        1.0, unit="Hz", min=0.0, max=10.0, description="BATTERY_STATUS rate"
    )
    rate_global_position_int_hz: float = param(
        10.0, unit="Hz", min=0.0, max=100.0, description="GLOBAL_POSITION_INT rate (from the home lat/lon)"
    )
    rate_gps_raw_int_hz: float = param(5.0, unit="Hz", min=0.0, max=50.0, description="GPS_RAW_INT rate")
    rate_home_position_hz: float = param(0.5, unit="Hz", min=0.0, max=10.0, description="HOME_POSITION rate")
    rate_gimbal_device_attitude_status_hz: float = param(
        50.0,
        unit="Hz",
        min=0.0,
        max=250.0,
        description="GIMBAL_DEVICE_ATTITUDE_STATUS rate (sent only with gimbal_mode = stabilised): the "
        "camera platform's attitude, which the companion interpolates to each frame's capture time",
    )
    mavlink_lock_remote: bool = param(
        False,
        unit="-",
        description="Lock the onboard link to mavlink_remote_host:port from the start (a known companion); "
        "otherwise to the sender of the first HEARTBEAT",
    )
    mavlink_gcs_enabled: bool = param(
        True,
        unit="-",
        description="Serve a ground-station MAVLink instance beside the onboard one (as PX4 SITL)",
    )
    mavlink_gcs_bind_port: int = param(
        18570,
        unit="-",
        min=0,
        max=65535,
        description="UDP port of the ground-station instance (PX4 SITL: 18570; any free port if taken)",
    )
    mavlink_gcs_remote_host: str = param(
        "127.0.0.1", unit="-", description="Where the ground-station instance announces itself"
    )
    mavlink_gcs_remote_port: int = param(
        14550,
        unit="-",
        min=1,
        max=65535,
        description="UDP port of the ground station (QGroundControl: 14550)",
    )
    home_lat_deg: float = param(
        47.397742, unit="deg", min=-90.0, max=90.0, description="Latitude of the local origin (home)"
    )
    home_lon_deg: float = param(
        8.545594, unit="deg", min=-180.0, max=180.0, description="Longitude of the local origin (home)"
    )
    home_alt_amsl_m: float = param(
        488.0, unit="m", min=-500.0, max=9000.0, description="Altitude above mean sea level of home"
    )
    # --- boat and deck --------------------------------------------------------------------------
    boat_pos_ned_m: tuple[float, ...] = param(
        (8.0, 0.0, 0.0),
        unit="m",
        min=-1000.0,
        max=1000.0,
        length=3,
        description="Station-keeping point of the pad centre (z: mean pad height, NED down)",
    )
    boat_yaw_rad: float = param(0.0, unit="rad", min=-3.2, max=3.2, description="Mean heading of the boat")
    boat_drift_std_m: float = param(
        0.5, unit="m", min=0.0, max=20.0, description="Std of the slow horizontal station-keeping drift"
    )
    boat_drift_tau_s: float = param(
        60.0, unit="s", min=1.0, max=3600.0, description="Correlation time of the drift"
    )
    boat_yaw_drift_std_rad: float = param(
        0.03, unit="rad", min=0.0, max=1.0, description="Std of the slow heading wander"
    )
    deck_size_m: float = param(8.0, unit="m", min=2.0, max=100.0, description="Edge of the square deck")
    sea_z_ned_m: float = param(
        3.0, unit="m", min=0.5, max=50.0, description="Sea surface, NED down coordinate (below the pad)"
    )
    # --- contact --------------------------------------------------------------------------------
    contact_max_tilt_rad: float = param(
        0.349, unit="rad", min=0.01, max=1.5, description="Deck tilt beyond which a touchdown tips (20 deg)"
    )
    contact_max_impact_m_s: float = param(
        1.5, unit="m/s", min=0.1, max=10.0, description="Relative normal speed beyond which it tips"
    )
    contact_max_slide_m_s: float = param(
        1.0,
        unit="m/s",
        min=0.05,
        max=10.0,
        description="Relative speed along the deck beyond which it slides",
    )
    # --- camera and LiDAR -----------------------------------------------------------------------
    camera_mode: str = param(
        "pose",
        unit="-",
        choices=("pose", "image", "off"),
        description="pose = true pad pose + noise (fast); image = rendered frames; off = no camera",
    )
    camera_jitter_s: float = param(
        0.003, unit="s", min=0.0, max=0.05, description="Std of the frame-interval jitter around 1/frame rate"
    )
    camera_drop_prob: float = param(
        0.02, unit="-", min=0.0, max=0.9, description="Probability a frame is lost"
    )
    camera_latency_s: float = param(
        0.04, unit="s", min=0.0, max=1.0, description="Mean capture-to-delivery latency"
    )
    camera_latency_jitter_s: float = param(
        0.005, unit="s", min=0.0, max=0.2, description="Std of the capture-to-delivery latency"
    )
    camera_max_range_m: float = param(
        30.0, unit="m", min=1.0, max=200.0, description="Pose mode: no detection beyond this range"
    )
    pose_noise_rad: float = param(
        0.02, unit="rad", min=0.0, max=0.5, description="Pose mode: uniform +- noise on each angle (paper)"
    )
    pose_noise_range_frac: float = param(
        0.005, unit="-", min=0.0, max=0.2, description="Pose mode: position noise std per metre of range"
    )
    image_noise_std: float = param(
        3.0, unit="DN", min=0.0, max=50.0, description="Image mode: additive pixel noise std"
    )
    image_blur_px_per_rad_s: float = param(
        20.0, unit="px s/rad", min=0.0, max=500.0, description="Image mode: blur length per unit body rate"
    )
    image_exposure_drift: float = param(
        0.15, unit="-", min=0.0, max=1.0, description="Image mode: std of the slow exposure gain change"
    )
    gimbal_mode: str = param(
        "fixed",
        unit="-",
        choices=("fixed", "stabilised"),
        description="fixed = the camera tilts with the drone; stabilised = a roll/pitch gimbal holds it "
        "level and each frame carries the camera's measured roll and pitch",
    )
    gimbal_tau_s: float = param(
        0.03,
        unit="s",
        min=0.0,
        max=1.0,
        description="Gimbal lag: the camera keeps body rate x this of tilt (a first-order follower's "
        "error on a ramp)",
    )
    gimbal_range_rad: float = param(
        0.70,
        unit="rad",
        min=0.0,
        max=1.6,
        description="Gimbal travel either way about roll and pitch (40 deg); beyond it the camera tilts",
    )
    gimbal_angle_noise_rad: float = param(
        0.002,
        unit="rad",
        min=0.0,
        max=0.1,
        description="Std of the error in the camera roll and pitch the gimbal reports with each frame",
    )
    frame_host: str = param("127.0.0.1", unit="-", description="Frame socket address (real-time mode)")
    frame_port: int = param(
        5601, unit="-", min=0, max=65535, description="Frame socket TCP port (0 = any free port)"
    )
    lidar_max_m: float = param(40.0, unit="m", min=1.0, max=200.0, description="LiDAR maximum range")
    lidar_noise_m: float = param(0.02, unit="m", min=0.0, max=1.0, description="LiDAR range noise std")
