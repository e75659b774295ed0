"""`zerotilt bench predict`: deck-motion prediction error, confidence time and compute, per method.

Methods (all measured in the same run, on the same observation streams): the default estimator
(``waves.method``) and every other registered one (``companion.core.waves.registry.ESTIMATORS``,
or those of ``--methods``; ``paper-fft-kf`` is the baseline the ratios are taken to), and ``limit``:
the best linear predictor given the true process and the same noise, heave included
(:mod:`benchmarks.predict_limit`;
generated seas only, evaluated every ``--limit-every`` seconds). Scenarios: ``paper-gazebo``,
``harsh`` (>= 20 seeds), ``irregular``, ``rough``, ``swell`` with the vision-like stream,
``harsh-imu`` (the IMU-like stream), or those of ``--scenarios`` (``trace:FILE`` included). Seeds
start at ``--seed-start``: figures reported as results use seeds >= 10000, never used for tuning.
Error: roll and pitch pooled, prediction made at an observation time vs the *truth* at that time
plus the horizon, sampled every ``--eval-every`` seconds after ``--warmup`` seconds of observation.
Identification runs synchronously here but is timed on its own (the app runs it in an executor).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.predict_limit import LimitPredictor
from companion.config.errors import ConfigError
from companion.config.loader import config_from_mapping
from companion.config.sections.waves import WavesConfig
from companion.core.records import DeckPrediction
from companion.core.waves import make_estimator
from companion.core.waves.registry import estimator_names
from sitl_sim.observe import make_observation_model, observe
from sitl_sim.seas import DeckMotion, make_deck_motion

__all__ = ["parse_variant", "register", "run"]

HORIZONS_S: tuple[float, ...] = (0.25, 0.5, 1.0)
_Z90 = 1.6448536269514722  # the two-sided 90 % interval of a Gaussian: mean +- 1.645 sigma


@dataclass
class _Acc:
    err: dict[float, list[float]] = field(default_factory=lambda: {h: [] for h in HORIZONS_S})
    heave: dict[float, list[float]] = field(default_factory=lambda: {h: [] for h in HORIZONS_S})
    covered: dict[float, list[bool]] = field(default_factory=lambda: {h: [] for h in HORIZONS_S})
    seed_rms: dict[float, list[float]] = field(default_factory=lambda: {h: [] for h in HORIZONS_S})
    not_ready: int = 0
    evals: int = 0
    with_std: int = 0
    confident_s: list[float] = field(default_factory=list)

    def mark(self) -> dict[float, int]:
        """Where the next seed's errors start (for :meth:`close_seed`)."""
        return {h: len(self.err[h]) for h in HORIZONS_S}

    def close_seed(self, start: dict[float, int]) -> None:
        """Record the RMS of the errors since ``start`` as one seed's."""
        for h in HORIZONS_S:
            self.seed_rms[h].append(_rms(self.err[h][start[h] :]))


def _run_one(
    method: str,
    cfg: WavesConfig,
    scenario: str,
    seed: int,
    stream_name: str,
    duration_s: float,
    warmup_s: float,
    eval_every_s: float,
    acc: _Acc,
    update_ms: list[float],
    ident_ms: list[float],
    update_cpu_ms: list[float],
    ident_cpu_ms: list[float],
) -> None:
    motion = make_deck_motion(scenario, seed)
    stream = observe(
        motion, make_observation_model(stream_name), t_start_s=0.0, duration_s=duration_s, seed=seed
    )
    records = stream.records()
    est = make_estimator(cfg, method)
    state = est.init()
    t_first = records[0].t_s
    next_eval = t_first + warmup_s
    next_health = t_first
    confident_at = math.inf
    n_grid = round(max(HORIZONS_S) / 0.25) + 1
    for obs in records:
        c0, t0 = time.thread_time(), time.perf_counter()
        state = est.observe(state, obs)
        update_ms.append((time.perf_counter() - t0) * 1e3)
        update_cpu_ms.append((time.thread_time() - c0) * 1e3)
        if est.identify_due(state, obs.t_s):
            state, window = est.begin_identification(state, obs.t_s)
            c0, t0 = time.thread_time(), time.perf_counter()
            modes = est.identify(window)
            ident_ms.append((time.perf_counter() - t0) * 1e3)
            ident_cpu_ms.append((time.thread_time() - c0) * 1e3)
            state = est.apply_identification(state, modes)
        if obs.t_s >= next_health and not math.isfinite(confident_at):
            next_health = obs.t_s + 0.5
            if est.health(state, obs.t_s).confident:
                confident_at = obs.t_s - t_first
        if obs.t_s >= next_eval:
            next_eval = obs.t_s + eval_every_s
            acc.evals += 1
            pred = est.predict(state, obs.t_s, 0.25, n_grid)
            if not isinstance(pred, DeckPrediction):
                acc.not_ready += 1
                continue
            t_h = obs.t_s + np.array(HORIZONS_S)
            r, p, z = motion.sample(t_h)
            pr, pp, pz = pred.sample(t_h)
            sd = pred.std_at(t_h)
            acc.with_std += sd is not None
            for k, h in enumerate(HORIZONS_S):
                acc.err[h].extend((float(pr[k] - r[k]), float(pp[k] - p[k])))
                acc.heave[h].append(float(pz[k] - z[k]))
                if sd is not None:
                    acc.covered[h].extend(
                        (abs(pr[k] - r[k]) <= _Z90 * sd[0][k], abs(pp[k] - p[k]) <= _Z90 * sd[1][k])
                    )
    acc.confident_s.append(confident_at)


def _run_limit(
    scenario: str,
    seed: int,
    stream_name: str,
    duration_s: float,
    warmup_s: float,
    every_s: float,
    acc: _Acc,
    *,
    window_s: float = 30.0,
    with_heave: bool = True,
) -> bool:
    """The limit's errors on the same stream as the methods; False when the deck's process is not
    known (a recording). ``window_s``: the limit's memory; ``with_heave`` False: the limit of a
    predictor that reads roll and pitch only (``limit-rp``)."""
    motion = make_deck_motion(scenario, seed)
    if not isinstance(motion, DeckMotion):
        return False
    model = make_observation_model(stream_name)
    stream = observe(motion, model, t_start_s=0.0, duration_s=duration_s, seed=seed)
    # Heave informs roll and pitch only when it shares their wave components (the spectral seas).
    coherent = with_heave and any(
        ax.n == motion.heave.n and bool(np.array_equal(ax.freq_hz, motion.heave.freq_hz))
        for ax in (motion.roll, motion.pitch)
    )
    lim = LimitPredictor(
        roll=motion.roll,
        pitch=motion.pitch,
        noise_var_rad2=model.angle_sigma_rad**2,
        heave=motion.heave if coherent else None,
        heave_noise_var_m2=model.heave_noise_m**2,
        window_s=window_s,
        max_horizon_s=max(HORIZONS_S),
    )
    rows = [stream.roll_rad, stream.pitch_rad]
    y = np.vstack([*rows, stream.z_ned_m - motion.z_mean_ned_m] if coherent else rows)
    h = np.array(HORIZONS_S)
    next_eval = float(stream.t_s[0]) + warmup_s
    for t in stream.t_s:
        if t < next_eval:
            continue
        next_eval = float(t) + every_s
        acc.evals += 1
        mean, sd = lim.predict(stream.t_s, y, float(t), h)
        r, p, _ = motion.sample(t + h)
        for k, hk in enumerate(HORIZONS_S):
            e = (float(mean[0, k] - r[k]), float(mean[1, k] - p[k]))
            acc.err[hk].extend(e)
            acc.covered[hk].extend((abs(e[0]) <= _Z90 * sd[0, k], abs(e[1]) <= _Z90 * sd[1, k]))
    return True


def _rms(x: list[float]) -> float:
    return math.sqrt(float(np.mean(np.square(x)))) if x else math.nan


def _p95(x: list[float]) -> float:
    return float(np.percentile(np.abs(x), 95)) if x else math.nan


def _limit_rows(
    scenarios: tuple[tuple[str, str, str, int], ...],
    seed_start: int,
    duration_s: float,
    warmup_s: float,
    every_s: float,
    window_s: float,
    names: tuple[str, ...],
) -> list[dict[str, object]]:
    """The rows of ``limit`` (heave read when it shares the wave components) and ``limit-rp``
    (roll and pitch alone) on every scenario whose process is known (none for a recording)."""
    rows: list[dict[str, object]] = []
    for label, scenario, stream, n_seeds in scenarios:
        for name in names:
            acc = _Acc()
            known = True
            for seed in range(seed_start, seed_start + n_seeds):
                start = acc.mark()
                known = _run_limit(
                    scenario,
                    seed,
                    stream,
                    duration_s,
                    warmup_s,
                    every_s,
                    acc,
                    window_s=window_s,
                    with_heave=name == "limit",
                )
                if not known:
                    break
                acc.close_seed(start)
            if not known:
                break
            rows += [
                {
                    "method": name,
                    "scenario": label,
                    "horizon_s": h,
                    "rms_rad": _rms(acc.err[h]),
                    "p95_rad": _p95(acc.err[h]),
                    "heave_rms_m": None,
                    "n_seeds": n_seeds,
                    "not_ready_fraction": 0.0,
                    "coverage_90": float(np.mean(acc.covered[h])) if acc.covered[h] else None,
                    "std_fraction": 1.0,
                    "seed_rms_rad": acc.seed_rms[h],
                }
                for h in HORIZONS_S
            ]
    return rows


def run(
    *,
    harsh_seeds: int,
    other_seeds: int,
    duration_s: float,
    warmup_s: float,
    eval_every_s: float,
    seed_start: int = 0,
    only: tuple[str, ...] = (),
    limit_every_s: float = 1.0,
    estimators: tuple[str, ...] = (),
    variants: tuple[tuple[str, str, WavesConfig], ...] = (),
    limit_window_s: float = 30.0,
    limit_roll_pitch: bool = False,
) -> dict[str, object]:
    """Run the benchmark and return the JSON-ready result (see benchmarks/README.md). ``estimators``:
    the methods to measure (default: all registered, the configured default first); ``variants``:
    extra rows ``(label, method, config)`` (see :func:`parse_variant`), e.g. an earlier default;
    ``limit_window_s``: the limit's memory; ``limit_roll_pitch``: also the row ``limit-rp``, the
    limit of a predictor that reads roll and pitch but not heave."""
    cfg = WavesConfig()
    names = estimators or estimator_names()
    unknown = [m for m in names if m not in estimator_names()]
    if unknown:
        registered = ", ".join(estimator_names())
        raise ValueError(f"unknown estimators {', '.join(unknown)}; registered: {registered}")
    methods: list[tuple[str, str, WavesConfig]] = [
        (m, m, cfg) for m in dict.fromkeys(m for m in (cfg.method, *names) if m in names)
    ]
    methods += list(variants)
    scenarios: tuple[tuple[str, str, str, int], ...] = (
        ("paper-gazebo", "paper-gazebo", "vision", other_seeds),
        ("harsh", "harsh", "vision", harsh_seeds),
        ("irregular", "irregular", "vision", other_seeds),
        ("rough", "rough", "vision", other_seeds),
        ("swell", "swell", "vision", other_seeds),
        ("harsh-imu", "harsh", "imu", max(other_seeds // 2, 1)),
    )
    if only:
        known = {s[0]: s for s in scenarios}
        scenarios = tuple(
            known.get(name, (name, name, "vision", harsh_seeds if name == "harsh" else other_seeds))
            for name in only
        )
    results: list[dict[str, object]] = []
    confidence: list[dict[str, object]] = []
    compute: list[dict[str, object]] = []
    for label_m, method, cfg_m in methods:
        update_ms: list[float] = []
        ident_ms: list[float] = []
        update_cpu_ms: list[float] = []
        ident_cpu_ms: list[float] = []
        for label, scenario, stream, n_seeds in scenarios:
            acc = _Acc()
            for seed in range(seed_start, seed_start + n_seeds):
                start = acc.mark()
                _run_one(
                    method,
                    cfg_m,
                    scenario,
                    seed,
                    stream,
                    duration_s,
                    warmup_s,
                    eval_every_s,
                    acc,
                    update_ms,
                    ident_ms,
                    update_cpu_ms,
                    ident_cpu_ms,
                )
                acc.close_seed(start)
            for h in HORIZONS_S:
                results.append(
                    {
                        "method": label_m,
                        "scenario": label,
                        "horizon_s": h,
                        "rms_rad": _rms(acc.err[h]),
                        "p95_rad": _p95(acc.err[h]),
                        "heave_rms_m": _rms(acc.heave[h]),
                        "n_seeds": n_seeds,
                        "not_ready_fraction": acc.not_ready / max(acc.evals, 1),
                        "coverage_90": float(np.mean(acc.covered[h])) if acc.covered[h] else None,
                        "std_fraction": acc.with_std / max(acc.evals - acc.not_ready, 1),
                        "seed_rms_rad": acc.seed_rms[h],
                    }
                )
            finite = [c for c in acc.confident_s if math.isfinite(c)]
            confidence.append(
                {
                    "method": label_m,
                    "scenario": label,
                    # Median over the seeds that became confident; null when none did.
                    "time_to_confident_s": float(np.median(finite)) if finite else None,
                    "confident_fraction": len(finite) / max(len(acc.confident_s), 1),
                }
            )
        compute.append(
            {
                "method": label_m,
                "update_p50_ms": float(np.percentile(update_ms, 50)),
                "update_p99_ms": float(np.percentile(update_ms, 99)),
                "identify_p50_ms": float(np.percentile(ident_ms, 50)) if ident_ms else 0.0,
                "identify_p99_ms": float(np.percentile(ident_ms, 99)) if ident_ms else 0.0,
                # Thread CPU time: what the call costs without the other engineers' processes.
                "update_cpu_p99_ms": float(np.percentile(update_cpu_ms, 99)),
                "identify_cpu_p99_ms": float(np.percentile(ident_cpu_ms, 99)) if ident_cpu_ms else 0.0,
            }
        )
    results += _limit_rows(
        scenarios,
        seed_start,
        duration_s,
        warmup_s,
        limit_every_s,
        limit_window_s,
        ("limit", "limit-rp") if limit_roll_pitch else ("limit",),
    )
    return {
        "default_method": cfg.method,
        "machine": f"{platform.node()} {platform.processor() or platform.machine()} (shared, loaded)",
        "settings": {
            "duration_s": duration_s,
            "warmup_s": warmup_s,
            "eval_every_s": eval_every_s,
            "harsh_seeds": harsh_seeds,
            "other_seeds": other_seeds,
            "seed_start": seed_start,
            "limit_every_s": limit_every_s,
            "limit_window_s": limit_window_s,
        },
        "results": results,
        "compute": compute,
        "confidence": confidence,
    }


def _find(results: list[dict[str, object]], m: str, s: str, h: float) -> dict[str, object] | None:
    return next((x for x in results if x["method"] == m and x["scenario"] == s and x["horizon_s"] == h), None)


def _ratio_rows(
    results: list[dict[str, object]], methods: list[str], scen: list[str], base: str, lines: list[str]
) -> None:
    for s in scen:
        for h in HORIZONS_S:
            rb = _find(results, base, s, h)
            row = f"{s:<13}{h:>6.2f}  "
            for m in methods:
                r = _find(results, m, s, h)
                ok = r is not None and rb is not None and float(str(rb["rms_rad"])) > 0.0
                text = (
                    f"{float(str(r['rms_rad'])) / float(str(rb['rms_rad'])):.2f}"
                    if ok and r and rb
                    else "n/a"
                )
                row += f"{text:>26}"
            lines.append(row)


def _seed_ratios(results: list[dict[str, object]], m: str, base: str, s: str, h: float) -> list[float]:
    """Seed by seed, ``m``'s RMS over ``base``'s (the seeds both measured)."""
    r, rb = _find(results, m, s, h), _find(results, base, s, h)
    if r is None or rb is None:
        return []
    num, den = r.get("seed_rms_rad"), rb.get("seed_rms_rad")
    if not isinstance(num, list) or not isinstance(den, list):
        return []
    return [float(a) / float(b) for a, b in zip(num, den, strict=False) if float(b) > 0.0]


def _seed_ratio_rows(
    results: list[dict[str, object]], methods: list[str], scen: list[str], base: str, lines: list[str]
) -> None:
    lines.append(f"ratio RMS vs {base} seed by seed: mean +- std [min-max] (the spread a few seeds hide):")
    for s in scen:
        for h in HORIZONS_S:
            row = f"{s:<13}{h:>6.2f}  "
            for m in methods:
                x = _seed_ratios(results, m, base, s, h)
                text = (
                    f"{np.mean(x):.2f} +-{np.std(x, ddof=1) if len(x) > 1 else 0.0:.2f} "
                    f"[{min(x):.2f}-{max(x):.2f}]"
                    if x
                    else "n/a"
                )
                row += f"{text:>26}"
            lines.append(row)


def _coverage_rows(
    results: list[dict[str, object]], methods: list[str], scen: list[str], lines: list[str]
) -> None:
    lines.append(
        "coverage of the 90 % interval (mean +- 1.645 std), roll+pitch pooled (target 0.88-0.92), "
        "over the predictions that carry a std (their share in brackets):"
    )
    for s in scen:
        for h in HORIZONS_S:
            row = f"{s:<13}{h:>6.2f}  "
            for m in methods:
                r = _find(results, m, s, h)
                cov = r.get("coverage_90") if r is not None else None
                share = r.get("std_fraction") if r is not None else None
                text = "-" if cov is None else format(float(str(cov)), ".3f")
                if cov is not None and share is not None:
                    text += f" ({float(str(share)):.0%})"
                row += f"{text:>26}"
            lines.append(row)


def _table(out: dict[str, object]) -> str:
    results = out["results"]
    compute = out["compute"]
    confidence = out["confidence"]
    if not (isinstance(results, list) and isinstance(compute, list) and isinstance(confidence, list)):
        raise TypeError("malformed benchmark result")
    methods = list(dict.fromkeys(r["method"] for r in results))
    scen = list(dict.fromkeys(r["scenario"] for r in results))
    lines = [f"zerotilt bench predict - machine: {out['machine']}; default method {out['default_method']}"]
    lines.append("RMS / p95 prediction error, roll+pitch pooled [rad] (heave RMS [m]), after warm-up")
    head = f"{'scenario':<13}{'h [s]':>6}  " + "".join(f"{m:>26}" for m in methods)
    lines.append(head)
    for s in scen:
        for h in HORIZONS_S:
            row = f"{s:<13}{h:>6.2f}  "
            for m in methods:
                r = _find(results, m, s, h)
                if r is None:
                    row += f"{'n/a':>26}"
                    continue
                hv = r["heave_rms_m"]
                heave = f"{float(str(hv)):>5.3f}" if hv is not None else "  -  "
                row += f"{float(str(r['rms_rad'])):>9.4f} /{float(str(r['p95_rad'])):>7.4f} ({heave})"
            lines.append(row)
    lines.append("")
    lines.append("ratio RMS vs paper-fft-kf (lower is better):")
    _ratio_rows(results, methods, scen, "paper-fft-kf", lines)
    if "limit" in methods:
        lines.append("")
        lines.append("ratio RMS vs the limit (the best linear predictor given the true process; >= 1):")
        _ratio_rows(results, methods, scen, "limit", lines)
        lines.append("")
        _seed_ratio_rows(results, methods, scen, "limit", lines)
    lines.append("")
    _coverage_rows(results, methods, scen, lines)
    lines.append("")
    lines.append("time to confident, median over seeds [s] (fraction of seeds confident within the run)")
    for s in scen:
        row = f"{s:<19}"
        for m in methods:
            c = next((x for x in confidence if x["method"] == m and x["scenario"] == s), None)
            if c is None:
                continue
            ttc = c["time_to_confident_s"]
            ttc_text = "never" if ttc is None else f"{ttc:.1f}"
            row += f"{ttc_text:>18} ({c['confident_fraction']:.2f})  "
        lines.append(row)
    lines.append("")
    lines.append(
        f"{'method':<14}{'update p50 ms':>15}{'update p99 ms':>15}{'ident p50 ms':>14}{'ident p99 ms':>14}"
        f"{'update cpu p99':>16}{'ident cpu p99':>15}"
    )
    for c in compute:
        lines.append(
            f"{c['method']:<14}{c['update_p50_ms']:>15.3f}{c['update_p99_ms']:>15.3f}"
            f"{c['identify_p50_ms']:>14.2f}{c['identify_p99_ms']:>14.2f}"
            f"{c['update_cpu_p99_ms']:>16.3f}{c['identify_cpu_p99_ms']:>15.2f}"
        )
    return "\n".join(lines)


def parse_variant(text: str) -> tuple[str, str, WavesConfig]:
    """``LABEL=METHOD[:key=value,...]`` as ``(label, method, waves config)``: each key a ``[waves]``
    key or ``table.key`` of a method's table (``ar-kf.order=32``), each value a TOML scalar; the
    config is checked as a file's would be. ValueError naming what is wrong (the schema's
    message for a key or value it refuses)."""
    label, sep, rest = text.partition("=")
    method, _, spec = rest.partition(":")
    if not sep or not label or method not in estimator_names():
        raise ValueError(
            f"variant {text!r}: expected LABEL=METHOD[:key=value,...], METHOD one of "
            f"{', '.join(estimator_names())}"
        )
    section: dict[str, Any] = {}
    for item in (x for x in spec.split(",") if x):
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ValueError(f"variant {text!r}: {item!r} is not key=value")
        try:
            parsed = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            parsed = value
        table, dot, sub = key.partition(".")
        if dot:
            section.setdefault(table, {})[sub] = parsed
        else:
            section[key] = parsed
    try:
        cfg = config_from_mapping({"waves": section}, source=f"--variant {text}").waves
    except ConfigError as err:
        raise ValueError(f"variant {text!r}: {err}") from err
    return label, method, cfg


def _main(args: argparse.Namespace) -> int:
    out = run(
        harsh_seeds=args.harsh_seeds,
        other_seeds=args.seeds,
        duration_s=args.duration,
        warmup_s=args.warmup,
        eval_every_s=args.eval_every,
        seed_start=args.seed_start,
        only=tuple(x for x in args.scenarios.split(",") if x) if args.scenarios else (),
        limit_every_s=args.limit_every,
        estimators=tuple(x for x in args.methods.split(",") if x),
        variants=tuple(parse_variant(v) for v in args.variant),
        limit_window_s=args.limit_window,
        limit_roll_pitch=args.limit_roll_pitch,
    )
    print(_table(out))
    if args.json is not None:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add `predict` to `zerotilt bench`."""
    p = subparsers.add_parser("predict", help="deck-motion prediction: error, confidence time, compute")
    p.add_argument("--json", metavar="FILE", default=None, help="also write the figures as JSON")
    p.add_argument("--harsh-seeds", type=int, default=20, help="harsh-sea seeds (>= 20 for the targets)")
    p.add_argument(
        "--seeds", type=int, default=3, help="seeds of paper-gazebo and irregular (harsh-imu: half)"
    )
    p.add_argument("--duration", type=float, default=120.0, help="observation per seed [s]")
    p.add_argument("--warmup", type=float, default=60.0, help="observation before errors count [s]")
    p.add_argument("--eval-every", type=float, default=0.5, help="time between evaluated predictions [s]")
    p.add_argument("--seed-start", type=int, default=0, help="first seed (>= 10000 for reported figures)")
    p.add_argument(
        "--scenarios",
        default="",
        help="comma-separated subset (paper-gazebo, harsh, irregular, rough, swell, harsh-imu, trace:FILE)",
    )
    p.add_argument("--limit-every", type=float, default=1.0, help="time between the limit's predictions [s]")
    p.add_argument(
        "--limit-window",
        type=float,
        default=30.0,
        help="the limit's memory [s] (a longer one shows how close 30 s is to the infinite-memory limit)",
    )
    p.add_argument(
        "--limit-roll-pitch",
        action="store_true",
        help="also the row limit-rp: the limit of a predictor that reads roll and pitch but not heave",
    )
    p.add_argument(
        "--methods",
        default="",
        help=f"comma-separated estimators (default: all registered: {', '.join(estimator_names())})",
    )
    p.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="LABEL=METHOD[:key=value,...]",
        help="also measure METHOD with these [waves] overrides as row LABEL (repeatable), e.g. "
        "lsq-kf-old=lsq-kf:ar-kf.order=32,ar-kf.forward_backward=false",
    )
    p.set_defaults(func=_main)
