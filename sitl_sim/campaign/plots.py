"""tilt_hist.png (touchdown-tilt histogram per method, after the paper's Fig. 5) and time_to_land.png
(cumulative share of landings touched down against time from the landing gate). matplotlib, Agg."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sitl_sim.campaign.grid import FIDELITIES, METHODS, scenario_rank
from sitl_sim.campaign.records import LandingRecord
from sitl_sim.campaign.summary import FAILURE_TILT_DEG, TIME_TARGETS_S

__all__ = ["plot_tilt_histograms", "plot_time_to_land"]

_BIN_DEG = 2.5


def _figure(n_panels: int, *, width_in: float = 4.0, height_in: float = 3.0) -> tuple[Any, list[Any]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1, n_panels, figsize=(width_in * n_panels, height_in), squeeze=False, sharey=True
    )
    return fig, list(axes[0])


def _group_label(scenario: str, wind_m_s: float, fidelity: str) -> str:
    return f"{scenario}, {wind_m_s:g} m/s, {fidelity}"


def _groups(records: Sequence[LandingRecord]) -> dict[str, dict[tuple[str, float, str], list[LandingRecord]]]:
    """method -> (scenario, wind, fidelity) -> records, in grid order."""
    out: dict[str, dict[tuple[str, float, str], list[LandingRecord]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        if not r.is_error:
            out[r.key.method][(r.key.scenario, r.key.wind_m_s, r.key.fidelity)].append(r)
    return {
        m: dict(
            sorted(
                out[m].items(),
                key=lambda kv: (scenario_rank(kv[0][0]), kv[0][1], FIDELITIES.index(kv[0][2])),
            )
        )
        for m in METHODS
        if m in out
    }


def plot_tilt_histograms(records: Sequence[LandingRecord], path: Path) -> None:
    """One panel per method: share of landings per 2.5° touchdown-tilt bin (pad touchdowns), one
    step line per scenario/wind/fidelity; the 20° failure line dashed."""
    groups = _groups(records)
    fig, axes = _figure(max(1, len(groups)))
    tilts_all = [r.tilt_deg for r in records if r.on_pad and r.tilt_deg is not None]
    top_deg = max(30.0, _BIN_DEG * np.ceil(max(tilts_all, default=0.0) / _BIN_DEG))
    edges = np.arange(0.0, top_deg + _BIN_DEG, _BIN_DEG)
    for ax, (method, by_group) in zip(axes, groups.items(), strict=False):
        for (scenario, wind, fidelity), rs in by_group.items():
            tilts = np.array([r.tilt_deg for r in rs if r.on_pad and r.tilt_deg is not None])
            counts, _ = np.histogram(tilts, bins=edges)
            share = counts / max(1, len(rs))  # of all landings flown: misses and give-ups are the gap to 1
            ax.stairs(share, edges, label=f"{_group_label(scenario, wind, fidelity)} (n={len(rs)})")
        ax.axvline(FAILURE_TILT_DEG, color="k", linestyle="--", linewidth=0.8)
        ax.set_title(method)
        ax.set_xlabel("deck tilt at touchdown (°)")
        ax.legend(fontsize=6)
    axes[0].set_ylabel("share of landings")
    _save(fig, path)


def plot_time_to_land(records: Sequence[LandingRecord], path: Path) -> None:
    """One panel per method: cumulative share of landings touched down on the pad against time from
    the landing gate, one line per scenario/wind/fidelity; the 30 s and 50 s targets dotted."""
    groups = _groups(records)
    fig, axes = _figure(max(1, len(groups)))
    for ax, (method, by_group) in zip(axes, groups.items(), strict=False):
        for (scenario, wind, fidelity), rs in by_group.items():
            times = np.sort(
                [r.gate_to_touchdown_s for r in rs if r.on_pad and r.gate_to_touchdown_s is not None]
            )
            share = np.arange(1, len(times) + 1) / max(1, len(rs))
            ax.step(
                np.concatenate(([min(0.0, float(times[0])) if len(times) else 0.0], times)),
                np.concatenate(([0.0], share)),
                where="post",
                label=f"{_group_label(scenario, wind, fidelity)} (n={len(rs)})",
            )
        for t_s in TIME_TARGETS_S:
            ax.axvline(t_s, color="k", linestyle=":", linewidth=0.8)
        ax.set_ylim(0.0, 1.0)
        ax.set_title(method)
        ax.set_xlabel("time from landing gate to touchdown (s)")
        ax.legend(fontsize=6)
    axes[0].set_ylabel("share of landings touched down")
    _save(fig, path)


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
