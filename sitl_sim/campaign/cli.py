"""`zerotilt campaign`: N seeded landings per grid cell, on a local pool or a Dask cluster."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sitl_sim.campaign.grid import CampaignGrid

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "campaign",
        help="Monte-Carlo landings across seas, winds, methods and fidelities (resumable)",
        description="Flies --landings seeded landings in every cell of scenario x wind x method x "
        "fidelity, streams them to OUT/results.jsonl, and writes OUT/summary.json, summary.md, "
        "tilt_hist.png and time_to_land.png. Re-running the same command resumes: finished landings "
        "are skipped. Each grid option may be repeated.",
    )
    p.add_argument(
        "--scenario",
        action="append",
        help="calm, paper-gazebo, harsh, irregular, rough, swell, trace:FILE (default harsh)",
    )
    p.add_argument("--wind", action="append", type=float, help="mean wind, m/s, with turbulence (default 7)")
    p.add_argument(
        "--method",
        action="append",
        help="landing method (default: every registered one; `zerotilt config methods` lists them)",
    )
    p.add_argument("--fidelity", action="append", help="numeric, fast, render (default fast)")
    p.add_argument("--landings", type=int, default=10, help="landings per cell (default 10)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed; landing i's seed derives from it")
    p.add_argument("--out", required=True, help="campaign folder (created, or resumed if it exists)")
    p.add_argument("--config", help="TOML config of every landing (default: schema defaults)")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="local worker processes (default: all cores; 0 = in this process)",
    )
    where.add_argument("--dask", metavar="tcp://HOST:PORT", help="run on this Dask scheduler instead")
    p.add_argument(
        "--landing-timeout",
        type=float,
        default=3600.0,
        metavar="S",
        help="wall-clock seconds after which a hung landing is recorded as an error (default 3600; "
        "local pool and --workers 0 only)",
    )
    p.add_argument("--retry-errors", action="store_true", help="re-fly landings recorded as errors")
    p.add_argument(
        "--report-only", action="store_true", help="only recompute the summary and plots from results.jsonl"
    )
    p.add_argument(
        "--merge",
        nargs="+",
        metavar="DIR",
        help="merge these campaign folders (shards of one campaign: same config and version) into --out, "
        "each landing once, and write its summary; flies nothing",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from companion.config.errors import ConfigError
    from companion.config.loader import load_config
    from sitl_sim.campaign.backends import Backend, DaskBackend, InlineBackend, LocalPoolBackend
    from sitl_sim.campaign.errors import CampaignError
    from sitl_sim.campaign.runner import run_campaign, write_outputs

    out_dir = Path(args.out)
    try:
        if args.merge:
            from sitl_sim.campaign.merge import merge_campaigns

            count = merge_campaigns([Path(d) for d in args.merge], out_dir)
            write_outputs(out_dir)
            print(
                f"merged {count} landings from {len(args.merge)} folders; summary: {out_dir / 'summary.md'}"
            )
            return 0
        if args.report_only:
            write_outputs(out_dir)
            print(f"summary: {out_dir / 'summary.md'}")
            return 0
        grid = _grid(args)
        cfg = load_config(args.config)
        backend: Backend
        if args.dask:
            backend = DaskBackend.connect(args.dask)
        elif args.workers < 0:
            raise CampaignError(f"--workers must be >= 0, got {args.workers}")
        elif args.workers == 0:
            backend = InlineBackend()
        else:
            backend = LocalPoolBackend(args.workers)
        try:
            run = run_campaign(
                grid,
                cfg,
                out_dir=out_dir,
                backend=backend,
                wall_limit_s=args.landing_timeout if args.landing_timeout > 0 else None,
                retry_errors=args.retry_errors,
                progress_stream=sys.stderr,
                interactive=sys.stderr.isatty(),
                command=_command_line(args, grid),
            )
        finally:
            if isinstance(backend, DaskBackend):
                backend.close()
    except (CampaignError, ConfigError) as err:
        print(f"zerotilt campaign: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            f"interrupted; landings so far are in {out_dir}/results.jsonl: re-run to resume", file=sys.stderr
        )
        return 130
    rate = 60.0 * run.flown / run.elapsed_s if run.elapsed_s > 0 else 0.0
    print(
        f"{run.flown} landings flown ({run.errors} errors), {run.skipped} resumed, "
        f"{run.elapsed_s:.0f} s on {run.backend} ({rate:.1f} landings/min); summary: {out_dir / 'summary.md'}"
    )
    return 1 if run.errors else 0


def _command_line(args: argparse.Namespace, grid: CampaignGrid) -> str:
    """The command that (re)produces this campaign, spelled out in full (for summary.md)."""
    words = ["zerotilt", "campaign"]
    for option, values in (
        ("--scenario", grid.scenarios),
        ("--wind", tuple(f"{w:g}" for w in grid.winds_m_s)),
        ("--method", grid.methods),
        ("--fidelity", grid.fidelities),
    ):
        for value in values:
            words += [option, value]
    words += ["--landings", str(grid.landings), "--seed", str(grid.seed), "--out", args.out]
    if args.config:
        words += ["--config", args.config]
    words += ["--dask", args.dask] if args.dask else ["--workers", str(args.workers)]
    return shlex.join(words)


def _grid(args: argparse.Namespace) -> CampaignGrid:
    from sitl_sim.campaign.grid import METHODS, CampaignGrid

    return CampaignGrid(
        scenarios=tuple(args.scenario or ("harsh",)),
        winds_m_s=tuple(args.wind or (7.0,)),
        methods=tuple(args.method or METHODS),
        fidelities=tuple(args.fidelity or ("fast",)),
        landings=args.landings,
        seed=args.seed,
    )
