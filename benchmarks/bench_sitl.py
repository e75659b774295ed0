"""`zerotilt bench sitl`: lockstep real-time factor per camera mode, real-time telemetry rates, and
where the CPU of a fast-fidelity lockstep landing goes.

Lockstep: the same scripted flight (hover 3 m over the moving pad, tracking it with 20 Hz velocity set
points from the truth, reading the camera output every set point) with the camera off (the baseline),
in pose-noise mode and with the rendered 2 MP camera at 30 Hz. Real-time: the SITL in wall-clock time
sending to a UDP receiver in the same process; each stream's received rate against its configured rate.
Landing: one :func:`sitl_sim.episode.run_landing` at ``fast`` fidelity (``--landing-fidelity render``:
rendered frames through the detector) run twice, plain (the baseline CPU per simulated second) and
with a CPU timer around each component, side by side.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import socket
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any
from unittest import mock

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config

__all__ = ["register"]

TARGET_POSE_RTF = 200.0
TARGET_IMAGE_RTF = 2.0
TARGET_RATE_ERR = 0.05
PARTS: tuple[str, ...] = ("lockstep", "realtime", "landing", "throughput")

# Flies the landings named in the JSON argument with whatever ``sitl_sim`` is first on sys.path (the
# tree put first by PYTHONPATH; run with -P so the working directory does not shadow it) and prints one
# JSON line per landing: the process CPU it took (all threads: OpenCV's too), its outcome to the last
# bit and the source file of the ``sitl_sim`` it flew (so a report shows which tree ran). Uses only the
# API of the oldest tree compared (9397723): LandingSpec, run_landing(spec, cfg, max_sim_s=...), and
# loads_config for the TOML text of a second argument (the schema defaults without one).
_THROUGHPUT_SCRIPT = """
import json, sys, time
import sitl_sim
from companion.config.model import Config
from sitl_sim.episode import LandingSpec, run_landing
if len(sys.argv) > 2:
    from companion.config.loader import loads_config
    cfg = loads_config(sys.argv[2], source="--throughput-config")
else:
    cfg = Config()
for job in json.loads(sys.argv[1]):
    spec = LandingSpec(scenario=job["scenario"], wind_m_s=7.0, method=job["method"],
                       fidelity=job["fidelity"], seed=job["seed"])
    c0 = time.process_time()
    r = run_landing(spec, cfg, max_sim_s=job["max_sim_s"])
    cpu = time.process_time() - c0
    figures = [r.tilt_deg, r.rel_vz_m_s, r.offset_m, r.gate_to_touchdown_s, r.sim_time_s]
    print(json.dumps({"job": job, "cpu_s": cpu, "outcome": r.outcome, "aborts": r.aborts,
                      "figures": [None if v is None else float(v).hex() for v in figures],
                      "source": sitl_sim.__file__}), flush=True)
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser("sitl", help="SITL speed (lockstep) and telemetry-rate accuracy (real time)")
    p.add_argument("--json", help="write the figures to this JSON file")
    p.add_argument("--sim-s", type=float, default=120.0, help="simulated seconds per lockstep run (off/pose)")
    p.add_argument("--image-sim-s", type=float, default=10.0, help="simulated seconds of the rendered run")
    p.add_argument("--realtime-s", type=float, default=10.0, help="wall seconds of the real-time run")
    p.add_argument("--scenario", default="paper-gazebo")
    p.add_argument(
        "--parts",
        nargs="+",
        choices=PARTS,
        default=list(PARTS),
        help="what to run (default: all): lockstep RTFs, real-time rates, the landing's CPU by component",
    )
    p.add_argument("--landing-seed", type=int, default=1, help="seed of the component-timed landing")
    p.add_argument("--landing-scenario", default="harsh", help="sea of the component-timed landing")
    p.add_argument("--landing-max-sim-s", type=float, default=240.0, help="give-up time of that landing")
    p.add_argument(
        "--throughput-seeds",
        type=int,
        default=2,
        help="throughput: fast landings per method (seeds 10000, 10001, ...)",
    )
    p.add_argument(
        "--throughput-methods",
        nargs="+",
        help="throughput: the methods of the fast landings (default: every method in LANDING_METHODS; "
        "a baseline tree must know each one)",
    )
    p.add_argument("--throughput-render", type=int, default=1, help="throughput: render landings (mpc-ne)")
    p.add_argument(
        "--throughput-render-max-sim-s",
        type=float,
        default=240.0,
        help="throughput: give-up time of the render landings (shorter = a cheaper, partial measure)",
    )
    p.add_argument(
        "--throughput-config",
        metavar="FILE",
        help="throughput: TOML config of this tree's landings (the baseline's fly the schema defaults)",
    )
    p.add_argument(
        "--baseline-tree",
        metavar="DIR",
        help="throughput: also fly the same landings with the code of this source tree (e.g. a git "
        "worktree of the base commit), alternating with this tree's, and report the ratio",
    )
    p.add_argument(
        "--landing-fidelity",
        nargs="+",
        choices=("fast", "render"),
        default=["fast"],
        help="fidelity of that landing, one table each (render: also the frame rendering and the detector)",
    )
    p.set_defaults(func=_run)


def _cfg(**sim: Any) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(sim)
    return config_from_mapping(data)


def lockstep_rtf(cfg: Config, camera_mode: str, sim_s: float) -> dict[str, float]:
    """Wall time of ``sim_s`` simulated seconds of the scripted flight; returns rtf and frame counts."""
    from companion.core.records import VelocitySetpoint
    from sitl_sim.autopilot import Px4Mode
    from sitl_sim.lockstep import LockstepSim

    sim = LockstepSim(cfg, camera_mode=camera_mode)
    sim.arm()
    sim.takeoff(alt_m=3.0)
    sim.run_for(4.0)  # climb (not timed)
    sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(0.0, 0.0, 0.0), yaw_rate_rad_s=0.0))
    sim.set_mode(Px4Mode.OFFBOARD)
    sim.camera_output()  # frames of the climb are not counted
    frames = 0
    t_end = sim.t_s + sim_s
    t0 = time.perf_counter()
    c0 = time.process_time()
    while sim.t_s < t_end - 1e-9:
        s = sim.uav_state()
        pad = sim.truth().pad
        vn = 0.8 * (pad.pos_ned_m[0] - s.pos_ned_m[0]) + pad.vel_ned_m_s[0]
        ve = 0.8 * (pad.pos_ned_m[1] - s.pos_ned_m[1]) + pad.vel_ned_m_s[1]
        vd = 0.8 * (pad.pos_ned_m[2] - 3.0 - s.pos_ned_m[2])
        sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(vn, ve, vd), yaw_rate_rad_s=0.0))
        sim.step(0.05)
        frames += len(sim.camera_output())
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return {
        "sim_s": sim_s,
        "wall_s": wall,
        "cpu_s": cpu,
        "rtf": sim_s / cpu,
        "rtf_wall": sim_s / wall,
        "frames": frames,
        "frame_hz": frames / sim_s,
    }


async def _realtime_rates(cfg_base: Config, wall_s: float) -> dict[str, dict[str, float]]:
    from pymavlink.dialects.v20 import common as mavlink2

    from sitl_sim.mavlink_link import STREAM_MESSAGES
    from sitl_sim.realtime import RealtimeSitl

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = int(probe.getsockname()[1])
    data = config_to_mapping(cfg_base)
    data["sim"].update({"mavlink_bind_port": 0, "mavlink_remote_port": port, "frame_port": 0})
    cfg = config_from_mapping(data)
    stamps: dict[str, list[float]] = {}
    window = {"on": False}
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True

    class Rx(asyncio.DatagramProtocol):
        def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
            if not window["on"]:
                return
            now = loop.time()
            for msg in parser.parse_buffer(data) or []:
                stamps.setdefault(msg.get_type(), []).append(now)

    loop = asyncio.get_running_loop()
    rx_transport, _ = await loop.create_datagram_endpoint(Rx, local_addr=("127.0.0.1", port))
    stop = asyncio.Event()
    try:
        async with RealtimeSitl(cfg) as sitl:
            task = asyncio.create_task(sitl.run(stop))
            sink = None
            if sitl.world.camera is not None:  # a frame client, so the camera works as for a companion
                reader, writer = await asyncio.open_connection(*sitl.frame_address)
                sink = asyncio.create_task(_drain(reader))
            await asyncio.sleep(1.0)  # warm-up
            window["on"] = True
            t0 = loop.time()
            await asyncio.sleep(wall_s)
            window["on"] = False
            elapsed = loop.time() - t0
            stop.set()
            await task
            late = sitl.counters.late_steps
            frames_sent = sitl.counters.frames_sent
            if sink is not None:
                writer.close()
                sink.cancel()
    finally:
        rx_transport.close()
    out: dict[str, dict[str, float]] = {}
    for name, attr in STREAM_MESSAGES.values():
        rate = float(getattr(cfg.sim, attr))
        ts = stamps.get(name, [])
        # (n - 1) intervals over first-to-last arrival: no window-phase quantisation for slow streams
        got = (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 2 and ts[-1] > ts[0] else 0.0
        out[name] = {
            "configured_hz": rate,
            "measured_hz": got,
            "error": (got - rate) / rate if rate else 0.0,
            "received": float(len(ts)),
        }
    out["_run"] = {"wall_s": elapsed, "late_steps": float(late), "frames_sent": float(frames_sent)}
    return out


def _component_targets(fidelity: str) -> list[tuple[str, str, object, str]]:
    """(label, owner of the code, object, attribute) of each timed component; a label starting with
    spaces is part of the row above it (times are inclusive)."""
    from companion.core import pipeline
    from companion.core.control import methods, mpc
    from companion.core.mission import machine
    from companion.core.waves.estimator import WaveEstimator
    from sitl_sim import episode
    from sitl_sim.camera import SimCamera
    from sitl_sim.lockstep import LockstepSim
    from sitl_sim.render import PadRenderer
    from sitl_sim.world import SitlWorld

    render: list[tuple[str, str, object, str]] = [
        ("frame render (camera.render)", "sitl", SimCamera, "render"),
        ("  pad image (PadRenderer)", "sitl", PadRenderer, "render"),
        ("detection + PnP (process_frame)", "vision", episode, "process_frame"),
    ]
    return [
        ("physics step (world.advance)", "sitl", LockstepSim, "step"),
        ("  touchdown check", "sitl", SitlWorld, "_check_touchdown"),
        ("  camera capture", "sitl", SitlWorld, "_capture"),
        *([("    pose noise", "sitl", SimCamera, "_noisy_pose")] if fidelity == "fast" else []),
        ("telemetry sample (uav_state)", "sitl", LockstepSim, "uav_state"),
        *(render if fidelity == "render" else []),
        ("capture-time interpolation", "vision", pipeline, "interpolate_uav_state"),
        ("deck pose in NED", "vision", pipeline, "deck_observation"),
        ("waves observe", "waves", WaveEstimator, "observe"),
        ("waves identify", "waves", WaveEstimator, "identify"),
        ("waves predict", "waves", WaveEstimator, "predict"),
        ("waves health", "waves", WaveEstimator, "health"),
        ("mission step", "mission", machine, "step"),
        ("controller step (MPC)", "control", methods.LandingMethod, "step"),
        ("  z solve (solve_z)", "control", mpc, "solve_z"),
    ]


def _timed(fn: Callable[..., Any], slot: list[int]) -> Callable[..., Any]:
    clock = time.thread_time_ns

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = clock()
        try:
            return fn(*args, **kwargs)
        finally:
            slot[0] += 1
            slot[1] += clock() - t0

    return wrapper


def landing_components(scenario: str, seed: int, max_sim_s: float, fidelity: str = "fast") -> dict[str, Any]:
    """CPU per simulated second of one lockstep landing (fast fidelity and harsh sea by default,
    7 m/s wind, mpc-ne): the plain run, then the same landing with each component's CPU measured
    (inclusive). Thread CPU of the calling thread: OpenCV's own worker threads are not in it."""
    from sitl_sim.episode import LandingSpec, run_landing

    spec = LandingSpec(scenario=scenario, wind_m_s=7.0, method="mpc-ne", fidelity=fidelity, seed=seed)
    cfg = Config()
    c0 = time.thread_time()
    plain = run_landing(spec, cfg, max_sim_s=max_sim_s)
    plain_cpu = time.thread_time() - c0
    targets = _component_targets(fidelity)
    slots = {label: [0, 0] for label, *_ in targets}
    with ExitStack() as stack:
        for label, _, owner, name in targets:
            stack.enter_context(mock.patch.object(owner, name, _timed(getattr(owner, name), slots[label])))
        c0 = time.thread_time()
        timed = run_landing(spec, cfg, max_sim_s=max_sim_s)
        timed_cpu = time.thread_time() - c0
    sim_s = plain.sim_time_s
    rows: list[dict[str, Any]] = [
        {
            "component": label.strip(),
            "part_of_above": label.startswith(" "),
            "depth": (len(label) - len(label.lstrip())) // 2,
            "owner": owner,
            "calls": slots[label][0],
            "cpu_ms_per_sim_s": slots[label][1] / 1e6 / sim_s,
            "us_per_call": slots[label][1] / 1e3 / max(slots[label][0], 1),
        }
        for label, owner, _, _ in targets
    ]
    top_ms = sum(r["cpu_ms_per_sim_s"] for r in rows if not r["part_of_above"])
    return {
        "spec": spec.key(),
        "fidelity": fidelity,
        "outcome": plain.outcome,
        "same_landing_timed": plain.outcome == timed.outcome and plain.sim_time_s == timed.sim_time_s,
        "sim_s": sim_s,
        "cpu_s": plain_cpu,
        "cpu_ms_per_sim_s": 1e3 * plain_cpu / sim_s,
        "timed_cpu_ms_per_sim_s": 1e3 * timed_cpu / sim_s,
        "rest_ms_per_sim_s": 1e3 * timed_cpu / sim_s - top_ms,
        "landings_per_min_per_core": 60.0 / plain_cpu if plain_cpu > 0.0 else math.inf,
        "components": rows,
    }


def _print_landing(r: dict[str, Any]) -> None:
    print(
        f"{r['fidelity']}-fidelity lockstep landing {r['spec']}: {r['outcome']} after "
        f"{r['sim_s']:.1f} s simulated"
        + ("" if r["same_landing_timed"] else "  (the timed run flew differently!)")
    )
    print(
        f"baseline, no timers: {r['cpu_ms_per_sim_s']:.1f} ms CPU per simulated s "
        f"({r['cpu_s']:.2f} s CPU for the landing = {r['landings_per_min_per_core']:.1f} landings/min "
        f"per core); with the component timers: {r['timed_cpu_ms_per_sim_s']:.1f} ms"
    )
    total = r["timed_cpu_ms_per_sim_s"]
    print(
        f"{'component (inclusive CPU)':<34}{'code':<9}{'calls':>7}{'ms/sim-s':>10}{'us/call':>9}{'share':>8}"
    )
    for c in r["components"]:
        name = "  " * c["depth"] + c["component"]
        print(
            f"{name:<34}{c['owner']:<9}{c['calls']:>7}{c['cpu_ms_per_sim_s']:>10.2f}"
            f"{c['us_per_call']:>9.1f}{100.0 * c['cpu_ms_per_sim_s'] / total:>7.1f}%"
        )
    print(
        f"{'rest (mission, pipeline, loop)':<34}{'':<9}{'':>7}{r['rest_ms_per_sim_s']:>10.2f}{'':>9}"
        f"{100.0 * r['rest_ms_per_sim_s'] / total:>7.1f}%"
    )
    ctl = next(c for c in r["components"] if c["component"] == "controller step (MPC)")
    print(
        f"{'total outside the controller':<34}{'':<9}{'':>7}{total - ctl['cpu_ms_per_sim_s']:>10.2f}{'':>9}"
        f"{100.0 * (total - ctl['cpu_ms_per_sim_s']) / total:>7.1f}%"
    )


def _fly_in_subprocess(
    jobs: list[dict[str, Any]], tree: str | None, config_toml: str | None = None
) -> list[dict[str, Any]]:
    """Run :data:`_THROUGHPUT_SCRIPT` on ``jobs`` in a fresh interpreter with ``tree`` (None: the tree
    this module is in) first on its path, and not the working directory (``-P``: neither an editable
    install nor the directory the bench was started from may pick the code); this tree's in the
    environment its campaign workers get (:data:`sitl_sim.campaign.backends.WORKER_THREAD_ENV`), a
    baseline tree's in this one's; ``config_toml`` the config's TOML text (None: schema defaults)."""
    import subprocess
    import sys

    from sitl_sim.campaign.backends import unset_worker_env

    env = dict(os.environ)
    if tree is None:
        env.update(unset_worker_env(env))
    root = Path(__file__).resolve().parents[1] if tree is None else Path(tree).resolve()
    env["PYTHONPATH"] = os.pathsep.join([str(root), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    done = subprocess.run(
        [sys.executable, "-P", "-c", _THROUGHPUT_SCRIPT, json.dumps(jobs)]
        + ([] if config_toml is None else [config_toml]),
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"landings in {tree or 'this tree'} failed: {done.stderr.strip()[-2000:]}")
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def throughput_jobs(
    methods: tuple[str, ...], fast_seeds: int, render_landings: int, render_max_sim_s: float
) -> list[dict[str, Any]]:
    """The throughput landings: ``fast_seeds`` fast ones per method, then ``render_landings`` render
    ones with mpc-ne (harsh sea, 7 m/s wind, seeds from 10000)."""
    jobs: list[dict[str, Any]] = [
        {"scenario": "harsh", "method": m, "fidelity": "fast", "seed": 10_000 + k, "max_sim_s": 240.0}
        for k in range(fast_seeds)
        for m in methods
    ]
    jobs += [
        {"scenario": "harsh", "method": "mpc-ne", "fidelity": "render", "seed": 10_000 + k, "max_sim_s": m_s}
        for k, m_s in enumerate([render_max_sim_s] * render_landings)
    ]
    return jobs


def throughput_figures(landed: list[dict[str, Any]], fidelity: str) -> dict[str, Any]:
    """The figures of one tree's landings at ``fidelity`` (records of :data:`_THROUGHPUT_SCRIPT`):
    count, CPU s, simulated s, landings per CPU-minute and CPU ms per simulated second (the cost of
    the code apart from how long its landings last)."""
    rows = [r for r in landed if r["job"]["fidelity"] == fidelity]
    cpu = sum(r["cpu_s"] for r in rows)
    sim = sum(float.fromhex(r["figures"][4]) for r in rows)
    return {
        "landings": len(rows),
        "cpu_s": cpu,
        "landings_per_cpu_min": 60.0 * len(rows) / cpu if cpu > 0.0 else math.nan,
        "sim_s": sim,
        "cpu_ms_per_sim_s": 1e3 * cpu / sim if sim > 0.0 else math.nan,
    }


def throughput(
    fast_seeds: int,
    render_landings: int,
    render_max_sim_s: float,
    baseline_tree: str | None,
    methods: tuple[str, ...] | None = None,
    config_path: str | None = None,
) -> dict[str, Any]:
    """Landings per CPU-minute at fast fidelity (every method, ``fast_seeds`` seeds each, harsh sea,
    7 m/s wind) and at render fidelity (mpc-ne), each landing in a fresh process per tree; with
    ``baseline_tree`` the same landings also with that tree's code, the two trees alternating landing
    by landing (so machine load falls on both alike), and whether every outcome is identical.
    ``methods``: those of the fast landings (default: every method of
    :data:`companion.core.control.methods.LANDING_METHODS`); ``config_path``: a TOML config for this
    tree's landings (the baseline's fly the schema defaults)."""
    from companion.core.control.methods import METHOD_NAMES

    methods = METHOD_NAMES if methods is None else methods
    jobs = throughput_jobs(methods, fast_seeds, render_landings, render_max_sim_s)
    trees: list[tuple[str, str | None]] = [("this tree", None)]
    if baseline_tree is not None:
        trees.append(("baseline", baseline_tree))
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in trees}
    config_toml = None if config_path is None else Path(config_path).read_text(encoding="utf-8")
    for job in jobs:  # alternate the trees landing by landing
        for name, tree in trees:
            runs[name].extend(_fly_in_subprocess([job], tree, config_toml if tree is None else None))
    out: dict[str, Any] = {
        "trees": {},
        "landings": len(jobs),
        "baseline_tree": baseline_tree,
        "methods": list(methods),
        "config": config_path,
    }
    for name, landed in runs.items():
        per = {fidelity: throughput_figures(landed, fidelity) for fidelity in ("fast", "render")}
        out["trees"][name] = {
            "by_fidelity": per,
            "landings": landed,
            "source": sorted({str(Path(r["source"]).parent) for r in landed}),
        }
    if baseline_tree is not None:
        new, old = runs["this tree"], runs["baseline"]
        key = ("outcome", "aborts", "figures")
        out["identical"] = [
            tuple(a[k] for k in key) == tuple(b[k] for k in key) for a, b in zip(new, old, strict=True)
        ]
        new_f, old_f = out["trees"]["this tree"]["by_fidelity"], out["trees"]["baseline"]["by_fidelity"]
        shared = [f for f in ("fast", "render") if old_f[f]["landings"]]
        out["speedup"] = {
            f: new_f[f]["landings_per_cpu_min"] / old_f[f]["landings_per_cpu_min"] for f in shared
        }
        # the same ratio per simulated second: apart from how long the two trees' landings take
        out["speedup_per_sim_s"] = {
            f: old_f[f]["cpu_ms_per_sim_s"] / new_f[f]["cpu_ms_per_sim_s"] for f in shared
        }
    return out


def _worker_env_text() -> str:
    from sitl_sim.campaign.backends import WORKER_THREAD_ENV

    return ", ".join(f"{k}={os.environ.get(k, v)}" for k, v in WORKER_THREAD_ENV.items())


def _shell_env_text() -> str:
    """The thread variables of the campaign workers' environment as this shell sets them (a
    baseline tree's landings run in it)."""
    from sitl_sim.campaign.backends import WORKER_THREAD_ENV

    return ", ".join(f"{k}={os.environ.get(k, 'unset: one thread per core')}" for k in WORKER_THREAD_ENV)


def _print_throughput(r: dict[str, Any]) -> None:
    print(
        f"throughput: {r['landings']} landings per tree (harsh, 7 m/s; fast: "
        f"{', '.join(r['methods'])}; render: mpc-ne), process CPU of a fresh interpreter per landing; "
        "this tree's as its campaign workers run (" + _worker_env_text() + ")"
    )
    if r["baseline_tree"] is not None:
        print(
            f"the baseline's in this shell's environment ({_shell_env_text()}); set the same in the shell "
            "to compare the code alone"
        )
    for name, tree in r["trees"].items():
        print(f"{name}: sitl_sim from {', '.join(tree['source'])}")
    if r.get("config"):
        print(
            f"this tree's landings with --throughput-config {r['config']}; the baseline's with the defaults"
        )
    print(
        f"{'tree':<12}{'fidelity':<10}{'landings':>9}{'CPU s':>9}{'sim s':>9}{'landings/CPU-min':>18}"
        f"{'CPU ms/sim s':>14}"
    )
    for name, tree in r["trees"].items():
        for fidelity, f in tree["by_fidelity"].items():
            if f["landings"]:
                print(
                    f"{name:<12}{fidelity:<10}{f['landings']:>9}{f['cpu_s']:>9.1f}{f['sim_s']:>9.1f}"
                    f"{f['landings_per_cpu_min']:>18.1f}{f['cpu_ms_per_sim_s']:>14.1f}"
                )
    if "speedup" in r:
        ratios = ", ".join(f"{f} {v:.2f}x" for f, v in r["speedup"].items())
        same = sum(r["identical"])
        print(
            f"this tree / baseline ({r['baseline_tree']}): {ratios}; "
            f"{same} of {len(r['identical'])} landings identical to the last bit"
        )
        per_sim = ", ".join(f"{f} {v:.2f}x" for f, v in r["speedup_per_sim_s"].items())
        print(
            f"  per simulated second (CPU ms/sim s, baseline / this tree): {per_sim} (landings/CPU-min also "
            "counts how long each tree's landings last)"
        )


async def _drain(reader: asyncio.StreamReader) -> None:
    while await reader.read(1 << 20):
        pass


def _run(args: argparse.Namespace) -> int:
    parts = set(args.parts)
    base = _cfg(scenario=args.scenario, wind_mean_m_s=7.0)
    results: dict[str, Any] = {"load_avg_1m": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    print(
        f"zerotilt bench sitl  (load avg {results['load_avg_1m']:.2f} on {results['cpu_count']} cores; "
        "timings are noisy on a shared machine)"
    )
    targets: dict[str, bool] = {}
    if "lockstep" in parts:
        targets.update(_lockstep_part(base, args, results))
    if "realtime" in parts:
        targets.update(_realtime_part(args, results))
    if "landing" in parts:
        print()
        tables = []
        for fidelity in args.landing_fidelity:
            landing = landing_components(
                args.landing_scenario, args.landing_seed, args.landing_max_sim_s, fidelity
            )
            tables.append(landing)
            _print_landing(landing)
            print()
        results["landing_components"] = tables[0] if len(tables) == 1 else tables
    if "throughput" in parts:
        print()
        results["throughput"] = throughput(
            args.throughput_seeds,
            args.throughput_render,
            args.throughput_render_max_sim_s,
            args.baseline_tree,
            None if args.throughput_methods is None else tuple(args.throughput_methods),
            args.throughput_config,
        )
        _print_throughput(results["throughput"])
    results["targets"] = targets
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=float))
    return 0 if all(targets.values()) else 1


def _lockstep_part(base: Config, args: argparse.Namespace, results: dict[str, Any]) -> dict[str, bool]:
    results["lockstep_off"] = lockstep_rtf(base, "off", args.sim_s)
    results["lockstep_pose"] = lockstep_rtf(base, "pose", args.sim_s)
    try:
        results["lockstep_image"] = lockstep_rtf(base, "image", args.image_sim_s)
    except ImportError as err:
        results["lockstep_image"] = {"error": str(err)}
    off, pose, img = results["lockstep_off"], results["lockstep_pose"], results["lockstep_image"]
    cam = base.camera
    print()
    print("RTF = simulated s / CPU s of this process (one core); wall-clock RTF beside it")
    print(
        f"{'lockstep run':<34}{'sim s':>7}{'CPU s':>8}{'RTF':>8}{'wall RTF':>10}{'frames/s':>10}"
        f"{'target':>9}  ok"
    )
    rows = [("camera off (baseline)", off, None), ("pose-noise camera", pose, TARGET_POSE_RTF)]
    if "rtf" in img:
        rows.append((f"rendered {cam.width_px}x{cam.height_px} camera", img, TARGET_IMAGE_RTF))
    for name, r, target in rows:
        ok = "" if target is None else ("yes" if r["rtf"] >= target else "NO")
        tgt = "" if target is None else f">={target:g}x"
        print(
            f"{name:<34}{r['sim_s']:>7.0f}{r['cpu_s']:>8.2f}{r['rtf']:>7.1f}x{r['rtf_wall']:>9.1f}x"
            f"{r['frame_hz']:>10.1f}{tgt:>9}  {ok}"
        )
    if "rtf" in pose:
        print(f"{'pose-camera RTF / baseline RTF':<34}{'':>15}{pose['rtf'] / off['rtf']:>7.2f}x")
    return {
        "pose_rtf_ok": pose["rtf"] >= TARGET_POSE_RTF,
        "image_rtf_ok": bool(img.get("rtf", 0.0) >= TARGET_IMAGE_RTF),
    }


def _realtime_part(args: argparse.Namespace, results: dict[str, Any]) -> dict[str, bool]:
    hover = {"start_alt_m": 3.0, "boat_pos_ned_m": [0.0, 0.0, 0.0]}  # over the pad: the camera sees it
    results["realtime"] = asyncio.run(_realtime_rates(_cfg(scenario=args.scenario, **hover), args.realtime_s))
    try:  # the same with the 2 MP renderer in the loop (hovering over the pad, so tags are drawn)
        image_cfg = _cfg(
            scenario=args.scenario, camera_mode="image", start_alt_m=3.0, boat_pos_ned_m=[0.0, 0.0, 0.0]
        )
        results["realtime_image"] = asyncio.run(_realtime_rates(image_cfg, args.realtime_s))
    except ImportError as err:
        results["realtime_image"] = {"error": str(err)}
    print()
    worst = 0.0
    for key, title in (("realtime", "pose-noise camera"), ("realtime_image", "rendered 2 MP camera")):
        rt = results[key]
        if "_run" not in rt:
            print(f"real time, {title}: not run ({rt.get('error')})")
            continue
        print(f"real time, {title}:")
        print(f"{'  stream':<22}{'configured Hz':>14}{'measured Hz':>13}{'error':>9}{'target':>9}  ok")
        for name, r in rt.items():
            if name.startswith("_"):
                continue
            worst = max(worst, abs(r["error"]))
            ok = "yes" if abs(r["error"]) <= TARGET_RATE_ERR else "NO"
            print(
                f"  {name:<20}{r['configured_hz']:>14.1f}{r['measured_hz']:>13.2f}"
                f"{r['error'] * 100:>8.1f}%{'5%':>9}  {ok}"
            )
        print(
            f"  (over {rt['_run']['wall_s']:.1f} s wall; {rt['_run']['frames_sent']:.0f} frames sent; "
            f"{rt['_run']['late_steps']:.0f} physics steps ran late and caught up)"
        )
    results["worst_rate_error"] = worst
    return {"rates_ok": worst <= TARGET_RATE_ERR and not math.isnan(worst)}
