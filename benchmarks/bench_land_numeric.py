"""`zerotilt bench land-numeric`: the paper's numerical landing comparison (sec. IV, Fig. 5).

A 3 m landing manoeuvre onto a deck moving per the ``harsh`` and ``paper-gazebo`` scenarios of
:mod:`sitl_sim.seas`, the future deck motion known exactly (each method receives the true future as its
prediction, as in the paper's numerical comparison), the plant = the UAV model plus a first-order
velocity-tracking lag (the autopilot). Each iteration starts from the measured position with the
previous plan's derivatives (:func:`companion.core.control.anchor.plan_anchored_state`), exactly as
the companion flies the controller. Every method flies the same seeds. Lockstep simulated time: the
plant is integrated in closed form between controller steps; the controller's compute time is measured
but does not advance the simulation.

Touchdown: the first instant the landing gear (``control.gear_height_m`` below the position the
controller steers, as in the SITL's contact model) meets the true deck (found on a 10 ms grid and
interpolated). Deck tilt at touchdown = the angle of the deck normal from vertical,
arccos(cos roll · cos pitch), in degrees. Relative vertical speed = drone minus deck heave rate.
A landing that has not touched down after ``--timeout`` seconds counts as above every threshold.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from companion.config.errors import ConfigError
from companion.config.loader import load_config
from companion.config.sections.control import ControlConfig
from companion.core.control.anchor import plan_anchored_state
from companion.core.control.methods import METHOD_NAMES, LandingMethod, make_method
from companion.core.control.records import ControlReference, PredictedTrajectory
from companion.core.records import DeckPrediction, UavState
from sitl_sim.seas import AnyDeck, make_deck_motion

__all__ = ["LandingResult", "fly_landing", "register"]

FloatArray = npt.NDArray[np.float64]

SCENARIOS = ("harsh", "paper-gazebo")
THRESHOLDS_DEG = (5, 10, 15, 20)
START_HEIGHT_M = 3.0
PLANT_TAU_S = 0.25  # velocity-tracking time constant of the simulated autopilot
SUBSTEP_S = 0.01
SHORT_PREDICTION_DT_S = 0.01
LONG_PREDICTION_DT_S = 0.05  # predictions longer than 5 s are sampled coarser (planners only)


@dataclass(frozen=True, kw_only=True)
class LandingResult:
    method: str
    scenario: str
    seed: int
    touched_down: bool
    tilt_deg: float
    rel_vz_m_s: float
    time_s: float
    step_times_s: tuple[float, ...]


def _prediction(deck: AnyDeck, t_s: float, horizon_s: float) -> DeckPrediction:
    dt = SHORT_PREDICTION_DT_S if horizon_s <= 5.0 else LONG_PREDICTION_DT_S
    n = math.ceil(horizon_s / dt) + 2
    times = t_s + dt * np.arange(n)
    roll, pitch, z = deck.sample(times)
    return DeckPrediction(t0_s=t_s, dt_s=dt, roll_rad=roll, pitch_rad=pitch, z_ned_m=z)


def fly_landing(
    method: LandingMethod, deck: AnyDeck, seed: int, timeout_s: float, cfg: ControlConfig
) -> LandingResult:
    """Fly one landing of ``method`` onto ``deck`` from 3 m above the pad; lockstep simulated time."""
    rng = np.random.default_rng([seed, 4242])
    _, _, z0 = deck.sample(np.array([0.0]))
    pos = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), float(z0[0]) - START_HEIGHT_M])
    vel = np.zeros(3)
    yaw = float(rng.uniform(-0.2, 0.2))
    yaw_rate = 0.0
    ref = ControlReference(pad_pos_ned_m=(0.0, 0.0, 0.0), yaw_rad=0.0, height_above_deck_m=START_HEIGHT_M)
    state = method.initial_state(seed)
    plan: PredictedTrajectory | None = None
    period = 1.0 / cfg.rate_hz
    n_sub = max(round(period / SUBSTEP_S), 1)
    sub_t = SUBSTEP_S * np.arange(1, n_sub + 1)
    decay = np.exp(-sub_t / PLANT_TAU_S)
    step_times: list[float] = []
    t = 0.0
    acc = np.zeros(3)
    while t < timeout_s:
        uav = UavState(
            t_s=t,
            pos_ned_m=(float(pos[0]), float(pos[1]), float(pos[2])),
            vel_ned_m_s=(float(vel[0]), float(vel[1]), float(vel[2])),
            roll_rad=0.0,
            pitch_rad=0.0,
            yaw_rad=yaw,
            yaw_rate_rad_s=yaw_rate,
            acc_ned_m_s2=(float(acc[0]), float(acc[1]), float(acc[2])),
        )
        prediction = _prediction(deck, t, method.prediction_horizon_s)
        c0 = time.perf_counter()
        out = method.step(state, plan_anchored_state(uav, plan, t, cfg.dt_pred_s), ref, prediction, True, t)
        step_times.append(time.perf_counter() - c0)
        state, plan = out.state, out.trajectory
        v_cmd = np.array(out.setpoint.vel_ned_m_s)
        # closed-form first-order lag over the control period, on the 10 ms grid
        dv = vel - v_cmd
        pos_sub = pos[:, None] + v_cmd[:, None] * sub_t + dv[:, None] * PLANT_TAU_S * (1.0 - decay)
        vel_sub = v_cmd[:, None] + dv[:, None] * decay
        _, _, deck_z = deck.sample(t + sub_t)
        height = deck_z - pos_sub[2] - cfg.gear_height_m  # the landing gear's height above the deck
        below = np.nonzero(height <= 0.0)[0]
        if below.size:
            k = int(below[0])
            h_prev = (
                float(deck.sample(np.array([t]))[2][0] - pos[2]) - cfg.gear_height_m
                if k == 0
                else float(height[k - 1])
            )
            t_prev = t if k == 0 else t + float(sub_t[k - 1])
            frac = h_prev / max(h_prev - float(height[k]), 1e-12)
            t_td = t_prev + frac * SUBSTEP_S
            tilt = float(np.degrees(deck.tilt_rad(np.array([t_td]))[0]))
            vz_prev = float(vel[2]) if k == 0 else float(vel_sub[2, k - 1])
            vz = vz_prev + frac * (float(vel_sub[2, k]) - vz_prev)
            deck_vz = float(deck.rates(np.array([t_td]))[2][0])
            return LandingResult(
                method=method.name,
                scenario=deck.scenario,
                seed=seed,
                touched_down=True,
                tilt_deg=tilt,
                rel_vz_m_s=vz - deck_vz,
                time_s=t_td,
                step_times_s=tuple(step_times),
            )
        acc = -dv * decay[-1] / PLANT_TAU_S
        pos, vel = pos_sub[:, -1], vel_sub[:, -1]
        yaw_cmd = out.setpoint.yaw_rate_rad_s
        yaw += yaw_cmd * period + (yaw_rate - yaw_cmd) * PLANT_TAU_S * (1.0 - math.exp(-period / PLANT_TAU_S))
        yaw_rate = yaw_cmd + (yaw_rate - yaw_cmd) * math.exp(-period / PLANT_TAU_S)
        t += period
    return LandingResult(
        method=method.name,
        scenario=deck.scenario,
        seed=seed,
        touched_down=False,
        tilt_deg=math.inf,
        rel_vz_m_s=math.nan,
        time_s=timeout_s,
        step_times_s=tuple(step_times),
    )


@dataclass(frozen=True, kw_only=True)
class Summary:
    """The figures of one (method, scenario)."""

    method: str
    scenario: str
    n: int
    within: dict[str, float]
    median_tilt_deg: float
    p95_rel_vz_m_s: float
    t_median_s: float
    t_p90_s: float
    step_p50_ms: float
    step_p99_ms: float
    timeouts: int

    def to_json(self) -> dict[str, object]:
        return {
            "method": self.method,
            "scenario": self.scenario,
            "n": self.n,
            "within_deg": self.within,
            "median_tilt_deg": self.median_tilt_deg,
            "p95_rel_vz_m_s": self.p95_rel_vz_m_s,
            "time_to_touchdown_s": {"median": self.t_median_s, "p90": self.t_p90_s},
            "solver_ms": {"p50": self.step_p50_ms, "p99": self.step_p99_ms},
            "timeouts": self.timeouts,
        }


def summarise(results: list[LandingResult]) -> Summary:
    """The figures of one (method, scenario) from its landings."""
    tilts = np.array([r.tilt_deg for r in results])
    landed = [r for r in results if r.touched_down]
    rel_vz = np.array([abs(r.rel_vz_m_s) for r in landed]) if landed else np.array([math.nan])
    times = np.array([r.time_s for r in results])
    steps = np.concatenate([np.array(r.step_times_s) for r in results]) * 1e3
    return Summary(
        method=results[0].method,
        scenario=results[0].scenario,
        n=len(results),
        within={str(d): float(np.mean(tilts <= d)) for d in THRESHOLDS_DEG},
        median_tilt_deg=float(np.median(tilts)),
        p95_rel_vz_m_s=float(np.percentile(rel_vz, 95)),
        t_median_s=float(np.median(times)),
        t_p90_s=float(np.percentile(times, 90)),
        step_p50_ms=float(np.percentile(steps, 50)),
        step_p99_ms=float(np.percentile(steps, 99)),
        timeouts=len(results) - len(landed),
    )


def _table(rows: list[Summary]) -> str:
    head = (
        f"{'scenario':13s} {'method':18s} {'n':>4s} {'<=5':>6s} {'<=10':>6s} {'<=15':>6s} {'<=20':>6s} "
        f"{'med tilt':>8s} {'p95|dvz|':>8s} {'t med':>6s} {'t p90':>6s} {'step p50':>8s} {'step p99':>8s} "
        f"{'t/o':>4s}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        within = " ".join(f"{100 * r.within[str(d)]:5.1f}%" for d in THRESHOLDS_DEG)
        lines.append(
            f"{r.scenario:13s} {r.method:18s} {r.n:4d} {within} {r.median_tilt_deg:7.2f}° "
            f"{r.p95_rel_vz_m_s:7.2f}  {r.t_median_s:6.1f} {r.t_p90_s:6.1f} "
            f"{r.step_p50_ms:6.2f}ms {r.step_p99_ms:6.2f}ms {r.timeouts:4d}"
        )
    return "\n".join(lines)


@functools.lru_cache(maxsize=8)
def _method(name: str, cfg: ControlConfig) -> LandingMethod:
    return make_method(name, cfg)


def _fly_job(job: tuple[str, str, int, float, ControlConfig]) -> LandingResult:
    name, scenario, seed, timeout_s, cfg = job
    return fly_landing(_method(name, cfg), make_deck_motion(scenario, seed), seed, timeout_s, cfg)


def run(
    landings: int,
    seed: int,
    timeout_s: float,
    methods: tuple[str, ...],
    cfg: ControlConfig | None = None,
    scenarios: tuple[str, ...] = SCENARIOS,
    workers: int = 1,
) -> list[Summary]:
    """Fly every (scenario, method, seed) and summarise per (method, scenario)."""
    cfg = cfg if cfg is not None else ControlConfig()
    rows = []
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    try:
        for scenario in scenarios:
            for name in methods:
                jobs = [(name, scenario, seed + i, timeout_s, cfg) for i in range(landings)]
                results = list(pool.map(_fly_job, jobs, chunksize=4) if pool else map(_fly_job, jobs))
                rows.append(summarise(results))
                print(_table(rows[-1:]).splitlines()[-1], flush=True)
    finally:
        if pool is not None:
            pool.shutdown()
    return rows


def _main(args: argparse.Namespace) -> int:
    methods = tuple(args.methods.split(",")) if args.methods else METHOD_NAMES
    try:
        cfg = load_config(args.config).control
    except ConfigError as exc:
        print(f"error: {exc}")
        return 2
    print(
        f"land-numeric: {args.landings} landings per method and scenario, seeds {args.seed}.."
        f"{args.seed + args.landings - 1}, plant lag {PLANT_TAU_S} s, timeout {args.timeout:g} s, "
        f"config {args.config or 'defaults'}; machine {platform.machine()} x{os.cpu_count()}, "
        "shared and loaded: timings are indicative",
        flush=True,
    )
    c0 = time.perf_counter()
    rows = run(args.landings, args.seed, args.timeout, methods, cfg=cfg, workers=args.workers)
    print()
    print(_table(rows))
    print(f"wall {time.perf_counter() - c0:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps({"results": [r.to_json() for r in rows]}, indent=2) + "\n")
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add `land-numeric` to `zerotilt bench`."""
    p = subparsers.add_parser(
        "land-numeric", help="numerical landings, true future known: MPC-NE vs standard, SHMPC-like, oracle"
    )
    p.add_argument("--json", metavar="FILE", default=None, help="also write the figures as JSON")
    p.add_argument("--landings", type=int, default=200, help="landings per method and scenario")
    p.add_argument("--seed", type=int, default=0, help="first seed (landing i uses seed + i)")
    p.add_argument("--timeout", type=float, default=150.0, help="simulated seconds before a landing fails")
    p.add_argument("--workers", type=int, default=2, help="worker processes (landings are independent)")
    p.add_argument("--methods", default="", help="comma-separated subset of " + ",".join(METHOD_NAMES))
    p.add_argument("--config", metavar="FILE", default=None, help="TOML config (its [control] section)")
    p.set_defaults(func=_main)
