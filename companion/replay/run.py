"""One replay, end to end: read, choose config and method, re-run, score, draw, write summary.json."""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from companion import __version__
from companion.config import Config, ConfigError, load_config, loads_config
from companion.core.waves import WavesError, make_estimator
from companion.io.flight_log import IdentificationStarted
from companion.replay.analysis import (
    FIG_HORIZONS_S,
    gate_times,
    horizon_scores,
    mission_times,
    observed_series,
    tilt_rad,
)
from companion.replay.engine import ReplayResult, max_recorded_difference, run_estimator
from companion.replay.errors import ReplayError
from companion.replay.plots import plot_altitude_tilt, plot_error_by_horizon, plot_predictions
from companion.replay.source import ReplayInput, load_input

__all__ = ["ReplayOptions", "ReplayOutcome", "replay"]

_log = logging.getLogger(__name__)

# recorded and replayed predictions agree when within this (floating-point noise only)
REPRODUCE_TOL = 1e-9


@dataclass(frozen=True, kw_only=True)
class ReplayOptions:
    """What ``zerotilt replay`` was asked for."""

    log: Path
    out_dir: Path
    config_path: Path | None = None
    method: str | None = None
    topic: str | None = None
    frame: str = "enu"
    tilt_noise_rad: float = 0.01
    pos_noise_m: float = 0.05
    level_deg: float = 5.0
    horizon_step_s: float = 0.05
    plots: bool = True


@dataclass(frozen=True, kw_only=True)
class ReplayOutcome:
    """The summary written to ``summary.json`` and the files written."""

    summary: dict[str, Any]
    files: tuple[Path, ...]


def _choose_config(inp: ReplayInput, opts: ReplayOptions, problems: list[str]) -> tuple[Config, str]:
    if opts.config_path is not None:
        try:
            return load_config(opts.config_path), f"file:{opts.config_path}"
        except ConfigError as err:
            raise ReplayError(str(err)) from err
    if inp.run_info is not None and inp.run_info.config_toml.strip():
        try:
            return loads_config(inp.run_info.config_toml, source=f"{inp.path} (recorded config)"), "recorded"
        except ConfigError as err:
            problems.append(f"recorded config does not load with this version ({err}); using defaults")
    return Config(), "defaults"


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _clean(obj: Any) -> Any:
    """JSON-safe: non-finite floats become None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def replay(opts: ReplayOptions, *, progress: Callable[[int, int], None] | None = None) -> ReplayOutcome:
    """Run one replay and write its outputs under ``opts.out_dir``. Raises :class:`ReplayError`.

    ``progress(done, total)`` is called as the estimator works through the log's events.
    """
    inp = load_input(
        opts.log,
        topic=opts.topic,
        frame=opts.frame,
        tilt_noise_rad=opts.tilt_noise_rad,
        pos_noise_m=opts.pos_noise_m,
    )
    problems = list(inp.problems)
    cfg, config_source = _choose_config(inp, opts, problems)
    try:
        est = make_estimator(cfg.waves, opts.method)
    except WavesError as err:
        raise ReplayError(f"{inp.path}: {err}") from err

    recorded_methods = {e.method for e in inp.events if isinstance(e, IdentificationStarted)}
    same_method = recorded_methods <= {est.method}
    has_schedule = any(isinstance(e, IdentificationStarted) for e in inp.events)
    schedule = "recorded" if has_schedule and config_source == "recorded" and same_method else "synchronous"

    total = len(inp.events)
    result = run_estimator(
        inp.events,
        est,
        schedule=schedule,
        progress=None if progress is None else lambda i: progress(i, total),
    )
    problems += result.notes
    observed = observed_series(inp.observations)
    summary = _summary(inp, opts, result, config_source, problems)
    files: list[Path] = []
    try:
        opts.out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ReplayError(f"{opts.out_dir}: cannot create output directory: {err.strerror or err}") from err
    if opts.plots and observed.t_s.size >= 2:
        files += _plots(inp, opts, result, observed, summary)
    summary["plots"] = [f.name for f in files]
    out = opts.out_dir / "summary.json"
    out.write_text(json.dumps(_clean(summary), indent=2, sort_keys=False) + "\n", encoding="utf-8")
    files.append(out)
    return ReplayOutcome(summary=summary, files=tuple(files))


def _horizon_grid(result: ReplayResult, step_s: float) -> list[float]:
    if not result.predictions:
        return list(FIG_HORIZONS_S)
    p = result.predictions[0]
    longest = p.prediction.t_end_s - p.t_s
    n = max(1, math.floor(longest / step_s + 1e-9))
    return [round(k * step_s, 10) for k in range(n + 1)]


def _summary(
    inp: ReplayInput, opts: ReplayOptions, result: ReplayResult, config_source: str, problems: list[str]
) -> dict[str, Any]:
    observed = observed_series(inp.observations)
    replayed = [(p.t_s, p.prediction) for p in result.predictions]
    recorded = [(p.t_s, p.prediction) for p in inp.recorded_predictions if p.method == result.method]
    n_other = len(inp.recorded_predictions) - len(recorded)
    fig = [s.figures() for s in horizon_scores(replayed, observed, FIG_HORIZONS_S)]
    fig_rec = [s.figures() for s in horizon_scores(recorded, observed, FIG_HORIZONS_S)] if recorded else None
    n_cmp, worst = max_recorded_difference(result)
    gate, touchdown = mission_times(inp.transitions)
    tilt_td = None
    if touchdown is not None and observed.t_s.size:
        tilt = tilt_rad(observed.roll_rad, observed.pitch_rad)
        tilt_td = float(np.degrees(np.interp(touchdown, observed.t_s, tilt)))
    h = result.final_health
    return {
        "log": str(inp.path),
        "kind": inp.kind,
        "source_topic": inp.source_topic,
        "recorded_software_version": inp.run_info.software_version if inp.run_info else None,
        "recorded_command": inp.run_info.command if inp.run_info else None,
        "replay_software_version": __version__,
        "method": result.method,
        "config_source": config_source,
        "schedule": result.schedule,
        "t_first_observation_s": float(observed.t_s[0]) if observed.t_s.size else None,
        "duration_s": float(observed.t_s[-1] - observed.t_s[0]) if observed.t_s.size else 0.0,
        "n_observations": int(observed.t_s.size),
        "n_predictions": len(result.predictions),
        "n_not_ready": result.not_ready,
        "n_identifications": len(result.identifications),
        "n_failed_identifications": result.failed_identifications,
        "horizons": fig,
        "recorded_horizons": fig_rec,
        "recorded_predictions": {
            "n_recorded": len(recorded),
            "n_recorded_other_methods": n_other,
            "n_compared": n_cmp,
            "max_abs_diff": _finite_or_none(worst) if n_cmp else None,
            "reproduced": bool(n_cmp == len(recorded) and n_cmp > 0 and worst <= REPRODUCE_TOL),
        }
        if inp.recorded_predictions
        else None,
        "confident_from_s": result.confident_from_s,
        "final_health": None
        if h is None
        else {
            "confident": h.confident,
            "reason": h.reason,
            "skill_0p5_rad": _finite_or_none(h.skill_0p5_rad),
            "skill_1p0_rad": _finite_or_none(h.skill_1p0_rad),
            "fft_accuracy_hz": _finite_or_none(h.fft_accuracy_hz),
            "n_modes": list(h.n_modes),
            "rejected": h.rejected.total,
        },
        "mission": {
            "gate_t_s": gate,
            "gate_times_s": gate_times(inp.transitions),
            "touchdown_t_s": touchdown,
            "gate_to_touchdown_s": None if gate is None or touchdown is None else touchdown - gate,
            "tilt_at_touchdown_deg": tilt_td,
            "transitions": [
                {"t_s": t.t_s, "from": t.from_state, "to": t.to_state, "reason": t.reason}
                for t in inp.transitions
            ],
        },
        "level_window_deg": opts.level_deg,
        "problems": problems,
    }


def _plots(
    inp: ReplayInput, opts: ReplayOptions, result: ReplayResult, observed: Any, summary: dict[str, Any]
) -> list[Path]:
    out = opts.out_dir
    name = inp.path.name
    replayed = [(p.t_s, p.prediction) for p in result.predictions]
    scores = horizon_scores(replayed, observed, FIG_HORIZONS_S)
    t0_s = float(observed.t_s[0])
    files = [
        plot_predictions(
            out / "predictions_roll_pitch.png",
            observed,
            scores,
            f"{name}: {result.method} ({result.schedule})",
            t0_s=t0_s,
        ),
        plot_altitude_tilt(
            out / "altitude_tilt.png",
            observed,
            inp.uav,
            inp.mpc,
            inp.transitions,
            inp.setpoints,
            t0_s=t0_s,
            level_deg=opts.level_deg,
            title=f"{name}: altitude and deck tilt",
        ),
    ]
    grid = _horizon_grid(result, opts.horizon_step_s)
    curves = [(f"replayed {result.method}", [s.figures() for s in horizon_scores(replayed, observed, grid)])]
    recorded = [(p.t_s, p.prediction) for p in inp.recorded_predictions if p.method == result.method]
    if recorded:
        curves.append(("recorded", [s.figures() for s in horizon_scores(recorded, observed, grid)]))
    summary["error_by_horizon"] = curves[0][1]
    files.append(
        plot_error_by_horizon(out / "error_by_horizon.png", curves, f"{name}: prediction error by horizon")
    )
    return files
