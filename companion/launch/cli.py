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
from companion.io.errors import LinkError, LinkUrlError
from companion.launch.exit_status import ExitStatus, exit_table_text, run_status

if TYPE_CHECKING:
    from companion.app import AppReport

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    run = subparsers.add_parser(
        "run",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=exit_table_text(),
        help="run the companion: MAVLink link, vision, deck prediction, MPC-NE, landing mission",
        description="Flies the landing mission against the autopilot at [link] url, camera frames from "
        "[link] frame_url. SIGTERM/SIGINT stop commanding cleanly and ask the autopilot to hold. "
        "By default it never arms or takes off: it waits for the pilot's switch to OFFBOARD or the "
        "ground station's MAV_CMD_USER_1 (param1 1 engage, 0 release).",
    )
    run.add_argument("--config", help="TOML config (default: schema defaults)")
    run.add_argument(
        "--method",
        default="mpc-ne",
        help="landing method (default mpc-ne; `zerotilt config methods` lists them)",
    )
    run.add_argument("--report-json", help="write the run report (JSON) here on exit")
    run.add_argument(
        "--exit-on-terminal", type=float, metavar="S", help="exit S seconds after the mission ends"
    )
    run.add_argument("--max-time", type=float, metavar="S", help="stop after S seconds")
    run.set_defaults(func=_run)

    sim = subparsers.add_parser(
        "sim",
        help="SITL + companion as two processes over loopback MAVLink; prints a landing report",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=exit_table_text(),
        description="Starts the real-time SITL and the companion as two processes (MAVLink 2 over UDP, "
        "frames over TCP on loopback), flies one landing and prints the landing report. "
        "Exit status 0 only for a safe landing (the table below).",
    )
    sim.add_argument("--config", help="TOML config (default: schema defaults)")
    sim.add_argument(
        "--scenario",
        help="deck-motion scenario (calm, paper-gazebo, harsh, irregular, rough, swell, trace:FILE)",
    )
    sim.add_argument("--wind", type=float, help="mean wind speed, m/s")
    sim.add_argument("--seed", type=int, help="seed of every random process")
    sim.add_argument("--method", help="landing method (`zerotilt config methods` lists them)")
    sim.add_argument("--camera", choices=("pose", "image"), help="SITL camera: pose noise or rendered frames")
    sim.add_argument("--max-time", type=float, default=170.0, help="give up after this many seconds")
    sim.add_argument("--json", help="also write the report as JSON to this file")
    sim.add_argument("--keep", metavar="DIR", help="keep both configs and both children's reports in DIR")
    sim.add_argument(
        "--stall-in-land",
        type=float,
        default=0.0,
        metavar="S",
        help="fault injection: stop the companion process (SIGSTOP) for S seconds when it enters LAND",
    )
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
        return int(ExitStatus.CONFIG_ERROR)
    try:
        report = asyncio.run(_serve(cfg, args))
    except LinkUrlError as err:  # a malformed [link] url or frame_url: the config's fault
        print(f"zerotilt run: {err}")
        return int(ExitStatus.CONFIG_ERROR)
    except LinkError as err:
        print(f"zerotilt run: {err}")
        return int(ExitStatus.ERROR)
    doc = report.to_json()
    if args.report_json:
        Path(args.report_json).write_text(json.dumps(doc, indent=2))
    return int(run_status(doc))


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
        return int(ExitStatus.CONFIG_ERROR)
    opts = SimOptions(
        scenario=args.scenario,
        wind_m_s=args.wind,
        seed=args.seed,
        method=args.method,
        camera=args.camera,
        max_time_s=args.max_time,
        stall_in_land_s=args.stall_in_land,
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
    return report.exit_status
