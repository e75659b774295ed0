"""One replay, end to end: read, choose config and methods, re-run the estimator and (when the log
has what they need) the mission's and the controller's decisions, score, draw, write summary.json."""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion import __version__
from companion.config import Config, ConfigError, load_config, loads_config
from companion.config.sections.waves import migrate_waves
from companion.core.control.errors import ControlError
from companion.core.control.methods import LANDING_METHODS, METHOD_NAMES
from companion.core.pipeline import make_core
from companion.core.touchdown import Touchdown, landing_gate_s, touchdown_from_estimator
from companion.core.waves import ESTIMATOR_METHODS, WavesError, make_estimator
from companion.core.waves.methods.ar_kf import ArKfConfig
from companion.core.waves.methods.lsq_kf import LsqKfConfig
from companion.io.flight_log import IdentificationStarted, core_code_digest
from companion.io.flight_log.sim_truth import read_sim_touchdown
from companion.replay.analysis import (
    FIG_HORIZONS_S,
    gate_times,
    horizon_scores,
    mission_times,
    observed_series,
)
from companion.replay.decisions import (
    DecisionReplay,
    is_chain_event,
    replay_decisions,
    setpoint_difference,
)
from companion.replay.engine import ReplayResult, max_recorded_difference, run_estimator
from companion.replay.errors import ReplayError
from companion.replay.plots import plot_altitude_tilt, plot_decisions, plot_error_by_horizon, plot_predictions
from companion.replay.source import DECISION_TOPICS, ReplayInput, load_input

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
    method: str | None = None  # a landing method or (for the estimator alone) a deck estimator
    waves_method: str | None = None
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
            recorded = loads_config(inp.run_info.config_toml, source=f"{inp.path} (recorded config)")
            return _as_flown(recorded, inp.run_info.config_toml), "recorded"
        except ConfigError as err:
            problems.append(f"recorded config does not load with this version ({err}); using defaults")
    return Config(), "defaults"


_WAVES_BEFORE: tuple[tuple[type[Any], str, str, object], ...] = (
    (LsqKfConfig, "lsq-kf", "fallback", "ar"),
    (ArKfConfig, "ar-kf", "forward_backward", False),
)
"""(table record, table, key, the value a log without the key flew with)."""


def _as_flown(cfg: Config, recorded_toml: str) -> Config:
    """A recorded config as it flew, for keys whose default changed since: written before
    ``[mission] auto_engage`` existed, the companion engaged by itself; before ``[wind]`` was
    recorded, the wind feed-forward and the yaw into the wind were off; before lsq-kf's
    ``fallback`` existed, it fell back on the AR of the observations (``ar``); before ar-kf's
    ``forward_backward`` existed, its AR was fitted forward only."""
    try:
        doc = tomllib.loads(recorded_toml)
    except tomllib.TOMLDecodeError:
        return cfg
    waves = doc.get("waves", {})
    if isinstance(waves, dict):
        was = migrate_waves(waves).section  # the recorded keys in today's tables
        for record_type, table, key, value in _WAVES_BEFORE:
            recorded = was.get(table, {})
            if isinstance(recorded, dict) and key not in recorded:
                record = dataclasses.replace(cfg.waves.methods.get(record_type), **{key: value})
                methods = cfg.waves.methods.with_record(record)
                cfg = dataclasses.replace(cfg, waves=dataclasses.replace(cfg.waves, methods=methods))
    mission, wind = doc.get("mission", {}), doc.get("wind", {})
    if isinstance(mission, dict) and "auto_engage" not in mission:
        cfg = dataclasses.replace(cfg, mission=dataclasses.replace(cfg.mission, auto_engage=True))
    if isinstance(wind, dict):
        off = {k: False for k in ("feed_forward", "yaw_into_wind") if k not in wind}
        if off:
            cfg = dataclasses.replace(cfg, wind=dataclasses.replace(cfg.wind, **off))
    return cfg


def _recorded_config(inp: ReplayInput, cfg: Config, config_source: str) -> Config | None:
    """The config the log was recorded with (None when it does not say or does not load)."""
    if config_source == "recorded":
        return cfg
    if inp.run_info is None or not inp.run_info.config_toml.strip():
        return None
    try:
        recorded = loads_config(inp.run_info.config_toml, source=f"{inp.path} (recorded config)")
    except ConfigError:
        return None
    return _as_flown(recorded, inp.run_info.config_toml)


def _methods(inp: ReplayInput, opts: ReplayOptions) -> tuple[str | None, str | None]:
    """(landing method, deck estimator) asked for; ``--method`` may name either (the names differ)."""
    landing, waves = None, opts.waves_method
    name = opts.method
    if name is None or name in METHOD_NAMES:
        landing = name
    elif name in ESTIMATOR_METHODS:
        if waves is not None and waves != name:
            raise ReplayError(f"{inp.path}: --method {name!r} and --waves-method {waves!r} disagree")
        waves = name
    else:
        raise ReplayError(
            f"{inp.path}: unknown method {name!r}; landing methods: {', '.join(METHOD_NAMES)}; "
            f"deck estimators: {', '.join(ESTIMATOR_METHODS)}"
        )
    if waves is not None and waves not in ESTIMATOR_METHODS:
        raise ReplayError(
            f"{inp.path}: unknown waves method {waves!r}; deck estimators: {', '.join(ESTIMATOR_METHODS)}"
        )
    return landing, waves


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
    landing, waves_method = _methods(inp, opts)
    try:
        est = make_estimator(cfg.waves, waves_method)
    except WavesError as err:
        raise ReplayError(f"{inp.path}: {err}") from err

    recorded_methods = {e.method for e in inp.events if isinstance(e, IdentificationStarted)}
    same_method = recorded_methods <= {est.method}
    has_schedule = any(isinstance(e, IdentificationStarted) for e in inp.events)
    recorded_cfg = _recorded_config(inp, cfg, config_source)
    same_waves = recorded_cfg is not None and cfg.waves == recorded_cfg.waves
    schedule = "recorded" if has_schedule and same_waves and same_method else "synchronous"

    n_est = len(inp.events)
    n_chain = sum(map(is_chain_event, inp.core_events))
    total = n_est + (0 if inp.missing_decision_topics else n_chain)
    result = run_estimator(
        inp.events,
        est,
        schedule=schedule,
        progress=None if progress is None else lambda i: progress(i, total),
    )
    problems += result.notes
    observed = observed_series(inp.observations)
    decisions, doc = _decisions(
        inp,
        cfg,
        recorded_cfg,
        landing,
        est.method,
        None if progress is None else lambda i: progress(n_est + i, total),
    )
    if decisions is not None:
        problems += decisions.notes
        doc.update(_decisions_figures(inp, decisions, observed))
    elif inp.kind == "zerotilt":
        problems.append(str(doc["why_not"]))
    summary = _summary(inp, opts, result, config_source, problems)
    summary["decisions"] = doc
    files: list[Path] = []
    try:
        opts.out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ReplayError(f"{opts.out_dir}: cannot create output directory: {err.strerror or err}") from err
    if opts.plots and observed.t_s.size >= 2:
        files += _plots(inp, opts, result, observed, summary)
    if opts.plots and decisions is not None and decisions.ticks:
        tb = summary["time_base"]
        t0_s = decisions.ticks[0].t_s if tb["t0_s"] is None else tb["t0_s"]
        files.append(
            plot_decisions(
                opts.out_dir / "decisions.png",
                decisions.ticks,
                inp.transitions,
                decisions.transitions,
                t0_s=t0_s,
                t_label=f"time since {tb['origin']} (s)",
                title=f"{inp.path.name}: recorded vs replayed {decisions.method}"
                + (" (open loop)" if doc["open_loop"] else ""),
            )
        )
    summary["plots"] = [f.name for f in files]
    out = opts.out_dir / "summary.json"
    out.write_text(json.dumps(_clean(summary), indent=2, sort_keys=False) + "\n", encoding="utf-8")
    files.append(out)
    return ReplayOutcome(summary=summary, files=tuple(files))


_OPEN_LOOP_NOTE = (
    "open loop: the replayed core saw the recorded vehicle statuses; the vehicle did not respond to "
    "the replayed commands, so after the first difference they show what {method} would have "
    "commanded on the recorded flight, not what would have happened"
)


def _decisions(
    inp: ReplayInput,
    cfg: Config,
    recorded_cfg: Config | None,
    landing: str | None,
    waves_method: str,
    progress: Callable[[int], None] | None,
) -> tuple[DecisionReplay | None, dict[str, Any]]:
    """Re-run the mission and the controller, or say (naming the topics) why it cannot be done."""
    if inp.kind != "zerotilt":
        return None, {"replayed": False, "why_not": "a foreign bag carries no control ticks"}
    start = inp.core_start
    if inp.missing_decision_topics or start is None:
        named = "; ".join(f"{t} ({DECISION_TOPICS[t]})" for t in inp.missing_decision_topics)
        why = (
            f"{inp.path}: mission and controller decisions cannot be replayed: the log has no {named} "
            "(written before the app logged its ticks, or cut short before them); the estimator was replayed"
        )
        return None, {"replayed": False, "why_not": why, "missing_topics": list(inp.missing_decision_topics)}
    method = landing or start.method
    extra = ""
    entry = LANDING_METHODS.get(method)  # an unknown recorded name fails in make_core, below
    if entry is not None and entry.needs_true_future:
        extra = "; the oracle planner is given the estimator's prediction (a flight log has no true future)"
    try:
        setup = make_core(cfg, method=method, waves_method=waves_method)
    except (ControlError, WavesError) as err:
        raise ReplayError(f"{inp.path}: {err}") from err
    changed = _changed_core_sections(cfg, recorded_cfg)
    same_estimator = waves_method == start.waves_method and "waves" not in changed
    schedule = "recorded" if same_estimator else "at-tick"
    result = replay_decisions(
        inp.core_events,
        setup,
        start,
        schedule=schedule,
        follow_recorded_failures=method == start.method,
        progress=progress,
    )
    digest = core_code_digest()
    if start.code_digest and start.code_digest != digest:
        note = (
            f"{inp.path}: the core's code differs from the recording's (digest {start.code_digest[:12]} "
            f"recorded, {digest[:12]} here): differences may come from the code, not the inputs"
        )
        result = dataclasses.replace(result, notes=(*result.notes, note))
    open_loop = method != start.method or bool(changed) or not same_estimator
    return result, {
        "replayed": True,
        "method": method,
        "recorded_method": start.method,
        "waves_method": waves_method,
        "recorded_waves_method": start.waves_method,
        "seed": start.seed,
        "identification_schedule": schedule,
        "config_sections_changed": changed,
        "core_code": {
            "recorded": start.code_digest or None,
            "replayed": digest,
            "same": start.code_digest == digest if start.code_digest else None,
        },
        "open_loop": open_loop,
        "note": (
            _OPEN_LOOP_NOTE.format(method=method)
            if open_loop
            else "closed: the recorded method and config on the recorded inputs: every decision reproducible"
        )
        + extra,
    }


_CORE_SECTIONS = ("waves", "control", "mission", "wind")  # what make_core and the core's steps read


def _changed_core_sections(cfg: Config, recorded: Config | None) -> list[str]:
    """The config sections the core reads that differ from the recorded config's (all of them when
    the recorded config is unknown)."""
    if recorded is None:
        return list(_CORE_SECTIONS)
    return [name for name in _CORE_SECTIONS if getattr(cfg, name) != getattr(recorded, name)]


def time_base(inp: ReplayInput, observed: Any) -> dict[str, Any]:
    """The origin of the times in plots and ``*_since_start_s`` figures: the run's start (the log's
    run information; in logs written before it was recorded, the core's start), else the first
    observation (a foreign bag). ``*_t_s`` figures stay on the log's own clock."""
    info = inp.run_info
    if info is not None and info.t_start_s is not None:
        return {"t0_s": info.t_start_s, "origin": "the run's start", "start_unix_ns": info.start_unix_ns}
    if inp.core_start is not None:
        t_core = inp.core_start.t_s
        unix = None if info is None else round(t_core * 1e9) + info.epoch_offset_ns
        return {"t0_s": t_core, "origin": "the run's start", "start_unix_ns": unix}
    t_first = float(observed.t_s[0]) if observed.t_s.size else None
    return {"t0_s": t_first, "origin": "the first observation", "start_unix_ns": None}


def _since(t_s: float | None, t0_s: float | None) -> float | None:
    return None if t_s is None or t0_s is None else t_s - t0_s


def _landing(pairs: list[tuple[float, str]], observed: Any) -> dict[str, Any]:
    """Landing gate and touchdown of one mission run, from the estimator's view
    (:func:`companion.core.touchdown.touchdown_from_estimator`)."""
    td = touchdown_from_estimator(pairs, observed.t_s, observed.roll_rad, observed.pitch_rad)
    return {
        "gate_t_s": landing_gate_s(pairs),
        "touchdown_t_s": None if td is None else td.t_s,
        "gate_to_touchdown_s": None if td is None else td.gate_to_touchdown_s,
        "tilt_at_touchdown_deg": None if td is None else td.tilt_deg,
        "touchdown_source": None if td is None else td.source.value,
    }


def _touchdown(inp: ReplayInput, observed: Any, problems: list[str]) -> Touchdown | None:
    """The log's touchdown: the simulator's truth kept beside the log when there is one, else the
    estimator's view (one definition with the landing report: :mod:`companion.core.touchdown`)."""
    pairs = [(t.t_s, t.to_state) for t in inp.transitions]
    truth, why = read_sim_touchdown(Path(inp.path), landing_gate_s(pairs))
    if why is not None:
        problems.append(why)
    return truth or touchdown_from_estimator(pairs, observed.t_s, observed.roll_rad, observed.pitch_rad)


def _decisions_figures(inp: ReplayInput, res: DecisionReplay, observed: Any) -> dict[str, Any]:
    """Recorded against replayed: setpoints, commands, transitions, landing gate and touchdown."""
    ticks = [t for t in res.ticks if not t.recorded.error]
    diffs = [setpoint_difference(t.recorded.setpoint, t.setpoint) for t in ticks]
    both = [
        d
        for t, d in zip(ticks, diffs, strict=True)
        if t.recorded.setpoint is not None and t.setpoint is not None
    ]
    finite = [d for d in both if math.isfinite(d)]
    first = next((t.t_s for t, d in zip(ticks, diffs, strict=True) if d > REPRODUCE_TOL), None)
    cmd_diff = [t for t in ticks if t.command != t.recorded.command]
    rec = [(tr.t_s, tr.from_state, tr.to_state, tr.reason) for tr in inp.transitions]
    rep = [(tr.t_s, tr.from_state.value, tr.to_state.value, tr.reason) for tr in res.transitions]

    def same(a: tuple[float, str, str, str], b: tuple[float, str, str, str]) -> bool:
        return abs(a[0] - b[0]) <= REPRODUCE_TOL and a[1:] == b[1:]

    k = next((i for i, (a, b) in enumerate(zip(rec, rep, strict=False)) if not same(a, b)), None)
    if k is None and len(rec) != len(rep):
        k = min(len(rec), len(rep))

    def row(x: tuple[float, str, str, str]) -> dict[str, Any]:
        return {"t_s": x[0], "from": x[1], "to": x[2], "reason": x[3]}

    n_sp = sum(t.recorded.setpoint is not None for t in ticks)
    presence = sum((t.recorded.setpoint is None) != (t.setpoint is None) for t in ticks)
    f = res.final
    replayed_landing = _landing([(x[0], x[2]) for x in rep], observed)
    replayed_landing.update(
        {
            "final_state": f.state.value,
            "outcome": f.outcome.value,
            "attempts": f.attempts,
            "aborts": f.reacquires + f.confidence_drops + f.mpc_faults,
        }
    )
    return {
        "n_ticks": len(res.ticks),
        "n_recorded_tick_failures": len(res.ticks) - len(ticks),
        "n_replayed_tick_failures": sum(bool(t.error) for t in res.ticks),
        "n_ticks_placed_inexactly": res.n_ticks_placed_inexactly,
        "n_identifications": res.n_identifications,
        "setpoints": {
            "n_recorded": n_sp,
            "n_replayed": sum(t.setpoint is not None for t in ticks),
            "n_compared": len(both),
            "n_presence_mismatch": presence,
            "n_hold_mismatch": len(both) - len(finite),
            "max_abs_diff": max(finite) if finite else None,
            "first_difference_t_s": first,
            "reproduced": bool(n_sp and len(finite) == len(both) == n_sp and not presence and first is None),
        },
        "commands": {
            "n_mismatch": len(cmd_diff),
            "first_difference_t_s": cmd_diff[0].t_s if cmd_diff else None,
        },
        "transitions": {
            "recorded": [row(x) for x in rec],
            "replayed": [row(x) for x in rep],
            "same": k is None,
            "first_difference": None
            if k is None
            else {
                "index": k,
                "recorded": row(rec[k]) if k < len(rec) else None,
                "replayed": row(rep[k]) if k < len(rep) else None,
            },
        },
        "landing": {
            "recorded": _landing([(x[0], x[2]) for x in rec], observed),
            "replayed": replayed_landing,
        },
    }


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
    gate, _ = mission_times(inp.transitions)
    td = _touchdown(inp, observed, problems)
    tb = time_base(inp, observed)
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
            "touchdown_t_s": None if td is None else td.t_s,
            "gate_to_touchdown_s": None if td is None else td.gate_to_touchdown_s,
            "tilt_at_touchdown_deg": None if td is None else td.tilt_deg,
            "touchdown_source": None if td is None else td.source.value,
            "gate_since_start_s": _since(gate, tb["t0_s"]),
            "touchdown_since_start_s": None if td is None else _since(td.t_s, tb["t0_s"]),
            "transitions": [
                {"t_s": t.t_s, "from": t.from_state, "to": t.to_state, "reason": t.reason}
                for t in inp.transitions
            ],
        },
        "time_base": tb,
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
    tb = summary["time_base"]
    t0_s = float(observed.t_s[0]) if tb["t0_s"] is None else float(tb["t0_s"])
    t_label = f"time since {tb['origin']} (s)"
    files = [
        plot_predictions(
            out / "predictions_roll_pitch.png",
            observed,
            scores,
            f"{name}: {result.method} ({result.schedule})",
            t0_s=t0_s,
            t_label=t_label,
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
            touchdown=_touchdown(inp, observed, []),
            t_label=t_label,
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
