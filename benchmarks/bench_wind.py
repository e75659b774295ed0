"""`zerotilt bench wind`: what a windy landing does to the drone, the camera's view and the autopilot.

Flies fast-fidelity lockstep landings (:func:`sitl_sim.episode.run_landing`) at each mean wind and,
through the episode's tick probe, samples the simulator's truth at every control tick while the drone is
airborne: its tilt (and the part of it into the wind), its horizontal offset from the pad, where the
pad's centre falls in the image against the field of view, the commanded against the achieved
horizontal velocity, and which autopilot limit the velocity controller met (MPC_ACC_HOR,
MPC_TILTMAX_AIR, full thrust, MPC_XY_VEL_MAX). It also runs the companion's wind observer on the
telemetry the companion sees and records the drag's gale mean (``wind.gale_tau_s``) at the landing
gate, the first entry into LAND, where ``wind.gale_drag_m_s2`` decides whether the descent gate
waits. The baseline (the configuration as given, or ``--baseline-config``) and, with ``--config``, a
candidate fly the same seeds in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.config.loader import load_config
from companion.config.model import Config
from companion.core.control.disturbance import WindEstimate, observe_disturbance
from companion.core.mission import MissionState
from companion.core.pipeline import TickOutput
from companion.core.records import UavState
from sitl_sim.camera import CameraPoseInputs
from sitl_sim.drone import wind_limits
from sitl_sim.episode import LandingResult, LandingSpec, run_landing
from sitl_sim.lockstep import LockstepSim

__all__ = ["WindProbe", "WindRow", "register", "run_wind", "summarise"]

_SAFE = frozenset({"landed"})


@dataclass
class WindProbe:
    """Per-tick samples of one landing (a :data:`sitl_sim.episode.TickProbe`)."""

    tilt_deg: list[float] = field(default_factory=list)
    tilt_into_wind_deg: list[float] = field(default_factory=list)
    offset_m: list[float] = field(default_factory=list)
    image_edge: list[float] = field(default_factory=list)  # max(|u - cx| / cx, |v - cy| / cy); inf: behind
    out_long: int = 0  # pad centre beyond the image's long (u) side
    out_short: int = 0  # beyond the short (v) side, or behind the camera
    vel_err_m_s: list[float] = field(default_factory=list)
    vel_err_downwind_m_s: list[float] = field(default_factory=list)
    sat_acc: int = 0
    sat_tilt: int = 0
    sat_thrust: int = 0
    sat_speed: int = 0
    pad_losses: int = 0
    ticks: int = 0
    out_runs_s: list[float] = field(default_factory=list)  # how long each spell out of view lasted
    gale_at_gate_m_s2: float | None = None  # the drag's gale mean at the first entry into LAND
    _wind: WindEstimate | None = None
    _last_sp: tuple[float, float] | None = None
    _out_since_s: float | None = None

    def _out_of_view(self, t_s: float, out: bool) -> None:
        if out and self._out_since_s is None:
            self._out_since_s = t_s
        elif not out and self._out_since_s is not None:
            self.out_runs_s.append(t_s - self._out_since_s)
            self._out_since_s = None

    def _observe_wind(self, out: TickOutput, uav: UavState, cfg: Config) -> None:
        """The companion's observer on its own telemetry (the drag needs no set point), and its gale
        mean at the first entry into LAND."""
        self._wind = observe_disturbance(self._wind, uav, cfg.wind)
        gate = any(t.to_state is MissionState.LAND for t in out.transitions)
        if gate and self.gale_at_gate_m_s2 is None:
            self.gale_at_gate_m_s2 = self._wind.drag_gale_mean_m_s2

    def __call__(self, sim: LockstepSim, out: TickOutput, uav: UavState) -> None:
        w = sim.world
        self.pad_losses += sum("pad lost" in t.reason for t in out.transitions)
        self._observe_wind(out, uav, sim.cfg)
        sp = out.setpoint
        prev, self._last_sp = self._last_sp, None if sp is None else sp.vel_ned_m_s[:2]
        if w.attached is not None or w.touchdowns:
            return
        s = w.drone
        cfg = sim.cfg
        self.ticks += 1
        cr, sr = math.cos(s.roll_rad), math.sin(s.roll_rad)
        cp, sp_ = math.cos(s.pitch_rad), math.sin(s.pitch_rad)
        cy, sy = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        zn, ze, zd = cy * sp_ * cr + sy * sr, sy * sp_ * cr - cy * sr, cp * cr  # body down axis in NED
        self.tilt_deg.append(math.degrees(math.acos(max(-1.0, min(1.0, zd)))))
        wn, we, _ = w.wind.wind_ned_m_s
        wh = math.hypot(wn, we)
        if wh > 1e-6:
            # thrust (-z_body) leaning upwind: its horizontal part against the wind's direction
            lean = (zn * wn + ze * we) / wh
            self.tilt_into_wind_deg.append(math.degrees(math.atan2(lean, zd)))
        pad = w.pad_pose()
        self.offset_m.append(math.hypot(s.n_m - pad.pos_ned_m[0], s.e_m - pad.pos_ned_m[1]))
        cam = w.camera
        if cam is not None:
            u, v, depth = cam.pad_centre_in_image(
                CameraPoseInputs(
                    uav_pos_ned_m=(s.n_m, s.e_m, s.d_m),
                    uav_rpy_rad=(s.roll_rad, s.pitch_rad, s.yaw_rad),
                    uav_body_rate_rad_s=0.0,
                    pad_pos_ned_m=pad.pos_ned_m,
                    pad_rpy_rad=(pad.roll_rad, pad.pitch_rad, pad.yaw_rad),
                )
            )
            c = cfg.camera
            if depth <= 0.0:
                self.image_edge.append(math.inf)
                self.out_short += 1
            else:
                eu = abs(u - c.cx_px) / c.cx_px
                ev = abs(v - c.cy_px) / c.cy_px
                self.image_edge.append(max(eu, ev))
                if eu > 1.0:
                    self.out_long += 1
                elif ev > 1.0:
                    self.out_short += 1
            self._out_of_view(sim.t_s, self.image_edge[-1] > 1.0)
        if prev is not None:
            dn, de = s.vn_m_s - prev[0], s.ve_m_s - prev[1]
            self.vel_err_m_s.append(math.hypot(dn, de))
            if wh > 1e-6:
                self.vel_err_downwind_m_s.append((dn * wn + de * we) / wh)
            if math.hypot(*prev) >= cfg.sim.mpc_xy_vel_max_m_s:
                self.sat_speed += 1
        ctl = w.autopilot.controller
        self.sat_acc += ctl.sat_acc_hor
        self.sat_tilt += ctl.sat_tilt
        self.sat_thrust += ctl.sat_thrust


@dataclass(frozen=True, kw_only=True)
class WindRow:
    """One table row: a configuration at one mean wind over the run's seeds."""

    label: str
    wind_m_s: float
    n: int
    safe: int
    within_10deg: int
    aborts_per_landing: float
    within_30s_of_gate: int
    tilt_p50_deg: float
    tilt_p95_deg: float
    into_wind_p50_deg: float
    offset_p50_m: float
    offset_p95_m: float
    edge_p95: float
    out_of_view_pct: float
    out_long_pct: float
    vel_err_p50_m_s: float
    vel_err_p95_m_s: float
    downwind_err_p50_m_s: float
    sat_acc_pct: float
    sat_tilt_pct: float
    sat_thrust_pct: float
    sat_speed_pct: float
    pad_losses_per_landing: float
    out_run_p50_s: float
    out_run_p95_s: float
    out_run_max_s: float
    gale_at_gate_p50_m_s2: float
    gale_at_gate_min_m_s2: float
    gale_at_gate_max_m_s2: float
    wall_s: float
    outcomes: dict[str, int]


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q)) if xs else math.nan


def summarise(
    label: str, wind_m_s: float, results: list[LandingResult], probes: list[WindProbe], wall_s: float
) -> WindRow:
    """The row of one configuration at one wind from its landings and their probes."""
    n = len(results)
    cat: dict[str, list[float]] = {
        k: [x for p in probes for x in getattr(p, k)]
        for k in ("tilt_deg", "tilt_into_wind_deg", "offset_m", "image_edge", "vel_err_m_s")
    }
    down = [x for p in probes for x in p.vel_err_downwind_m_s]
    runs = [x for p in probes for x in p.out_runs_s]
    gales = [p.gale_at_gate_m_s2 for p in probes if p.gale_at_gate_m_s2 is not None]
    ticks = max(1, sum(p.ticks for p in probes))
    outs = sum(p.out_long + p.out_short for p in probes)
    outcomes: dict[str, int] = {}
    for r in results:
        outcomes[r.outcome] = outcomes.get(r.outcome, 0) + 1
    return WindRow(
        label=label,
        wind_m_s=wind_m_s,
        n=n,
        safe=sum(r.outcome in _SAFE for r in results),
        within_10deg=sum(r.outcome in _SAFE and (r.tilt_deg or 99.0) <= 10.0 for r in results),
        aborts_per_landing=sum(r.aborts for r in results) / max(n, 1),
        within_30s_of_gate=sum(
            r.gate_to_touchdown_s is not None and r.gate_to_touchdown_s <= 30.0 for r in results
        ),
        tilt_p50_deg=_pct(cat["tilt_deg"], 50),
        tilt_p95_deg=_pct(cat["tilt_deg"], 95),
        into_wind_p50_deg=_pct(cat["tilt_into_wind_deg"], 50),
        offset_p50_m=_pct(cat["offset_m"], 50),
        offset_p95_m=_pct(cat["offset_m"], 95),
        edge_p95=_pct([min(e, 9.99) for e in cat["image_edge"]], 95),
        out_of_view_pct=100.0 * outs / ticks,
        out_long_pct=100.0 * sum(p.out_long for p in probes) / ticks,
        vel_err_p50_m_s=_pct(cat["vel_err_m_s"], 50),
        vel_err_p95_m_s=_pct(cat["vel_err_m_s"], 95),
        downwind_err_p50_m_s=_pct(down, 50),
        sat_acc_pct=100.0 * sum(p.sat_acc for p in probes) / ticks,
        sat_tilt_pct=100.0 * sum(p.sat_tilt for p in probes) / ticks,
        sat_thrust_pct=100.0 * sum(p.sat_thrust for p in probes) / ticks,
        sat_speed_pct=100.0 * sum(p.sat_speed for p in probes) / ticks,
        pad_losses_per_landing=sum(p.pad_losses for p in probes) / max(n, 1),
        out_run_p50_s=_pct(runs, 50),
        out_run_p95_s=_pct(runs, 95),
        out_run_max_s=max(runs) if runs else math.nan,
        gale_at_gate_p50_m_s2=_pct(gales, 50),
        gale_at_gate_min_m_s2=min(gales) if gales else math.nan,
        gale_at_gate_max_m_s2=max(gales) if gales else math.nan,
        wall_s=wall_s,
        outcomes=outcomes,
    )


def run_wind(
    configs: list[tuple[str, Config]],
    winds_m_s: list[float],
    seeds: list[int],
    *,
    scenario: str,
    method: str,
    max_sim_s: float,
) -> list[WindRow]:
    """Every configuration at every wind on the same seeds; one row each."""
    rows: list[WindRow] = []
    for wind in winds_m_s:
        for label, cfg in configs:
            results: list[LandingResult] = []
            probes: list[WindProbe] = []
            t0 = time.perf_counter()
            for seed in seeds:
                probe = WindProbe()
                spec = LandingSpec(
                    scenario=scenario, wind_m_s=wind, method=method, fidelity="fast", seed=seed
                )
                results.append(run_landing(spec, cfg, max_sim_s=max_sim_s, probe=probe))
                probes.append(probe)
            rows.append(summarise(label, wind, results, probes, time.perf_counter() - t0))
    return rows


def _f(x: float, nd: int = 1) -> str:
    return "-" if not math.isfinite(x) else f"{x:.{nd}f}"


def format_tables(rows: list[WindRow]) -> str:
    """Two markdown tables: outcomes, then what the drone, camera and autopilot did."""
    out = [
        (
            "| wind m/s | config | n | safe | <= 10 deg | aborts/landing | <= 30 s of gate "
            "| pad losses/landing | out of view p50/p95/max s | outcomes |"
        ),
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        oc = ", ".join(f"{k} {v}" for k, v in sorted(r.outcomes.items()))
        out.append(
            f"| {r.wind_m_s:g} | {r.label} | {r.n} | {r.safe} | {r.within_10deg} | "
            f"{r.aborts_per_landing:.2f} | {r.within_30s_of_gate} | {r.pad_losses_per_landing:.2f} | "
            f"{_f(r.out_run_p50_s, 2)}/{_f(r.out_run_p95_s, 2)}/{_f(r.out_run_max_s, 2)} | {oc} |"
        )
    out += [
        "",
        (
            "| wind m/s | config | tilt p50/p95 deg | into wind p50 deg | offset p50/p95 m | image edge p95 "
            "| out of view % (long side) | vel err p50/p95 m/s | downwind err p50 | ACC_HOR % | TILTMAX % "
            "| thrust % | XY_VEL_MAX % | gale mean at gate p50 [min-max] m/s^2 |"
        ),
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r.wind_m_s:g} | {r.label} | {_f(r.tilt_p50_deg)}/{_f(r.tilt_p95_deg)} | "
            f"{_f(r.into_wind_p50_deg)} | {_f(r.offset_p50_m, 2)}/{_f(r.offset_p95_m, 2)} | "
            f"{_f(r.edge_p95, 2)} | {_f(r.out_of_view_pct)} ({_f(r.out_long_pct)}) | "
            f"{_f(r.vel_err_p50_m_s, 2)}/{_f(r.vel_err_p95_m_s, 2)} | {_f(r.downwind_err_p50_m_s, 2)} | "
            f"{_f(r.sat_acc_pct)} | {_f(r.sat_tilt_pct)} | {_f(r.sat_thrust_pct)} | {_f(r.sat_speed_pct)} | "
            f"{_f(r.gale_at_gate_p50_m_s2, 2)} "
            f"[{_f(r.gale_at_gate_min_m_s2, 2)}-{_f(r.gale_at_gate_max_m_s2, 2)}] |"
        )
    return "\n".join(out)


def format_limits(cfg: Config, winds_m_s: list[float]) -> str:
    """What each wind asks of the drone: drag, trim lean and thrust, the margin left (the limits)."""
    c = cfg.sim
    out = [
        (
            f"drone: {c.mass_kg:g} kg, thrust/weight {c.thrust_to_weight:g}, MPC_TILTMAX_AIR "
            f"{math.degrees(c.mpc_tiltmax_air_rad):.0f} deg, MPC_ACC_HOR {c.mpc_acc_hor_m_s2:g} m/s^2, "
            f"MPC_XY_VEL_MAX {c.mpc_xy_vel_max_m_s:g} m/s, drag {c.drag_quadratic_n_s2_m2:g} v^2 + "
            f"{c.drag_linear_n_s_m:g} v N; the MPC's soft limit a_max_xy {cfg.control.a_max_xy_m_s2:g} m/s^2"
        ),
        "",
        "| wind m/s | drag m/s^2 | trim lean deg | trim thrust/max | margin m/s^2 | strongest holdable m/s |",
        "|---|---|---|---|---|---|",
    ]
    for w in winds_m_s:
        lim = wind_limits(c, w)
        out.append(
            f"| {w:g} | {lim.drag_m_s2:.2f} | {math.degrees(lim.trim_tilt_rad):.1f} | "
            f"{lim.trim_thrust_ratio:.2f} | {lim.margin_m_s2:.2f} | {lim.max_wind_m_s:.1f} |"
        )
    return "\n".join(out)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser("wind", help="windy-landing diagnostics: tilt, offset, field of view, limits")
    p.add_argument("--winds", type=float, nargs="+", default=[7.0, 10.0, 12.0, 15.0], help="mean winds, m/s")
    p.add_argument("--n", type=int, default=3, help="landings per wind and configuration")
    p.add_argument("--seed", type=int, default=10000, help="first seed (seeds seed .. seed+n-1)")
    p.add_argument("--scenario", default="harsh")
    p.add_argument("--method", default="mpc-ne")
    p.add_argument(
        "--config",
        nargs="+",
        default=[],
        dest="candidates",  # not ``config``: the CLI reads that as one file for the logging settings
        help="candidate configuration TOMLs flown beside the baseline",
    )
    p.add_argument("--baseline-config", help="the baseline's TOML (default: the built-in defaults)")
    p.add_argument("--max-sim-s", type=float, default=240.0, help="give-up time of each landing")
    p.add_argument("--json", help="write the rows to this JSON file")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    if args.n < 1:
        raise SystemExit("--n must be >= 1")
    base_label = Path(args.baseline_config).stem if args.baseline_config else "baseline"
    configs = [(base_label, load_config(args.baseline_config))]
    configs += [(Path(path).stem, load_config(path)) for path in args.candidates]
    seeds = list(range(args.seed, args.seed + args.n))
    rows = run_wind(
        configs, list(args.winds), seeds, scenario=args.scenario, method=args.method, max_sim_s=args.max_sim_s
    )
    print(
        f"bench wind: {args.scenario}, {args.method}, fast fidelity, seeds {seeds[0]}..{seeds[-1]}, "
        f"per-tick truth while airborne"
    )
    print(format_limits(configs[0][1], list(args.winds)))
    print()
    print(format_tables(rows))
    if args.json:
        doc: list[dict[str, Any]] = [dataclasses.asdict(r) for r in rows]
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
    return 0
