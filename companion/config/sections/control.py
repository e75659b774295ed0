"""[control]: the MPC-NE controller (paper sec. III-B..D) and its baselines.

Weights are per horizon step (the sums of eq. 16 run over M_p steps). Positions are metres, headings
radians; the model's input is jerk (eq. 13-15), so input bounds are in m/s^3 (rad/s^3 for heading).
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["ControlConfig"]

Z_ALGORITHMS = (
    "newton",
    "LD_LBFGS",
    "LD_MMA",
    "LD_CCSAQ",
    "LD_SLSQP",
    "LD_TNEWTON_PRECOND_RESTART",
    "LD_VAR2",
)


@dataclass(frozen=True, kw_only=True)
class ControlConfig:
    rate_hz: float = param(20.0, unit="Hz", min=1.0, max=100.0, description="MPC iteration rate")
    budget_s: float = param(
        0.05, unit="s", min=0.001, max=1.0, description="Hard compute budget of one MPC iteration"
    )
    dt_pred_s: float = param(
        0.02,
        unit="s",
        min=0.001,
        max=0.1,
        description="Prediction step of the UAV model (eq. 14-15; the paper: 0.01 s). With M_p = 100 "
        "steps the horizon is 2 s: a descent from the waiting height and the level window it aims at fit "
        "in it (harsh seas: windows last ~0.5 s, the descent ~1 s)",
    )
    horizon_steps: int = param(100, unit="-", min=10, max=1000, description="Prediction horizon M_p (eq. 16)")
    control_steps: int = param(
        40, unit="-", min=1, max=1000, description="Control horizon M_c: free inputs (eq. 16)"
    )
    alpha_l: float = param(
        1200.0, unit="1/rad^2", min=0.0, max=1e6, description="Weight of the landing cost J2 (eq. 16)"
    )
    j2_sigma_weight: float = param(
        0.0,
        unit="-",
        min=0.0,
        max=100.0,
        description="J2 charges tilt^2 + k (sigma_roll^2 + sigma_pitch^2) per step, k this, with the "
        "prediction's own standard deviation (estimators that give one, e.g. ar-kf): the touchdown is "
        "chosen where the deck is likely level, not only predicted level. 0 = tilt^2 alone",
    )
    h_d_m: float = param(
        0.35,
        unit="m",
        min=0.2,
        max=10.0,
        description="Waiting height of the landing barrier (eq. 18), of the position reference above the "
        "deck. The paper's 1.1 m, with the touchdown envelope, waits too high to reach a harsh sea's short "
        "level windows: 0.35 m measured best with the 2 s horizon and gear contact at 0.2 m (harsh seas, "
        "numeric benchmark with the lag plant and the SITL at fast fidelity)",
    )
    # --- S of eq. 16: state-error weights, per step -------------------------------------------------
    w_pos_xy: float = param(
        4.0, unit="1/m^2", min=0.0, max=1e6, description="S: horizontal position-error weight"
    )
    w_vel_xy: float = param(
        1.0, unit="s^2/m^2", min=0.0, max=1e6, description="S: horizontal velocity-error weight"
    )
    w_acc_xy: float = param(
        0.05, unit="s^4/m^2", min=0.0, max=1e6, description="S: horizontal acceleration weight"
    )
    w_pos_z: float = param(
        10.0, unit="1/m^2", min=0.0, max=1e6, description="S: vertical position-error weight (to the deck)"
    )
    w_vel_z: float = param(
        0.5, unit="s^2/m^2", min=0.0, max=1e6, description="S: vertical velocity-error weight (vs deck)"
    )
    w_acc_z: float = param(
        0.05, unit="s^4/m^2", min=0.0, max=1e6, description="S: vertical acceleration weight"
    )
    w_pos_heading: float = param(2.0, unit="1/rad^2", min=0.0, max=1e6, description="S: heading-error weight")
    w_vel_heading: float = param(
        0.5, unit="s^2/rad^2", min=0.0, max=1e6, description="S: heading-rate weight"
    )
    w_acc_heading: float = param(
        0.05, unit="s^4/rad^2", min=0.0, max=1e6, description="S: heading-acceleration weight"
    )
    # --- T of eq. 16: input-change (h_m = u_m - u_{m-1}) weights ------------------------------------
    w_djerk_xy: float = param(
        1e-2, unit="s^6/m^2", min=0.0, max=1e6, description="T: horizontal jerk-change weight"
    )
    w_djerk_z: float = param(
        1e-2, unit="s^6/m^2", min=0.0, max=1e6, description="T: vertical jerk-change weight"
    )
    w_djerk_heading: float = param(
        1e-2, unit="s^6/rad^2", min=0.0, max=1e6, description="T: heading jerk-change weight"
    )
    # --- soft limits (eq. 16 text: a high penalty when |v| > v_max or |a| > a_max) -------------------
    v_max_xy_m_s: float = param(
        2.0, unit="m/s", min=0.05, max=30.0, description="Soft limit on each horizontal speed component"
    )
    v_max_z_m_s: float = param(
        2.0, unit="m/s", min=0.05, max=10.0, description="Soft limit on vertical speed"
    )
    a_max_xy_m_s2: float = param(
        3.0, unit="m/s^2", min=0.05, max=30.0, description="Soft limit on each horizontal acceleration"
    )
    a_max_z_m_s2: float = param(
        3.0, unit="m/s^2", min=0.05, max=30.0, description="Soft limit on vertical acceleration"
    )
    heading_rate_max_rad_s: float = param(
        1.0, unit="rad/s", min=0.01, max=10.0, description="Soft limit on heading rate"
    )
    heading_acc_max_rad_s2: float = param(
        2.0, unit="rad/s^2", min=0.01, max=50.0, description="Soft limit on heading acceleration"
    )
    w_soft_limit: float = param(
        1000.0, unit="-", min=0.0, max=1e9, description="Weight of a squared soft-limit excess, per step"
    )
    # --- input bounds u_min <= u <= u_max (eq. 16) ---------------------------------------------------
    jerk_max_xy_m_s3: float = param(
        30.0, unit="m/s^3", min=0.1, max=1e4, description="Bound on the horizontal jerk inputs"
    )
    jerk_max_z_m_s3: float = param(
        30.0, unit="m/s^3", min=0.1, max=1e4, description="Bound on the vertical jerk input"
    )
    jerk_max_heading_rad_s3: float = param(
        20.0, unit="rad/s^3", min=0.1, max=1e4, description="Bound on the heading jerk input"
    )
    # --- landing reference, output, input checks ------------------------------------------------------
    landing_sink_m: float = param(
        0.2,
        unit="m",
        min=0.0,
        max=2.0,
        description="While landing, J1's vertical reference lies this far below the predicted deck",
    )
    w_touchdown_envelope: float = param(
        1000.0,
        unit="s^2/m^2",
        min=0.0,
        max=1e9,
        description="Weight of the touchdown-speed envelope (not in the paper; 0 = the paper's J2 alone): "
        "descent faster than touchdown_speed_m_s + gain * height above the deck is penalised while landing",
    )
    alpha_contact: float = param(
        0.0,
        unit="1/rad^2",
        min=0.0,
        max=1e7,
        description="Weight of the contact-tilt term (not in the paper; 0 = off): alpha_contact times the "
        "predicted deck tilt^2 at the moment the landing gear reaches the deck, smoothed over "
        "contact_width_m of height and independent of the descent rate. With 5e4 and alpha_l 600 the "
        "numerical benchmark lands better (harsh, 200 landings: median tilt 3.04 deg against 4.71, "
        "100 % within 10 deg) and the fast SITL too, but at render fidelity the drone waits longer "
        "low over the deck, where the pad leaves the camera's view: aborts per landing 0.45 -> 1.40 "
        "and 80 % -> 55 % landed within 30 s of the gate (20 seeds). Off until the camera sees the "
        "pad's centre below 1 m",
    )
    contact_width_m: float = param(
        0.02,
        unit="m",
        min=0.001,
        max=0.5,
        description="Height scale of the contact-tilt term's sigmoid around gear contact",
    )
    follow_lookahead_s: float = param(
        0.0,
        unit="s",
        min=0.0,
        max=30.0,
        description="MPC-NE landing on a heaving deck (not in the paper; 0 = off): J1 and J2 see the deck "
        "as a drone within follow_up_m_s / follow_down_m_s can follow it over this much of the "
        "prediction (followable_deck), and steps where that profile is above the deck are charged as "
        "tilted by follow_unsafe_tilt_deg: no touchdown on a deck moving faster than the drone can. "
        "Off by default: it has not been shown to help",
    )
    follow_up_m_s: float = param(
        2.0,
        unit="m/s",
        min=0.1,
        max=10.0,
        description="Followable deck: the fastest rise the drone is asked to match (PX4 MPC_Z_VEL_MAX_UP "
        "3 m/s, less 1 m/s for the velocity loop's lag and the jerk-limited acceleration to it)",
    )
    follow_down_m_s: float = param(
        1.5,
        unit="m/s",
        min=0.1,
        max=10.0,
        description="Followable deck: the fastest sink the drone is asked to match (PX4 MPC_Z_VEL_MAX_DN "
        "1.5 m/s; a deck falling faster only leaves the drone above it, the safe side)",
    )
    follow_sigmas: float = param(
        2.0,
        unit="-",
        min=0.0,
        max=10.0,
        description="Followable deck: the deck is taken this many standard deviations of the predicted "
        "heave higher (the estimator's forecast std; 0 = the prediction itself)",
    )
    follow_standoff_m: float = param(
        1.0,
        unit="m",
        min=0.0,
        max=10.0,
        description="Followable deck: where the deck moves faster than the drone can follow, the profile "
        "is planned this far above it (then rate-limited again): the drone waits clear of a deck it "
        "could not meet softly",
    )
    follow_unsafe_tilt_deg: float = param(
        30.0,
        unit="deg",
        min=0.0,
        max=90.0,
        description="Followable deck: the tilt J2 charges at steps where the deck moves faster than the "
        "drone can follow (at least; the deck's own tilt if larger)",
    )
    tilt_gate_deg: float = param(
        0.0,
        unit="deg",
        min=0.0,
        max=45.0,
        description="MPC-NE tilt gate (0 = off): steps where the deck's tilt is not below this with "
        "probability tilt_gate_prob (from the forecast's roll/pitch std) are charged as tilted by "
        "follow_unsafe_tilt_deg, so J2 touches down only where the deck is likely level",
    )
    tilt_gate_prob: float = param(
        0.9,
        unit="-",
        min=0.5,
        max=0.999,
        description="Tilt gate: the probability the tilt must stay under tilt_gate_deg",
    )
    touchdown_speed_m_s: float = param(
        0.45,
        unit="m/s",
        min=0.0,
        max=3.0,
        description="Descent rate relative to the deck the envelope allows at gear contact",
    )
    touchdown_envelope_gain_1_s: float = param(
        1.5,
        unit="1/s",
        min=0.0,
        max=20.0,
        description="Envelope slope: extra descent rate per metre of gear height above the deck",
    )
    touchdown_envelope_lag_s: float = param(
        0.0,
        unit="s",
        min=0.0,
        max=1.0,
        description="The envelope limits v - lag*a of the plan rather than v: about the velocity the "
        "vehicle has while its velocity loop trails a plan that brakes or speeds up (0 = the plan's v)",
    )
    patience_delay_s: float = param(
        12.0,
        unit="s",
        min=0.0,
        max=600.0,
        description="Patience: J2 has been on this long before its tilt allowance starts to grow",
    )
    patience_rate_deg_s: float = param(
        0.5,
        unit="deg/s",
        min=0.0,
        max=10.0,
        description="Patience (not in the paper; 0 = off): after patience_delay_s the tilt J2 charges is "
        "reduced by an allowance growing at this rate, tilt^2 -> max(tilt^2 - allowance^2, 0), so a drone "
        "that has waited long accepts a less level window",
    )
    patience_max_deg: float = param(
        6.0,
        unit="deg",
        min=0.0,
        max=30.0,
        description="Largest patience allowance",
    )
    gear_height_m: float = param(
        0.2,
        unit="m",
        min=0.0,
        max=2.0,
        description="Landing-gear contact below the vehicle's position reference (the autopilot's "
        "local position): the touchdown envelope and the planners' touchdowns are at this height",
    )
    z_autopilot_lag_s: float = param(
        0.0,
        unit="s",
        min=0.0,
        max=2.0,
        description="Time constant of the autopilot's vertical velocity loop, modelled in the z "
        "prediction (not in the paper; 0 = the paper's triple integrator): the plan then charges its "
        "costs on the vehicle's own predicted height and speed, the setpoint is the commanded velocity "
        "(no setpoint_lead_s for z), carried from step to step with the plan",
    )
    setpoint_lead_s: float = param(
        0.2,
        unit="s",
        min=0.0,
        max=2.0,
        description="The setpoint is the velocity of the predicted state this far ahead, at least one "
        "model step (one step = the paper's next state; about the autopilot's velocity-tracking time "
        "constant compensates its lag)",
    )
    max_prediction_age_s: float = param(
        0.5,
        unit="s",
        min=0.0,
        max=10.0,
        description="A deck prediction whose first sample is older than this is stale: hold",
    )
    # --- z solver (only the z axis meets J2) ----------------------------------------------------------
    z_algorithm: str = param(
        "LD_LBFGS",
        unit="-",
        choices=Z_ALGORITHMS,
        description="Solver of the non-convex z problem: an NLopt algorithm, or newton (damped Newton "
        "with the analytic Hessian)",
    )
    z_max_evals: int = param(
        40,
        unit="-",
        min=5,
        max=100000,
        description="Objective evaluations of the z solve's first start (the warm start when there is one)",
    )
    z_extra_start_max_evals: int = param(
        20,
        unit="-",
        min=1,
        max=100000,
        description="Objective evaluations of each further z start ('descend', 'wait'): they only probe "
        "the other basin; one that wins becomes the next step's warm start and is refined there",
    )
    z_ftol_rel: float = param(
        1e-6, unit="-", min=0.0, max=1.0, description="Relative cost tolerance of the z solve"
    )
    z_vector_storage: int = param(
        5,
        unit="-",
        min=0,
        max=1000,
        description="L-BFGS memory (gradient pairs kept) of the z solve; 0 = NLopt's default (10). In the "
        "whitened coordinates 5 loses nothing measurable (bench mpc J gaps, numerical landings) and "
        "halves NLopt's own time per evaluation",
    )
    far_replan_s: float = param(
        0.2,
        unit="s",
        min=0.0,
        max=0.2,
        description="While J2 is off (tracking, aligning, waiting high: mpc-ne), the descent has not "
        "begun (standard) or landing is not enabled (shrinking-horizon, oracle), solve the MPC only "
        "every this long; the steps between roll the last plan, shifted, out from the plan-anchored "
        "state (0 = solve every step)",
    )
    far_forecast: bool = param(
        True,
        unit="-",
        description="On the far steps that roll the last plan out (far_replan_s) and cannot land, still "
        "make the deck estimator's forecast, for the flight log and the ground station's planned "
        "touchdown tilt (mpc-ne). False skips it: about 5-7 % of a fast landing's CPU, the landing the same "
        "to the last bit; those ticks log no prediction and the rolled-out plan carries the last observed "
        "deck tilt",
    )
    z_wait_start_always: bool = param(
        True,
        unit="-",
        description="Also start the z solve from the 'wait' candidate when a warm start exists "
        "(otherwise only on a cold start). With the 2 s horizon waiting and descending both fit in it "
        "and the warm start is sometimes in the worse basin (numerical harsh landings, 40 seeds: 100 % "
        "within 10 deg and median tilt 4.45 deg with it, 97.5 % and 4.71 deg without)",
    )
    z_alternate_probes: bool = param(
        False,
        unit="-",
        description="With a warm start, probe only one other z basin per step, 'descend' and 'wait' "
        "(with z_wait_start_always) in turn, instead of both: two starts per step instead of three "
        "(fewer objective evaluations at the tail of the step time); a probe that wins is refined as the "
        "next step's warm start either way. Off: it cuts the step's p99 by about a fifth, not to the 2 ms "
        "target, and on fresh fast landings it was no better (one rough landing fewer within 10 deg)",
    )
    # --- baselines -----------------------------------------------------------------------------------
    standard_delay_max_s: float = param(
        100.0,
        unit="s",
        min=0.0,
        max=1000.0,
        description="Standard MPC descends after a uniform random delay in [0, this] (paper sec. IV)",
    )
    planner_horizon_s: float = param(
        5.0,
        unit="s",
        min=0.5,
        max=120.0,
        description="Shrinking-horizon planner: how far ahead it looks for the best touchdown time",
    )
    oracle_horizon_s: float = param(
        60.0, unit="s", min=1.0, max=600.0, description="Oracle: how far ahead it searches the true future"
    )
    planner_descent_speed_m_s: float = param(
        0.8,
        unit="m/s",
        min=0.05,
        max=5.0,
        description="Planners: a touchdown time is reachable when the mean descent speed is below this",
    )
    planner_timing_margin_s: float = param(
        0.2,
        unit="s",
        min=0.0,
        max=2.0,
        description="Planners: a touchdown time is scored by the worst deck tilt within this much of it "
        "either side (the tracking error of the contact time: a harsh deck tilts ~30 deg/s)",
    )
    planner_accept_tilt_deg: float = param(
        2.0,
        unit="deg",
        min=0.0,
        max=30.0,
        description="Planners: the earliest feasible touchdown whose scored tilt is at most this is taken "
        "(a long wait over the pad costs drift, gusts and pad losses); when none is, see "
        "planner_wait_cost_deg_s",
    )
    planner_wait_cost_deg_s: float = param(
        0.02,
        unit="deg/s",
        min=0.0,
        max=10.0,
        description="Planners: when no touchdown scores within planner_accept_tilt_deg, the one of least "
        "scored tilt plus this times the wait for it is taken (50 s of waiting weigh as 1 deg at 0.02; "
        "at 0.1 the oracle landed 67 % within 5 deg against 83 % at 0 on harsh at 12 m/s, tuning seeds)",
    )
    planner_contact_deck_speed_max_m_s: float = param(
        0.8,
        unit="m/s",
        min=0.0,
        max=5.0,
        description="Planners: a touchdown time is feasible only when the deck's vertical speed then is at "
        "most this, so the drone meets it within its own vertical speed limits and softly",
    )
    planner_touchdown_speed_m_s: float = param(
        0.3,
        unit="m/s",
        min=0.0,
        max=3.0,
        description="Planners: planned descent speed relative to the deck at the touchdown time",
    )
