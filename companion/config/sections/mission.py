"""[mission]: the landing state machine's thresholds (companion.core.mission)."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["MissionConfig"]


@dataclass(frozen=True, kw_only=True)
class MissionConfig:
    auto_engage: bool = param(
        False,
        unit="-",
        description="Take over by ourselves: once preflight passes, arm and take off on the ground or ask "
        "OFFBOARD in the air (what the simulation configs set). Off (the default for a vehicle): never "
        "arm, never take off; wait, streaming hold setpoints once airborne, until the pilot switches to "
        "OFFBOARD or the ground station sends MAV_CMD_USER_1 (31010) with param1 = 1",
    )
    gcs_values_rate_hz: float = param(
        2.0,
        unit="Hz",
        min=0.0,
        max=20.0,
        description="Rate of the NAMED_VALUE_FLOATs to the ground station (deck tilt, predicted tilt at "
        "touchdown, predictor skill and confidence, phase); 0 = none",
    )
    gcs_landing_target: bool = param(
        False,
        unit="-",
        description="Send LANDING_TARGET (MAV_FRAME_LOCAL_NED, position valid) for every pad detection, for "
        "PX4's precision landing to monitor or fall back on",
    )
    hover_height_m: float = param(
        3.0, unit="m", min=0.5, max=30.0, description="Height above the pad to hover while gathering"
    )
    heave_envelope_sigmas: float = param(
        3.0,
        unit="-",
        min=0.0,
        max=10.0,
        description="Heave-aware waiting: the deck's heave envelope is this many standard deviations of "
        "its observed heave about the filtered pad height (a Gaussian sea's crests pass 3 sigma about "
        "1 % of the time); every waiting height (hover, the J2-off wait in LAND, the reacquire climb) "
        "is at least heave_clearance_m above that envelope. 0 = the configured heights alone",
    )
    heave_clearance_m: float = param(
        1.0,
        unit="m",
        min=0.0,
        max=20.0,
        description="Heave-aware waiting: height of the drone's position reference above the deck's "
        "heave envelope while it waits (the landing gear's height plus the distance the jerk-limited "
        "drone needs to react to an unforeseen rise)",
    )
    heave_std_prior_m: float = param(
        1.0,
        unit="m",
        min=0.0,
        max=10.0,
        description="Heave-aware waiting: the heave standard deviation assumed until heave_settle_s of "
        "observations have measured it (a few seconds of a 7 s sea show half a wave: a drone 3 m over a "
        "rough deck was hit in the first seconds, tuning seeds); the larger of the two is used",
    )
    deck_guard_m: float = param(
        1.0,
        unit="m",
        min=0.0,
        max=10.0,
        description="Rising-deck guard while waiting: the least predicted clearance between the landing "
        "gear and the deck over the MPC horizon; a crest predicted closer raises the waiting height "
        "(0 = off: the waiting height over the mean deck alone)",
    )
    heave_settle_s: float = param(
        10.0,
        unit="s",
        min=0.0,
        max=600.0,
        description="Heave-aware waiting: observation time after which the measured heave alone counts",
    )
    heave_window_s: float = param(
        30.0,
        unit="s",
        min=1.0,
        max=600.0,
        description="Time constant of the running heave statistics (several wave groups)",
    )
    descent_gate: bool = param(
        True,
        unit="-",
        description="Wait, then commit short (companion.core.mission.descent_gate): in LAND the drone "
        "waits descent_gate_wait_height_m over the mean deck (the rising-deck guard climbing away from "
        "crests), and J2 (the descent) is on only while a level, reachable contact is predicted within "
        "descent_gate_horizon_s; a committed descent with no such contact left above "
        "descent_gate_decision_m waves off and waits again. On: it lands more level and tips less on "
        "rough and harsh, at the price of longer waits after the landing gate (campaigns count wave-offs "
        "per landing beside the aborts)",
    )
    descent_gate_wait_height_m: float = param(
        2.0,
        unit="m",
        min=0.3,
        max=20.0,
        description="Descent gate: height of the position reference over the mean deck while waiting for a "
        "contact (crests come within a second's descent of it; deck_guard_m climbs away from higher ones)",
    )
    descent_gate_horizon_s: float = param(
        2.0,
        unit="s",
        min=0.1,
        max=10.0,
        description="Descent gate: how far ahead a contact may be to commit to it (the forecast is good for "
        "about a second; no further than the prediction the method asks for)",
    )
    descent_gate_tilt_deg: float = param(
        8.0,
        unit="deg",
        min=0.0,
        max=45.0,
        description="Descent gate: the deck tilt's upper bound (forecast + descent_gate_sigmas std per axis) "
        "at the contact a descent commits to",
    )
    descent_gate_keep_factor: float = param(
        1.25,
        unit="-",
        min=1.0,
        max=10.0,
        description="Descent gate: a committed descent keeps going while a contact within "
        "descent_gate_tilt_deg times this is predicted (hysteresis)",
    )
    descent_gate_sigmas: float = param(
        0.0,
        unit="-",
        min=0.0,
        max=5.0,
        description="Descent gate: standard deviations of the roll and pitch forecast added to their "
        "magnitudes in the tilt bound (0 = the forecast alone, as for estimators without std). On rough the "
        "default estimator's std is wider than its error, and with 1 the gate rarely finds a contact",
    )
    descent_gate_margin_s: float = param(
        0.2,
        unit="s",
        min=0.0,
        max=2.0,
        description="Descent gate: a contact is scored by the worst tilt bound within this much of it "
        "either side (the contact time is only tracked to about that)",
    )
    descent_gate_rise_max_m_s: float = param(
        1.5,
        unit="m/s",
        min=0.0,
        max=10.0,
        description="Descent gate: the fastest predicted deck rise at a contact to commit to (a deck "
        "coming up faster meets the drone hard)",
    )
    descent_gate_speed_m_s: float = param(
        1.3,
        unit="m/s",
        min=0.1,
        max=5.0,
        description="Descent gate: the descent speed a contact must be reachable at (PX4 MPC_Z_VEL_MAX_DN "
        "1.5 m/s less a margin)",
    )
    descent_gate_reaction_s: float = param(
        0.4,
        unit="s",
        min=0.0,
        max=5.0,
        description="Descent gate: time lost before the descent speed is reached (the setpoint lead and "
        "the jerk-limited acceleration)",
    )
    descent_gate_decision_m: float = param(
        0.3,
        unit="m",
        min=0.0,
        max=5.0,
        description="Descent gate: below this height of the gear above the deck a committed descent no "
        "longer waves off",
    )
    descent_gate_patience_deg_s: float = param(
        0.0,
        unit="deg/s",
        min=0.0,
        max=10.0,
        description="Descent gate: the tilt limit (descent_gate_tilt_deg, and the wave-off's hysteresis on "
        "it) grows at this rate after descent_gate_patience_delay_s in LAND since the landing gate opened, "
        "up to descent_gate_patience_max_deg more: a drone that has waited long takes a less level deck "
        "before its battery forces a landing without one (0 = a fixed limit)",
    )
    descent_gate_patience_delay_s: float = param(
        10.0,
        unit="s",
        min=0.0,
        max=600.0,
        description="Descent gate: time in LAND after the landing gate before the tilt limit grows",
    )
    descent_gate_patience_max_deg: float = param(
        4.0,
        unit="deg",
        min=0.0,
        max=20.0,
        description="Descent gate: the most the tilt limit grows by while waiting",
    )
    descent_gate_rise_margin_s: float = param(
        0.0,
        unit="s",
        min=0.0,
        max=2.0,
        description="Descent gate: a contact is judged by the deck's fastest predicted rise within this "
        "much of it either side (the contact time is only known to a few tenths of a second, and a deck "
        "rising faster than predicted meets the drone hard; 0 = the rise at the contact itself)",
    )
    descent_gate_clear_path: bool = param(
        False,
        unit="-",
        description="Descent gate: a contact qualifies only if the deck stays under the latest descent onto "
        "it (hold the height, then sink at descent_gate_speed_m_s to meet the deck then): a contact behind a "
        "crest the descending drone would meet first is no contact",
    )
    wait_hold_rise_m_s: float = param(
        0.0,
        unit="m/s",
        min=0.0,
        max=10.0,
        description="While waiting (J2 off), the drone does not descend towards its waiting height while the "
        "deck is predicted rising faster than this: it holds its height until the rise stops, so that a "
        "drone sinking to its wait does not meet a crest coming up faster than it can climb. 0 = off",
    )
    hold_until_heave_settled: bool = param(
        False,
        unit="-",
        description="Heave-aware waiting: until the heave has been observed for heave_settle_s the drone "
        "does not descend towards its waiting height (it may climb): the deck of the first seconds may be "
        "the trough of a swing of several metres, and the next crest rises faster than the drone climbs",
    )
    deck_guard_sigmas: float = param(
        0.0,
        unit="-",
        min=0.0,
        max=5.0,
        description="Rising-deck guard while waiting: standard deviations of the heave forecast the deck is "
        "assumed higher by (its forecast is good to about 0.3 m at 0.5 s and 0.6 m at 1 s on rough; an "
        "under-forecast crest met a drone descending to its waiting height). 0 = the forecast alone",
    )
    descent_gate_max_drag_m_s2: float = param(
        0.0,
        unit="m/s^2",
        min=0.0,
        max=50.0,
        description="Descent gate: no wait while the wind estimate's slow mean drag is at or above this "
        "(the drone then descends as without the gate); in a gale the wait lets the wind drift it off the "
        "pad. About 2 m/s^2 at 9 m/s of wind, growing with its square (0: the gate whatever the wind)",
    )
    search_alt_max_m: float = param(
        15.0, unit="m", min=1.0, max=100.0, description="Highest altitude to climb to while searching"
    )
    pad_filter_tau_s: float = param(
        2.0,
        unit="s",
        min=0.05,
        max=60.0,
        description="Time constant of the low-pass on the observed pad position (heave, noise)",
    )
    takeoff_alt_m: float = param(
        2.0, unit="m", min=0.5, max=50.0, description="Altitude above home to climb to after take-off"
    )
    climb_rate_m_s: float = param(
        1.0, unit="m/s", min=0.1, max=5.0, description="Vertical speed while taking off and searching"
    )
    takeoff_timeout_s: float = param(
        30.0, unit="s", min=1.0, max=600.0, description="Give up when take-off does not reach takeoff_alt_m"
    )
    station_keeping_gain_1_s: float = param(
        1.0,
        unit="1/s",
        min=0.0,
        max=5.0,
        description="While climbing or stopped without the MPC in take-off, search and reacquire, the "
        "horizontal velocity asked for is this gain times the drift from where that phase began "
        "(0 = plain zero velocity; the wind then carries the drone off while PX4's integrator winds up)",
    )
    station_keeping_speed_max_m_s: float = param(
        1.5, unit="m/s", min=0.0, max=10.0, description="Cap on the station-keeping horizontal speed"
    )
    search_timeout_s: float = param(
        120.0, unit="s", min=1.0, max=3600.0, description="Give up the search (abort to hold) after this"
    )
    preflight_timeout_s: float = param(
        60.0, unit="s", min=1.0, max=3600.0, description="Give up when preflight checks do not pass in time"
    )
    heartbeat_timeout_s: float = param(
        3.0,
        unit="s",
        min=0.1,
        max=30.0,
        description="Autopilot HEARTBEAT (1 Hz) older than this: link lost (3 missed beats)",
    )
    link_loss_timeout_s: float = param(
        1.0,
        unit="s",
        min=0.1,
        max=30.0,
        description="UAV telemetry older than this while commanding: link lost (FAILSAFE: stop commanding). "
        "Set to PX4's COM_OF_LOSS_T, so a stall or drop shorter than the autopilot's own offboard-loss "
        "timeout does not end the landing",
    )
    telemetry_timeout_s: float = param(
        0.5, unit="s", min=0.05, max=30.0, description="UAV state older than this: telemetry stale"
    )
    frame_timeout_s: float = param(
        1.0, unit="s", min=0.05, max=30.0, description="No camera frame for this long: camera not ready"
    )
    align_offset_m: float = param(
        0.3, unit="m", min=0.01, max=10.0, description="Horizontal offset to the pad that counts as aligned"
    )
    align_speed_m_s: float = param(
        0.3, unit="m/s", min=0.01, max=10.0, description="Horizontal speed relative to the pad while aligned"
    )
    align_height_tol_m: float = param(
        0.5, unit="m", min=0.05, max=10.0, description="Height error to hover_height_m that counts as there"
    )
    align_settle_s: float = param(
        2.0, unit="s", min=0.0, max=60.0, description="Stay aligned this long before gathering"
    )
    pad_lost_align_s: float = param(
        2.0, unit="s", min=0.1, max=60.0, description="Pad unseen this long while aligning/gathering: search"
    )
    pad_lost_descent_s: float = param(
        1.0, unit="s", min=0.05, max=60.0, description="Pad unseen this long while landing: climb back"
    )
    reacquire_resume: bool = param(
        True,
        unit="-",
        description="Pad lost during descent (REACQUIRE): resume the descent straight from the climb once "
        "the pad is steadily back in view, centred and the predictor trusted, instead of climbing to "
        "hover_height_m and aligning and gathering again; back at hover height with the predictor "
        "trusted, straight to GATHER's landing gate without ALIGN's settle (false: the climb and ALIGN)",
    )
    reacquire_track_pad: bool = param(
        True,
        unit="-",
        description="REACQUIRE climbs back, once land_wait_height_m above the pad (straight up below it), "
        "with the MPC tracking the pad's last known position at hover_height_m (J1 only) instead of "
        "straight up holding the spot where it began, which the wind carried 0.3-0.4 m further off the "
        "pad before it was back in view (false: the straight climb all the way)",
    )
    reacquire_resume_s: float = param(
        0.5,
        unit="s",
        min=0.0,
        max=10.0,
        description="The pad must be seen (every observation within reacquire_seen_age_s of the last), "
        "within reacquire_resume_offset_m and land_speed_max_m_s, with the predictor trusted, this long "
        "without a break before a reacquire resumes the descent",
    )
    reacquire_seen_age_s: float = param(
        0.2,
        unit="s",
        min=0.01,
        max=5.0,
        description="While reacquiring, a pad observation no older than this counts as the pad being in view "
        "(a few frames at 30 Hz: single missed detections do not restart reacquire_resume_s)",
    )
    reacquire_resume_offset_m: float = param(
        0.4,
        unit="m",
        min=0.01,
        max=10.0,
        description="Horizontal offset to the pad within which a reacquire may resume the descent; keep it "
        "below land_offset_max_m so a drift abort does not resume at once",
    )
    blind_height_m: float = param(
        0.4,
        unit="m",
        min=0.0,
        max=5.0,
        description="Below this height above the pad a lost pad no longer aborts (too close to see)",
    )
    land_wait_height_m: float = param(
        1.1,
        unit="m",
        min=0.2,
        max=10.0,
        description="Height above the pad to hold in LAND whenever J2 is off (prediction not trusted)",
    )
    land_offset_max_m: float = param(
        0.5, unit="m", min=0.01, max=10.0, description="Horizontal offset above which landing is aborted"
    )
    land_speed_max_m_s: float = param(
        0.5, unit="m/s", min=0.01, max=10.0, description="Relative horizontal speed for J2 to stay on"
    )
    confidence_lost_s: float = param(
        0.5, unit="s", min=0.0, max=60.0, description="Confidence lost this long during descent: wait again"
    )
    confidence_keep_factor: float = param(
        1.5,
        unit="-",
        min=1.0,
        max=10.0,
        description="Hysteresis: once landing, the predictor stays trusted until its online skill is worse "
        "than waves.confident_skill_* times this factor (or it is stale or not ready); without it a skill "
        "that hovers at the threshold sends the drone back to waiting again and again",
    )
    touchdown_confirm_s: float = param(
        0.3, unit="s", min=0.0, max=10.0, description="Landed state must hold this long to confirm touchdown"
    )
    touchdown_descent_m_s: float = param(
        0.3, unit="m/s", min=0.0, max=3.0, description="Downward speed asked for after contact, until disarm"
    )
    disarm_timeout_s: float = param(
        5.0, unit="s", min=0.1, max=60.0, description="Still armed this long after asking to disarm: abort"
    )
    mpc_overrun_limit: int = param(
        5, unit="-", min=1, max=100, description="Consecutive MPC budget overruns that count as a fault"
    )
    mpc_recover_timeout_s: float = param(
        10.0, unit="s", min=0.5, max=600.0, description="MPC still faulty this long in hold: abort"
    )
    mpc_recover_s: float = param(
        1.0, unit="s", min=0.0, max=60.0, description="MPC healthy this long after a fault: resume"
    )
    battery_land_frac: float = param(
        0.2, unit="-", min=0.0, max=1.0, description="Remaining battery fraction below which we land now"
    )
    battery_land_j2: bool = param(
        False,
        unit="-",
        description="Landing in LAND on low battery (battery_land_frac) keeps J2 on, without the descent "
        "gate's wait: MPC-NE's own descent onto the least tilted deck within its horizon, its touchdown "
        "speed bounded. False: straight onto the pad with J2 off, whatever the deck does (on a heaving "
        "deck, an impact at the deck's own vertical speed)",
    )
    max_reacquire: int = param(
        3, unit="-", min=0, max=100, description="Climb-back-and-reacquire retries before aborting"
    )
    max_confidence_drops: int = param(
        5, unit="-", min=0, max=100, description="Back-to-waiting retries before aborting"
    )
    max_mpc_faults: int = param(
        3, unit="-", min=0, max=100, description="MPC overruns/exceptions (hold episodes) before aborting"
    )
