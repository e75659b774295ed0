"""`zerotilt bench mpc`: the production MPC-NE step vs the paper-like formulation, same problems.

Problems are harvested from MPC-NE landings in the ``harsh`` scenario (true future as the prediction,
J2 on, the warm start the controller really had). On each problem the production step
(:func:`mpc_ne_step`: all four axes, sampling the prediction, the multi-start z solve) and the
paper-like formulation (:mod:`benchmarks.paper_like`: 160 coupled inputs, forward-difference
gradient, LD_LBFGS) are timed in the same run. The table also gives each one's cost J on the same
problems (lower is better), so the speed is not bought with worse answers. Timings are wall-clock
(``time.perf_counter``) and CPU (``time.thread_time``) on a shared, loaded machine. ``--config FILE``
adds a row: the production step with that file's ``[control]`` table, timed on the same problems
alternately with the defaults' (an option that is off by default, measured against them in one run).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from benchmarks.bench_land_numeric import PLANT_TAU_S, START_HEIGHT_M
from benchmarks.paper_like import solve_paper_like
from companion.config.loader import load_config
from companion.config.sections.control import ControlConfig
from companion.core.control.mpc import mpc_ne_step
from companion.core.control.records import ControllerState, ControlReference, LandingTerm
from companion.core.control.tracker import (
    MpcSetup,
    build_setup,
    horizon_data,
    initial_states,
    references,
    shifted_plan,
)
from companion.core.records import DeckPrediction, UavState
from sitl_sim.seas import make_deck_motion

__all__ = ["Problem", "harvest_problems", "register"]


@dataclass(frozen=True, kw_only=True, eq=False)
class Problem:
    state: ControllerState
    uav: UavState
    ref: ControlReference
    prediction: DeckPrediction
    t_s: float


def harvest_problems(setup: MpcSetup, n_problems: int, seed: int) -> list[Problem]:
    """Fly short MPC-NE landings (harsh seas, lockstep, first-order lag plant) and keep every
    few steps' inputs as a problem, until ``n_problems`` are collected."""
    cfg = setup.cfg
    period = 1.0 / cfg.rate_hz
    ref = ControlReference(pad_pos_ned_m=(0.0, 0.0, 0.0), yaw_rad=0.0, height_above_deck_m=START_HEIGHT_M)
    problems: list[Problem] = []
    landing = 0
    while len(problems) < n_problems:
        deck = make_deck_motion("harsh", seed + landing)
        rng = np.random.default_rng([seed + landing, 77])
        pos = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), -START_HEIGHT_M])
        vel = np.zeros(3)
        acc = np.zeros(3)
        state = ControllerState()
        for k in range(int(12.0 / period)):
            t = k * period
            times = t + cfg.dt_pred_s * np.arange(cfg.horizon_steps + 2)
            roll, pitch, z = deck.sample(times)
            prediction = DeckPrediction(t0_s=t, dt_s=cfg.dt_pred_s, roll_rad=roll, pitch_rad=pitch, z_ned_m=z)
            uav = UavState(
                t_s=t,
                pos_ned_m=(float(pos[0]), float(pos[1]), float(pos[2])),
                vel_ned_m_s=(float(vel[0]), float(vel[1]), float(vel[2])),
                acc_ned_m_s2=(float(acc[0]), float(acc[1]), float(acc[2])),
                roll_rad=0.0,
                pitch_rad=0.0,
                yaw_rad=0.0,
            )
            if k % 4 == 0 and len(problems) < n_problems:
                problems.append(Problem(state=state, uav=uav, ref=ref, prediction=prediction, t_s=t))
            out = mpc_ne_step(setup, state, uav, ref, prediction, True, t)
            state = out.state
            v_cmd = np.array(out.setpoint.vel_ned_m_s)
            decay = math.exp(-period / PLANT_TAU_S)
            pos = pos + v_cmd * period + (vel - v_cmd) * PLANT_TAU_S * (1.0 - decay)
            vel = v_cmd + (vel - v_cmd) * decay
            acc = (v_cmd - vel) / PLANT_TAU_S
            if pos[2] >= float(deck.sample(np.array([t + period]))[2][0]):
                break
        landing += 1
    return problems


def _percentiles(samples_s: list[float]) -> tuple[float, float]:
    arr = np.array(samples_s) * 1e3
    return float(np.percentile(arr, 50)), float(np.percentile(arr, 99))


def _compare_z_algorithms(cfg: ControlConfig, problems: list[Problem]) -> list[dict[str, float | str]]:
    """The production step with each z solver on the same problems: CPU time and cost vs the best."""
    names = ("LD_LBFGS", "LD_VAR2", "LD_TNEWTON_PRECOND_RESTART", "LD_MMA", "LD_SLSQP", "newton")
    costs: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}
    for name in names:
        setup = build_setup(replace(cfg, z_algorithm=name))
        costs[name], cpu[name] = [], []
        for p in problems:
            c0 = time.thread_time()
            out = mpc_ne_step(setup, p.state, p.uav, p.ref, p.prediction, True, p.t_s)
            cpu[name].append(time.thread_time() - c0)
            costs[name].append(out.cost)
    best = np.min(np.array([costs[n] for n in names]), axis=0)
    rows: list[dict[str, float | str]] = []
    print()
    budget = f"{cfg.z_max_evals}/{cfg.z_extra_start_max_evals} evaluations per first/other start"
    print(
        f"{'z solver, same problems, ' + budget:62s} "
        f"{'cpu p50':>9s} {'cpu p99':>9s} {'J gap p50':>10s} {'J gap p90':>10s}"
    )
    for name in names:
        gap = np.array(costs[name]) / np.maximum(best, 1e-12) - 1.0
        c50, c99 = _percentiles(cpu[name])
        marker = " (configured)" if name == cfg.z_algorithm else ""
        print(
            f"  {name + marker:60s} {c50:7.2f}ms {c99:7.2f}ms {100 * np.median(gap):9.3f}% "
            f"{100 * np.percentile(gap, 90):9.3f}%"
        )
        rows.append(
            {
                "algorithm": name,
                "cpu_p50_ms": c50,
                "cpu_p99_ms": c99,
                "cost_gap_p50": float(np.median(gap)),
                "cost_gap_p90": float(np.percentile(gap, 90)),
            }
        )
    return rows


Row = tuple[str, tuple[float, float], tuple[float, float], float]


def _print_table(rows: list[Row]) -> None:
    """The timing table (wall and CPU p50/p99 per solver, median J) and the p50 speedups."""
    print()
    width = max(12, *(len(row[0]) for row in rows))
    columns = ("wall p50", "wall p99", "cpu p50", "cpu p99")
    head = f"{'solver':{width}s} " + " ".join(f"{c:>9s}" for c in columns) + f" {'median J':>10s}"
    print(head)
    print("-" * len(head))
    for name, (w50, w99), (c50, c99), med_cost in rows:
        print(f"{name:{width}s} {w50:7.2f}ms {w99:7.2f}ms {c50:7.2f}ms {c99:7.2f}ms {med_cost:10.2f}")
    speedup = rows[1][1][0] / rows[0][1][0]
    speedup_cpu = rows[1][2][0] / rows[0][2][0]
    print(f"speedup (p50 wall) {speedup:.1f}x, (p50 cpu) {speedup_cpu:.1f}x")
    for name, _, (c50, c99), _ in rows[2:]:
        print(
            f"{name}: p50 cpu {rows[1][2][0] / c50:.1f}x the paper-like; cpu p50 / p99 "
            f"{c50 / rows[0][2][0]:.2f} / {c99 / rows[0][2][1]:.2f} x production's"
        )


def _gap_summary(rel_gap: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(rel_gap)), "share_worse_1pct": float(np.mean(rel_gap > 0.01))}


def _print_gaps(rel_gap: np.ndarray, rel_gap_same: np.ndarray) -> None:
    """Production J / paper-like J - 1 per problem: as configured, and on the paper-like's objective."""
    print(
        f"production J vs paper-like J on the same problem: median {100 * np.median(rel_gap):+.2f} %, "
        f"worse than paper-like by >1 % on {100 * np.mean(rel_gap > 0.01):.0f} % of problems "
        "(production's J includes its touchdown envelope and, when on, the contact-tilt term; the paper-like "
        "J has neither)"
    )
    print(
        "  same objective (J1 + J2, production's envelope and contact term off too): median "
        f"{100 * np.median(rel_gap_same):+.2f} %, worse than paper-like by >1 % on "
        f"{100 * np.mean(rel_gap_same > 0.01):.0f} % of problems"
    )


def _time_step(setup: MpcSetup, p: Problem, wall: list[float], cpu: list[float]) -> tuple[float, int]:
    """One timed production step on ``p``, appended to ``wall`` and ``cpu``; returns its J and the z
    solve's evaluations."""
    w0, c0 = time.perf_counter(), time.thread_time()
    out = mpc_ne_step(setup, p.state, p.uav, p.ref, p.prediction, True, p.t_s)
    cpu.append(time.thread_time() - c0)
    wall.append(time.perf_counter() - w0)
    return out.cost, out.n_evals


def _main(args: argparse.Namespace) -> int:  # noqa: PLR0915  (one timed loop, its tables)
    cfg = ControlConfig()
    setup = build_setup(cfg)
    alt_setup = None if args.config is None else build_setup(load_config(args.config).control)
    alt_name = f"--config {Path(args.config).name}" if args.config else ""
    # the paper-like formulation has no touchdown envelope or contact term: its J is J1 + J2 only, so the
    # like-for-like quality check also solves each problem with production's additions off (untimed)
    setup_paper_objective = build_setup(replace(cfg, w_touchdown_envelope=0.0, alpha_contact=0.0))
    load_start = os.getloadavg()[0]
    print(
        f"mpc: {args.problems} problems from harsh-sea MPC-NE landings (seed {args.seed}); production x"
        f"{args.repeats} repeats, paper-like x1; machine {platform.machine()} x{os.cpu_count()}, shared and "
        f"loaded (1-min load average {load_start:.2f} at the start): compare the two columns of one run, "
        "not runs",
        flush=True,
    )
    problems = harvest_problems(setup, args.problems, args.seed)
    prod_wall: list[float] = []
    prod_cpu: list[float] = []
    paper_wall: list[float] = []
    paper_cpu: list[float] = []
    prod_cost: list[float] = []
    prod_evals: list[int] = []
    prod_cost_same: list[float] = []
    paper_cost: list[float] = []
    alt_wall: list[float] = []
    alt_cpu: list[float] = []
    alt_cost: list[float] = []
    alt_evals: list[int] = []
    for i, p in enumerate(problems):
        for _ in range(args.repeats):  # the two production setups alternate, so load falls on both
            cost, evals = _time_step(setup, p, prod_wall, prod_cpu)
            if alt_setup is not None:
                alt = _time_step(alt_setup, p, alt_wall, alt_cpu)
        prod_cost.append(cost)
        prod_evals.append(evals)
        if alt_setup is not None:
            alt_cost.append(alt[0])
            alt_evals.append(alt[1])
        same = mpc_ne_step(setup_paper_objective, p.state, p.uav, p.ref, p.prediction, True, p.t_s)
        prod_cost_same.append(same.cost)
        # the paper-like formulation on the same problem, with the same warm start
        w0, c0 = time.perf_counter(), time.thread_time()
        hz = horizon_data(setup, p.prediction, p.t_s)
        s0 = initial_states(p.uav, p.ref)
        warm, u_now = shifted_plan(setup, p.state, p.t_s)
        refs = references(setup, p.ref, hz, True, p.ref.yaw_rad)
        landing = LandingTerm(
            deck_z_ned_m=hz.deck_z_ned_m, tilt_sq_rad2=hz.tilt_sq_rad2, alpha_l=cfg.alpha_l, h_d_m=cfg.h_d_m
        )
        res = solve_paper_like(setup, s0, refs, u_now, landing, warm, max_evals=args.paper_max_evals)
        paper_cpu.append(time.thread_time() - c0)
        paper_wall.append(time.perf_counter() - w0)
        paper_cost.append(res.cost)
        if (i + 1) % 10 == 0:
            print(f"  {i + 1}/{len(problems)} problems", flush=True)
    rows: list[Row] = [
        ("production", _percentiles(prod_wall), _percentiles(prod_cpu), float(np.median(prod_cost))),
        ("paper-like", _percentiles(paper_wall), _percentiles(paper_cpu), float(np.median(paper_cost))),
    ]
    if alt_setup is not None:
        rows.append((alt_name, _percentiles(alt_wall), _percentiles(alt_cpu), float(np.median(alt_cost))))
    speedup = rows[1][1][0] / rows[0][1][0]
    rel_gap = np.array(prod_cost) / np.maximum(np.array(paper_cost), 1e-12) - 1.0
    rel_gap_same = np.array(prod_cost_same) / np.maximum(np.array(paper_cost), 1e-12) - 1.0
    _print_table(rows)
    _print_gaps(rel_gap, rel_gap_same)
    evals_p50, evals_p99 = (float(np.percentile(prod_evals, q)) for q in (50, 99))
    load_end = os.getloadavg()[0]
    print(
        f"production z solve: {evals_p50:.0f} objective evaluations per step at the median, "
        f"{evals_p99:.0f} at p99; 1-min load average {load_end:.2f} at the end of the timed part"
    )
    alt_summary: dict[str, object] = {}
    if alt_setup is not None:
        alt_gap = np.array(alt_cost) / np.maximum(np.array(prod_cost), 1e-12) - 1.0
        alt50, alt99 = (float(np.percentile(alt_evals, q)) for q in (50, 99))
        gap50, gap90, gap_max = (
            float(np.median(alt_gap)),
            float(np.percentile(alt_gap, 90)),
            float(alt_gap.max()),
        )
        alt_summary = {
            "config": args.config,
            "evals": {"p50": alt50, "p99": alt99},
            "j_gap_vs_production": {"median": gap50, "p90": gap90, "max": gap_max},
        }
        print(
            f"{alt_name}: {alt50:.0f} / {alt99:.0f} evaluations at p50 / p99; its J / production's J - 1 on "
            f"the same problem: median {100 * gap50:+.3f} %, p90 {100 * gap90:+.3f} %, max "
            f"{100 * gap_max:+.2f} % (one step's answer: a basin not probed this step is probed on the next)"
        )
    algos = _compare_z_algorithms(cfg, problems)
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "results": [
                        {"solver": name, "p50_ms": w50, "p99_ms": w99, "cpu_p50_ms": c50, "cpu_p99_ms": c99}
                        for name, (w50, w99), (c50, c99), _ in rows
                    ],
                    "speedup_vs_paper_like": speedup,
                    "j_gap_vs_paper_like": _gap_summary(rel_gap),
                    "j_gap_same_objective": _gap_summary(rel_gap_same),
                    "production_evals": {"p50": evals_p50, "p99": evals_p99},
                    "load_avg_1m": {"start": load_start, "end": load_end},
                    "z_algorithms": algos,
                    "config_row": alt_summary,
                },
                indent=2,
            )
            + "\n"
        )
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add `mpc` to `zerotilt bench`."""
    p = subparsers.add_parser("mpc", help="MPC step time: production vs the paper-like coupled formulation")
    p.add_argument("--json", metavar="FILE", default=None, help="also write the figures as JSON")
    p.add_argument(
        "--paper-max-evals",
        type=int,
        default=161 * 100,
        help="objective evaluations allowed to the paper-like solve (161 per gradient)",
    )
    p.add_argument("--problems", type=int, default=40, help="problems (harvested from landings)")
    p.add_argument("--repeats", type=int, default=5, help="timed repeats of the production step per problem")
    p.add_argument("--seed", type=int, default=0, help="first harsh-sea seed of the harvest")
    p.add_argument(
        "--config",
        metavar="FILE",
        default=None,
        help="also time the production step with this TOML file's [control] table on the same problems",
    )
    p.set_defaults(func=_main)
