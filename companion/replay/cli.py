"""``zerotilt replay LOG``: re-run the estimator, the mission and the controller on a recorded flight
(or the estimator on a foreign bag) and draw it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``replay`` sub-command."""
    p: argparse.ArgumentParser = subparsers.add_parser(
        "replay",
        help="re-run the estimator and the controller's decisions on a flight log (or the estimator "
        "on a ROS 1/ROS 2 bag); plots and summary.json",
        description=(
            "Read LOG (a zerotilt log directory or .mcap, a ROS 2 bag directory or .mcap, or a ROS 1 "
            ".bag), re-run the deck estimator and, where the log has what they need, the mission state "
            "machine and the controller tick by tick in simulated time, and write PNG plots and "
            "summary.json to DIR. With the recorded config and method it reproduces the recorded "
            "predictions, setpoints and mission transitions; with another --method or --config it "
            "shows what they would have commanded on the same inputs (open loop: the vehicle did not "
            "respond to them)."
        ),
    )
    p.add_argument("log", type=Path, metavar="LOG")
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="config to replay with (default: the one recorded in the log)",
    )
    p.add_argument(
        "--method",
        default=None,
        metavar="NAME",
        help="landing method (default: the recorded one), or a deck estimator's name (as --waves-method); "
        "`zerotilt config methods` lists both",
    )
    p.add_argument(
        "--waves-method",
        default=None,
        metavar="NAME",
        help="deck estimator (default: the config's; `zerotilt config methods` lists them)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: LOG.replay next to the log)",
    )
    p.add_argument(
        "--topic",
        default=None,
        help="deck-pose topic of a foreign bag (PoseStamped, Odometry or Imu); default: picked from the bag",
    )
    p.add_argument("--frame", choices=("enu", "ned"), default="enu", help="frame of a foreign bag's poses")
    p.add_argument(
        "--tilt-noise-rad",
        type=float,
        default=0.01,
        help="1-sigma angle noise given to a foreign bag's poses",
    )
    p.add_argument(
        "--pos-noise-m",
        type=float,
        default=0.05,
        help="1-sigma position noise given to a foreign bag's poses",
    )
    p.add_argument("--level-deg", type=float, default=5.0, help="deck tilt below which a window is marked")
    p.add_argument("--no-plots", action="store_true", help="write summary.json only")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from companion.replay.errors import ReplayError
    from companion.replay.progress import Progress
    from companion.replay.run import ReplayOptions, replay

    log: Path = args.log
    out: Path = args.out if args.out is not None else log.with_name(log.name + ".replay")
    opts = ReplayOptions(
        log=log,
        out_dir=out,
        config_path=args.config,
        method=args.method,
        waves_method=args.waves_method,
        topic=args.topic,
        frame=args.frame,
        tilt_noise_rad=args.tilt_noise_rad,
        pos_noise_m=args.pos_noise_m,
        level_deg=args.level_deg,
        plots=not args.no_plots,
    )
    try:
        outcome = replay(opts, progress=None if args.quiet else Progress("replay"))
    except ReplayError as err:
        print(f"zerotilt replay: {err}", file=sys.stderr)
        return 2
    s = outcome.summary
    for problem in s["problems"]:
        print(f"zerotilt replay: warning: {problem}", file=sys.stderr)
    print(f"{s['log']}: {s['kind']} log, {s['n_observations']} observations over {s['duration_s']:.1f} s")
    print(f"method {s['method']} (config: {s['config_source']}, schedule: {s['schedule']})")
    print(f"{'horizon':>8} {'n':>7} {'roll RMS':>10} {'pitch RMS':>10}   (deg)")
    for row in s["horizons"]:
        import math

        def deg(x: float) -> str:
            return f"{math.degrees(x):10.3f}" if math.isfinite(x) else f"{'-':>10}"

        print(
            f"{row['horizon_s']:>7.2f}s {row['n']:>7} {deg(row['rms_roll_rad'])} {deg(row['rms_pitch_rad'])}"
        )
    rec = s["recorded_predictions"]
    if rec is not None:
        verdict = "reproduced" if rec["reproduced"] else "NOT reproduced"
        print(
            f"recorded predictions: {rec['n_compared']}/{rec['n_recorded']} compared, "
            f"max |diff| {rec['max_abs_diff']}, {verdict}"
        )
    m = s["mission"]
    if m["tilt_at_touchdown_deg"] is not None:
        gate = m["gate_to_touchdown_s"]
        print(
            f"deck tilt at touchdown {m['tilt_at_touchdown_deg']:.2f} deg, gate to touchdown "
            f"{'-' if gate is None else format(gate, '.1f')} s  ({m['touchdown_source']})"
        )
    tb = s["time_base"]
    print(
        f"times: seconds since {tb['origin']}"
        + (f" (UNIX {tb['start_unix_ns'] / 1e9:.3f})" if tb["start_unix_ns"] else "")
    )
    _print_decisions(s["decisions"], tb["t0_s"])
    print(f"wrote {', '.join(str(f) for f in outcome.files)}")
    return 0


def _print_decisions(d: dict[str, Any], t0_s: float | None) -> None:
    if not d.get("replayed"):
        return

    def since(t_s: float | None) -> str:
        return "-" if t_s is None or t0_s is None else f"{t_s - t0_s:.2f} s"

    sp, tr, land = d["setpoints"], d["transitions"], d["landing"]
    loop = "open loop" if d["open_loop"] else "closed"
    print(f"decisions: {d['method']} (recorded {d['recorded_method']}), {d['n_ticks']} ticks, {loop}")
    verdict = "reproduced" if sp["reproduced"] else "NOT reproduced"
    print(
        f"setpoints: {sp['n_compared']}/{sp['n_recorded']} compared, max |diff| {sp['max_abs_diff']}, "
        f"{sp['n_presence_mismatch']} streamed/not mismatches, {verdict}"
    )
    same = "same" if tr["same"] else f"differ from #{tr['first_difference']['index']}"
    print(f"mission transitions: {len(tr['recorded'])} recorded, {len(tr['replayed'])} replayed, {same}")
    for name in ("recorded", "replayed"):
        x = land[name]
        print(f"  {name:8}: landing gate {since(x['gate_t_s'])}  touchdown state {since(x['touchdown_t_s'])}")
