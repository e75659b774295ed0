"""`zerotilt run` (the companion on the vehicle or against any autopilot) and `zerotilt sim`."""

from __future__ import annotations

import argparse
import asyncio
import faulthandler
import json
import signal
from pathlib import Path
from typing import TYPE_CHECKING

from companion.config.checks import load_flight_config
from companion.config.errors import ConfigError
from companion.config.model import Config
from companion.io.errors import LinkError

if TYPE_CHECKING:
    from companion.app import AppReport

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    run = subparsers.add_parser(
        "run",
        help="run the companion: MAVLink link, vision, deck prediction, MPC-NE, landing mission",
        description="Flies the landing mission against the autopilot at [link] url, camera frames from "
        "[link] frame_url. SIGTERM/SIGINT stop commanding cleanly and ask the autopilot to hold.",
    )
    run.add_argument("--config", help="TOML config (default: schema defaults)")
    run.add_argument("--method", default="mpc-ne", help="landing method: mpc-ne (default), standard, ...")
    run.add_argument("--report-json", help="write the run report (JSON) here on exit")
    run.add_argument(
        "--exit-on-terminal", type=float, metavar="S", help="exit S seconds after the mission ends"
    )
    run.add_argument("--max-time", type=float, metavar="S", help="stop after S seconds")
    run.set_defaults(func=_run)

    sim = subparsers.add_parser(
        "sim",
        help="SITL + companion as two processes over loopback MAVLink; prints a landing report",
        description="Starts the real-time SITL and the companion as two processes (MAVLink 2 over UDP, "
        "frames over TCP on loopback), flies one landing and prints the landing report. "
        "Exit status 0 only for a safe landing.",
    )
    sim.add_argument("--config", help="TOML config (default: schema defaults)")
    sim.add_argument("--scenario", help="deck-motion scenario (calm, paper-gazebo, harsh, irregular)")
    sim.add_argument("--wind", type=float, help="mean wind speed, m/s")
    sim.add_argument("--seed", type=int, help="seed of every random process")
    sim.add_argument("--method", help="controller method (mpc-ne, standard, ...)")
    sim.add_argument("--camera", choices=("pose", "image"), help="SITL camera: pose noise or rendered frames")
    sim.add_argument("--max-time", type=float, default=170.0, help="give up after this many seconds")
    sim.add_argument("--json", help="also write the report as JSON to this file")
    sim.add_argument("--keep", metavar="DIR", help="keep both configs and both children's reports in DIR")
    sim.add_argument(
        "--signing",
        action="store_true",
        help="MAVLink 2 signing both ways: the [link] key if configured, else a fresh random key",
    )
    sim.set_defaults(func=_sim)


def _run(args: argparse.Namespace) -> int:
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: every thread's stack
    try:
        cfg = load_flight_config(args.config, method=args.method)
    except ConfigError as err:
        print(f"zerotilt run: {err}")
        return 2
    try:
        report = asyncio.run(_serve(cfg, args))
    except LinkError as err:
        print(f"zerotilt run: {err}")
        return 1
    if args.report_json:
        Path(args.report_json).write_text(json.dumps(report.to_json(), indent=2))
    return 1 if report.error else 0


async def _serve(cfg: Config, args: argparse.Namespace) -> AppReport:
    from companion.app import CompanionApp

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    if args.max_time is not None:
        loop.call_later(args.max_time, stop.set)
    app = CompanionApp(cfg, method=args.method, exit_on_terminal_s=args.exit_on_terminal)
    return await app.run(stop)


def _sim(args: argparse.Namespace) -> int:
    from companion.launch.simulate import SimOptions, format_report, run_sim

    try:
        cfg = load_flight_config(args.config, method=args.method or "mpc-ne")
    except ConfigError as err:
        print(f"zerotilt sim: {err}")
        return 2
    opts = SimOptions(
        scenario=args.scenario,
        wind_m_s=args.wind,
        seed=args.seed,
        method=args.method,
        camera=args.camera,
        max_time_s=args.max_time,
        signing=args.signing,
    )
    try:
        report = asyncio.run(run_sim(cfg, opts, workdir=Path(args.keep) if args.keep else None))
    except LinkError as err:  # a signing key file that cannot be read
        print(f"zerotilt sim: {err}")
        return 2
    print(format_report(report))
    if args.json:
        Path(args.json).write_text(json.dumps(report.to_json(), indent=2))
    return 0 if report.safe else 1
