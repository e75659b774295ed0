"""summary.json and summary.md, computed from the records of results.jsonl alone.

Definitions (per cell = scenario x wind x method x fidelity; ``n`` = landings flown, errors excluded):

* touchdown tilt: the deck tilt at touchdown of a landing that touched the pad (landed, tipped, slid);
* ``within_deg[X]``: share of the ``n`` landings that touched the pad with a tilt <= X deg. Landings
  off the pad, given up (aborted) or timed out count against every share;
* ``failures``: landings with a touchdown tilt > 20 deg or off the pad (outcome ``missed``), the
  paper's "successful below 20 deg" criterion plus the pad. Landings that never touched down
  (``timeout``, ``aborted``) are not failures but are in no ``within_deg`` share either; summary.md
  shows them as "no touchdown";
* ``unsafe``: pad touchdowns the contact model (:mod:`sitl_sim.contact`) did not call safe: ``tipped``
  (deck tilt above ``sim.contact_max_tilt_rad``, 20 deg by default, or a relative normal speed above
  ``sim.contact_max_impact_m_s``, 1.5 m/s) or ``slid``, whatever their tilt: a hard touchdown at
  5 deg is no paper failure but the vehicle tips over. ``bounced`` landings (a gentle first
  touchdown the drone flew on from; :func:`sitl_sim.contact.landing_outcome`) are unsafe too, and
  in no ``within_deg`` share: they never landed. ``failures`` stays the paper's criterion;
* ``p95_rel_vz_m_s``: 95th percentile of |relative vertical speed| at pad touchdowns;
* ``gate_to_touchdown_s``: median and p90 time from the landing gate (identification accurate
  enough, drone centred) to a pad touchdown; ``touched_down_within_s[T]``: share of ``n`` that
  touched the pad within T s of the gate;
* ``mpc_p99_ms``: median and worst over landings of each landing's p99 controller step time (wall
  clock of a loaded machine: indicative only; the budget is 50 ms);
* ``landings_per_minute[fidelity]``: campaign throughput, 60 x landings finished / wall time of the
  runs that flew them. A run's wall time is from its start (pool start-up included) until its last
  record came in (``run_wall_s``); a run that flew several fidelities is shared between them in
  proportion to the worker time each took. Errors count in the time, not in the landings. Records
  written before runs were timed (no ``run``) count their wall_time / workers instead (an estimate
  that leaves out start-up and idle workers).
* every share ``X`` comes with ``X_ci``: its 95 % Wilson interval [low, high] over the same ``n``
  (:func:`sitl_sim.campaign.stats.wilson_interval`; null when n is 0);
* ``paired``: for every two methods of a (scenario, wind, fidelity), on the seeds both flew, how many
  met each criterion of :data:`PAIRED_CRITERIA` for both, for one only, for neither, and the exact
  McNemar p-value (:mod:`sitl_sim.campaign.stats`).
Percentiles are numpy's linear interpolation; a statistic over no values is null.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from sitl_sim.campaign.grid import FIDELITIES, METHODS, scenario_rank
from sitl_sim.campaign.paper import paper_figures_for
from sitl_sim.campaign.records import LANDING_OUTCOMES, LandingRecord
from sitl_sim.campaign.stats import all_pairs, wilson_interval

__all__ = [
    "FAILURE_TILT_DEG",
    "PAIRED_CRITERIA",
    "TIME_TARGETS_S",
    "UNSAFE_OUTCOMES",
    "WITHIN_DEG",
    "render_markdown",
    "summarize",
]

WITHIN_DEG: tuple[int, ...] = (5, 10, 15, 20)
# on the pad beyond the contact limits, or touched and flew on
UNSAFE_OUTCOMES: frozenset[str] = frozenset({"tipped", "slid", "bounced"})
FAILURE_TILT_DEG = 20.0
TIME_TARGETS_S: tuple[int, ...] = (30, 50)

Cell = tuple[str, float, str, str]


def _within(limit_deg: float) -> Callable[[object], bool]:
    def met(r: object) -> bool:
        return (
            isinstance(r, LandingRecord) and r.on_pad and r.tilt_deg is not None and r.tilt_deg <= limit_deg
        )

    return met


def _in_time(limit_s: float) -> Callable[[object], bool]:
    def met(r: object) -> bool:
        return (
            isinstance(r, LandingRecord)
            and r.on_pad
            and r.gate_to_touchdown_s is not None
            and r.gate_to_touchdown_s <= limit_s
        )

    return met


PAIRED_CRITERIA: dict[str, Callable[[object], bool]] = {
    "within 10°": _within(10.0),
    "within 20°": _within(FAILURE_TILT_DEG),
    f"touched down within {TIME_TARGETS_S[0]} s of the gate": _in_time(float(TIME_TARGETS_S[0])),
}


def _percentile(values: Sequence[float], q: float) -> float | None:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if values else None


def _cell_order(cell: Cell) -> tuple[int, float, int, int]:
    scenario, wind, method, fidelity = cell
    return (scenario_rank(scenario), wind, FIDELITIES.index(fidelity), METHODS.index(method))


def summarize_cell(cell: Cell, records: Sequence[LandingRecord]) -> dict[str, object]:
    """The statistics of one cell (see the module docstring for the definitions)."""
    scenario, wind, method, fidelity = cell
    flown = [r for r in records if not r.is_error]
    n = len(flown)
    on_pad = [r for r in flown if r.on_pad]
    tilts = [r.tilt_deg for r in on_pad if r.tilt_deg is not None]
    rel_vz = [abs(r.rel_vz_m_s) for r in on_pad if r.rel_vz_m_s is not None]
    gate = [r.gate_to_touchdown_s for r in on_pad if r.gate_to_touchdown_s is not None]
    mpc_p99 = [r.mpc_p99_ms for r in flown if r.mpc_p99_ms is not None]
    failures = sum(
        1
        for r in flown
        if r.outcome == "missed" or (r.on_pad and r.tilt_deg is not None and r.tilt_deg > FAILURE_TILT_DEG)
    )
    unsafe = sum(1 for r in flown if r.outcome in UNSAFE_OUTCOMES)
    outcomes = Counter(r.outcome for r in records)

    def share(count: int) -> float | None:
        return count / n if n else None

    within_counts = {str(x): sum(1 for t in tilts if t <= x) for x in WITHIN_DEG}
    time_counts = {str(t): sum(1 for g in gate if g <= t) for t in TIME_TARGETS_S}
    return {
        "scenario": scenario,
        "wind_m_s": wind,
        "method": method,
        "fidelity": fidelity,
        "n": n,
        "errors": outcomes.get("error", 0),
        "outcomes": {o: outcomes.get(o, 0) for o in LANDING_OUTCOMES},
        "within_deg": {k: share(c) for k, c in within_counts.items()},
        "within_deg_ci": {k: wilson_interval(c, n) for k, c in within_counts.items()},
        "median_tilt_deg": _percentile(tilts, 50.0),
        "p80_tilt_deg": _percentile(tilts, 80.0),
        "failures": failures,
        "failure_share": share(failures),
        "failure_share_ci": wilson_interval(failures, n),
        "unsafe": unsafe,
        "unsafe_share": share(unsafe),
        "unsafe_share_ci": wilson_interval(unsafe, n),
        "p95_rel_vz_m_s": _percentile(rel_vz, 95.0),
        "gate_to_touchdown_s": {"median": _percentile(gate, 50.0), "p90": _percentile(gate, 90.0)},
        "touched_down_within_s": {k: share(c) for k, c in time_counts.items()},
        "touched_down_within_s_ci": {k: wilson_interval(c, n) for k, c in time_counts.items()},
        "aborts_per_landing": (sum(r.aborts for r in flown) / n) if n else None,
        "wave_offs_per_landing": (sum(r.wave_offs for r in flown) / n) if n else None,
        "mean_sim_time_s": (sum(r.sim_time_s for r in flown) / n) if n else None,
        "mpc_p99_ms": {"median": _percentile(mpc_p99, 50.0), "max": max(mpc_p99, default=None)},
    }


def landings_per_minute(records: Iterable[LandingRecord]) -> dict[str, float]:
    """Throughput per fidelity: 60 x landings finished / the wall time spent on them (see the module
    docstring: runs' wall time shared by worker time; untimed records by wall_time / workers)."""
    spent_s: dict[str, float] = defaultdict(float)
    count: Counter[str] = Counter()
    runs: dict[str, list[LandingRecord]] = defaultdict(list)
    for r in records:
        count[r.key.fidelity] += 0 if r.is_error else 1
        if r.run is not None and r.run_wall_s is not None:
            runs[r.run].append(r)
        else:
            spent_s[r.key.fidelity] += r.wall_time_s / r.workers
    for run in runs.values():
        span_s = max(r.run_wall_s or 0.0 for r in run)
        worker_s: dict[str, float] = defaultdict(float)
        for r in run:
            worker_s[r.key.fidelity] += r.wall_time_s
        total_s = sum(worker_s.values())
        for fidelity, busy_s in worker_s.items():
            spent_s[fidelity] += span_s * (busy_s / total_s if total_s > 0 else 1.0 / len(worker_s))
    return {
        fidelity: 60.0 * count[fidelity] / spent_s[fidelity]
        for fidelity in FIDELITIES
        if count[fidelity] and spent_s[fidelity] > 0
    }


def paired_comparisons(records: Iterable[LandingRecord]) -> list[dict[str, object]]:
    """``summary.json``'s ``paired``: every two methods of each (scenario, wind, fidelity) on the seeds
    both flew (worker errors left out), per criterion of :data:`PAIRED_CRITERIA`."""
    groups: dict[tuple[str, float, str], dict[str, dict[int, object]]] = defaultdict(
        lambda: defaultdict(dict)
    )
    for r in records:
        if not r.is_error:
            groups[(r.key.scenario, r.key.wind_m_s, r.key.fidelity)][r.key.method][r.key.seed] = r
    out: list[dict[str, object]] = []
    order = sorted(groups, key=lambda g: (scenario_rank(g[0]), g[1], FIDELITIES.index(g[2])))
    for scenario, wind, fidelity in order:
        by_method = groups[(scenario, wind, fidelity)]
        methods = sorted(by_method, key=METHODS.index)
        for comparison in all_pairs(methods, PAIRED_CRITERIA, by_method):
            out.append({"scenario": scenario, "wind_m_s": wind, "fidelity": fidelity, **comparison.to_json()})
    return out


def summarize(records: Iterable[LandingRecord]) -> dict[str, object]:
    """summary.json's content: ``{"cells": [...], "paired": [...], "landings_per_minute": {...},
    "landings", "errors"}``.

    ``records`` are the latest record of each landing (:func:`latest_by_key`).
    """
    records = list(records)
    by_cell: dict[Cell, list[LandingRecord]] = defaultdict(list)
    for r in records:
        by_cell[r.key.cell].append(r)
    cells = [summarize_cell(cell, by_cell[cell]) for cell in sorted(by_cell, key=_cell_order)]
    return {
        "cells": cells,
        "paired": paired_comparisons(records),
        "landings_per_minute": landings_per_minute(records),
        "landings": sum(1 for r in records if not r.is_error),
        "errors": sum(1 for r in records if r.is_error),
    }


# --- summary.md ---------------------------------------------------------------------------------


def _float(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"expected a number in the summary, got {value!r}")
    return float(value)


def _pct(value: object) -> str:
    return "-" if value is None else f"{100.0 * _float(value):.0f} %"


def _pct_ci(value: object, ci: object) -> str:
    """A share with its interval: ``99 % [95-100]``."""
    if value is None:
        return "-"
    if not isinstance(ci, list | tuple) or len(ci) != 2:
        return _pct(value)
    return f"{_pct(value)} [{100.0 * _float(ci[0]):.0f}-{100.0 * _float(ci[1]):.0f}]"


def _p_value(p: object) -> str:
    return f"{_float(p):.2g}"


def _num(value: object, unit: str, digits: int = 1) -> str:
    return "-" if value is None else f"{_float(value):.{digits}f} {unit}".rstrip()


def _as_dict(value: object) -> dict[str, object]:
    if not isinstance(value, dict):
        raise TypeError(f"expected a mapping in the summary, got {value!r}")
    return value


def _no_touchdown(cell: dict[str, object]) -> int:
    """Landings that never touched down: timed out or given up."""
    outcomes = _as_dict(cell["outcomes"])
    return int(_float(outcomes["timeout"])) + int(_float(outcomes["aborted"]))


def _unsafe(cell: dict[str, object]) -> int:
    """Unsafe pad touchdowns (tipped, slid or bounced); summaries written before the column count
    them from the outcomes."""
    if "unsafe" in cell:
        return int(_float(cell["unsafe"]))
    outcomes = _as_dict(cell["outcomes"])
    return sum(int(_float(outcomes.get(o, 0))) for o in UNSAFE_OUTCOMES)


def _cell_rows(cell: dict[str, object]) -> list[tuple[str, str]]:
    within = _as_dict(cell["within_deg"])
    gate = _as_dict(cell["gate_to_touchdown_s"])
    in_time = _as_dict(cell["touched_down_within_s"])
    outcomes = _as_dict(cell["outcomes"])
    mpc = _as_dict(cell["mpc_p99_ms"])
    within_ci = _as_dict(cell.get("within_deg_ci", {}))
    in_time_ci = _as_dict(cell.get("touched_down_within_s_ci", {}))
    rows = [(f"within {x}°", _pct_ci(within[str(x)], within_ci.get(str(x)))) for x in WITHIN_DEG]
    rows += [
        ("median tilt", _num(cell["median_tilt_deg"], "°")),
        ("p80 tilt", _num(cell["p80_tilt_deg"], "°")),
        ("failures", f"{cell['failures']} ({_pct_ci(cell['failure_share'], cell.get('failure_share_ci'))})"),
        (
            "unsafe touchdowns (tipped, slid or bounced)",
            f"{_unsafe(cell)} ({_pct_ci(cell.get('unsafe_share'), cell.get('unsafe_share_ci'))})",
        ),
        ("no touchdown (timeout or given up)", str(_no_touchdown(cell))),
        ("p95 relative vertical speed", _num(cell["p95_rel_vz_m_s"], "m/s", 2)),
        ("gate to touchdown, median", _num(gate["median"], "s")),
        ("gate to touchdown, p90", _num(gate["p90"], "s")),
    ]
    rows += [
        (f"touched down within {t} s of the gate", _pct_ci(in_time[str(t)], in_time_ci.get(str(t))))
        for t in TIME_TARGETS_S
    ]
    rows += [
        ("aborts per landing", _num(cell["aborts_per_landing"], "", 2)),
        ("descent-gate wave-offs per landing", _num(cell.get("wave_offs_per_landing"), "", 2)),
        (
            "controller step p99, median / worst landing",
            f"{_num(mpc['median'], 'ms')} / {_num(mpc['max'], 'ms')}",
        ),
        ("outcomes", ", ".join(f"{o} {c}" for o, c in outcomes.items() if c) or "-"),
    ]
    return rows


def _paired_lines(paired: object) -> list[str]:
    """The paired-comparison table of summary.md (nothing when no cell has two methods)."""
    if not isinstance(paired, list) or not paired:
        return []
    lines = [
        "## Paired comparisons (same seeds)",
        "",
        (
            "Exact McNemar test on the seeds both methods flew: only the seeds where exactly one of the "
            "two met the criterion count."
        ),
        "",
        "| scenario | wind | fidelity | A | B | criterion | pairs | both | A only | B only | neither | p |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for raw in paired:
        c = _as_dict(raw)
        lines.append(
            f"| {c['scenario']} | {_float(c['wind_m_s']):g} m/s | {c['fidelity']} | {c['a']} | {c['b']} "
            f"| {c['criterion']} | {c['pairs']} | {c['both']} | {c['a_only']} | {c['b_only']} "
            f"| {c['neither']} | {_p_value(c['p_value'])} |"
        )
    lines.append("")
    return lines


def render_markdown(summary: dict[str, object], *, title: str = "Campaign summary") -> str:
    """summary.md: an overview table, then one table per cell with the paper's figures beside ours."""
    cells = [_as_dict(c) for c in summary["cells"]] if isinstance(summary["cells"], list) else []
    rates = _as_dict(summary["landings_per_minute"])
    lines = [f"# {title}", ""]
    lines.append(
        f"{summary['landings']} landings flown, {summary['errors']} worker errors. Landing i of every "
        "cell has the same seed (same seas, wind and noise), so methods are compared pairwise. "
        "Shares show their 95 % Wilson interval in brackets."
    )
    lines.append("")
    if rates:
        lines.append(
            "Throughput: " + ", ".join(f"{f} {_float(v):.1f} landings/min" for f, v in rates.items())
        )
        lines.append("")
    lines += [
        (
            "| scenario | wind | fidelity | method | n | ≤ 5° | ≤ 10° | ≤ 15° | ≤ 20° | median tilt "
            "| failures | unsafe | no touchdown | p95 rel. v_z | gate→touchdown median / p90 "
            "| aborts/landing | wave-offs/landing |"
        ),
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        within = _as_dict(c["within_deg"])
        within_ci = _as_dict(c.get("within_deg_ci", {}))
        gate = _as_dict(c["gate_to_touchdown_s"])
        lines.append(
            f"| {c['scenario']} | {_float(c['wind_m_s']):g} m/s | {c['fidelity']} | {c['method']} "
            f"| {c['n']} | "
            + " | ".join(_pct_ci(within[str(x)], within_ci.get(str(x))) for x in WITHIN_DEG)
            + f" | {_num(c['median_tilt_deg'], '°')} | {c['failures']} | {_unsafe(c)} | {_no_touchdown(c)} "
            f"| {_num(c['p95_rel_vz_m_s'], 'm/s', 2)} "
            f"| {_num(gate['median'], 's')} / {_num(gate['p90'], 's')} "
            f"| {_num(c['aborts_per_landing'], '', 2)} | {_num(c.get('wave_offs_per_landing'), '', 2)} |"
        )
    lines.append("")
    lines += _paired_lines(summary.get("paired"))
    for c in cells:
        method, fidelity = str(c["method"]), str(c["fidelity"])
        paper = paper_figures_for(method, fidelity)
        setting = "numerical, true future" if fidelity == "numeric" else "Gazebo, vision"
        heading = f"{c['scenario']}, {_float(c['wind_m_s']):g} m/s wind, {fidelity}, {method} (n = {c['n']})"
        lines += [
            f"## {heading}",
            "",
            f"| metric | zerotilt | paper ({setting}) |",
            "|---|---|---|",
        ]
        lines += [f"| {name} | {ours} | {paper.get(name, '')} |" for name, ours in _cell_rows(c)]
        lines.append("")
    lines.append(
        "Definitions: `sitl_sim/campaign/summary.py`. Paper figures: seed paper, section IV-B and Fig. 5 "
        "(it states no landing count)."
    )
    return "\n".join(lines) + "\n"
