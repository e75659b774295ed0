"""Run a campaign into a folder, resuming what is already there, and write its summary and plots.

The folder holds ``campaign.json`` (config fingerprint), ``results.jsonl`` (one landing a line, as
landings finish), ``summary.json``, ``summary.md``, ``tilt_hist.png`` and ``time_to_land.png``. The
summary and plots are always recomputed from ``results.jsonl``, never from in-memory state, so the
same file gives the same summary whoever runs :func:`write_outputs`.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from companion.config.model import Config
from companion.core.control.methods import LANDING_METHODS
from sitl_sim.campaign.backends import Backend
from sitl_sim.campaign.errors import ResultsFileError
from sitl_sim.campaign.grid import CampaignGrid, LandingKey
from sitl_sim.campaign.plots import plot_tilt_histograms, plot_time_to_land
from sitl_sim.campaign.progress import Progress
from sitl_sim.campaign.results import (
    RESULTS_NAME,
    ResultsWriter,
    check_manifest,
    last_command,
    latest_by_key,
    note_run,
    read_results,
)
from sitl_sim.campaign.summary import render_markdown, summarize
from sitl_sim.campaign.tasks import LandingFn, real_landing

__all__ = ["CampaignRun", "run_campaign", "write_outputs"]

_log = logging.getLogger(__name__)

# Expected wall time per landing, longest first: render ~10x fast; the methods by the registry's
# relative_cost (an unknown method last).
_FIDELITY_COST_RANK = {"render": 0, "fast": 1, "numeric": 2}


def longest_first(keys: list[LandingKey], grid_keys: tuple[LandingKey, ...]) -> list[LandingKey]:
    """``keys`` in the grid's landing-index order (so a partial campaign still covers every cell
    evenly), and within one landing index the expected longest landings first: the pool's last
    tasks are then short ones and no worker idles long at the end while another flies a slow one."""
    index: dict[int, int] = {}  # first position of each landing's seed in the grid
    for i, key in enumerate(grid_keys):
        index.setdefault(key.seed, i)

    def order(key: LandingKey) -> tuple[int, int, float]:
        entry = LANDING_METHODS.get(key.method)
        return (
            index.get(key.seed, len(grid_keys)),
            _FIDELITY_COST_RANK.get(key.fidelity, len(_FIDELITY_COST_RANK)),
            -entry.relative_cost if entry is not None else math.inf,
        )

    return sorted(keys, key=order)  # stable: the grid's order otherwise


@dataclass(frozen=True, kw_only=True)
class CampaignRun:
    """What one invocation did."""

    out_dir: Path
    total: int  # landings in the grid
    skipped: int  # already in results.jsonl
    flown: int  # run now (including errors)
    errors: int  # of the flown
    elapsed_s: float
    backend: str


def run_campaign(
    grid: CampaignGrid,
    cfg: Config,
    *,
    out_dir: Path,
    backend: Backend,
    landing: LandingFn = real_landing,
    retry_errors: bool = False,
    wall_limit_s: float | None = None,
    progress_stream: TextIO | None = None,
    interactive: bool = False,
    clock: Callable[[], float] = time.monotonic,
    command: str | None = None,
) -> CampaignRun:
    """Fly every landing of ``grid`` not yet in ``out_dir/results.jsonl`` and write the outputs.

    ``landing`` is the seam for tests; the command line always passes the real episode. Landings
    whose record is an error are re-flown only with ``retry_errors``. A landing running past
    ``wall_limit_s`` of wall time is recorded as an error (local backends). Raises
    :class:`ResultsFileError` if the folder was made with another configuration.
    """
    check_manifest(out_dir, cfg)
    results_path = out_dir / RESULTS_NAME
    finished = latest_by_key(read_results(results_path))
    keys = grid.landing_keys()
    todo = longest_first(
        [k for k in keys if k not in finished or (retry_errors and finished[k].is_error)], keys
    )
    skipped = len(keys) - len(todo)
    started = datetime.datetime.now(datetime.UTC)
    started_utc = started.isoformat(timespec="seconds")
    run_id = started.isoformat(timespec="microseconds")  # names this run's records (throughput)
    note_run(out_dir, command=command, backend=backend.name, started_utc=started_utc, to_fly=len(todo))
    _log.info(
        "campaign start",
        extra={"out": str(out_dir), "landings": len(keys), "resumed": skipped, "backend": backend.name},
    )
    t0_s = clock()
    progress = (
        Progress(
            total=len(keys),
            skipped=skipped,
            stream=progress_stream,
            clock=clock,
            interactive=interactive,
            workers=lambda: backend.workers,
        )
        if progress_stream is not None
        else None
    )
    flown = errors = 0
    if progress is not None:
        progress.start()
    try:
        with ResultsWriter(results_path) as writer:
            for flown_record in backend.run(landing, todo, cfg, wall_limit_s=wall_limit_s):
                record = dataclasses.replace(flown_record, run=run_id, run_wall_s=clock() - t0_s)
                writer.append(record)
                flown += 1
                errors += int(record.is_error)
                if progress is not None:
                    progress.update(error=record.is_error)
    finally:
        if progress is not None:
            progress.finish()
        write_outputs(out_dir, command=command)
    elapsed_s = clock() - t0_s
    _log.info("campaign done", extra={"flown": flown, "errors": errors, "elapsed_s": round(elapsed_s, 1)})
    return CampaignRun(
        out_dir=out_dir,
        total=len(keys),
        skipped=skipped,
        flown=flown,
        errors=errors,
        elapsed_s=elapsed_s,
        backend=backend.name,
    )


def write_outputs(out_dir: Path, *, command: str | None = None) -> dict[str, object]:
    """Recompute summary.json, summary.md and the two plots from ``out_dir/results.jsonl``.

    ``command`` (default: the latest run's, from ``campaign.json``) heads summary.md."""
    command = command if command is not None else last_command(out_dir)
    records = list(latest_by_key(read_results(out_dir / RESULTS_NAME)).values())
    summary = summarize(records)
    markdown = render_markdown(summary)
    if command:
        title_end = markdown.index("\n") + 1
        markdown = markdown[:title_end] + f"\nCommand: `{command}`\n" + markdown[title_end:]
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "summary.json").write_text(
            json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
        (out_dir / "summary.md").write_text(markdown, encoding="utf-8")
        plot_tilt_histograms(records, out_dir / "tilt_hist.png")
        plot_time_to_land(records, out_dir / "time_to_land.png")
    except OSError as err:
        raise ResultsFileError(f"cannot write the summary into {out_dir}: {err}") from err
    return summary
