"""The replay's figures, drawn with matplotlib's Agg backend (no display needed). Angles in degrees."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from companion.core.mission.records import MissionState, Transition
from companion.core.records import UavState, VelocitySetpoint
from companion.core.touchdown import Touchdown, landing_gate_s
from companion.io.flight_log import MissionTransition, MpcSolution
from companion.replay.analysis import HorizonScores, ObservedSeries, tilt_rad
from companion.replay.decisions import ReplayedTick, setpoint_difference

__all__ = ["plot_altitude_tilt", "plot_decisions", "plot_error_by_horizon", "plot_predictions"]

_COLOURS = ("tab:orange", "tab:green", "tab:red", "tab:purple")
T_LABEL = "time since the run's start (s)"


def _figure(rows: int, height_in: float, *, legend_right: bool = False) -> tuple[Figure, list[Axes]]:
    """Rows of axes sharing one time axis; ``legend_right`` leaves room for legends beside them."""
    # A bare Figure draws with the Agg canvas: no pyplot, no global backend state, no display.
    fig = Figure(figsize=(13.0 if legend_right else 11.0, height_in))
    first = fig.add_subplot(rows, 1, 1)
    axes = [first] + [fig.add_subplot(rows, 1, i + 1, sharex=first) for i in range(1, rows)]
    # fixed margins instead of a layout engine: one draw per figure instead of two
    right = 0.79 if legend_right else 0.985
    fig.subplots_adjust(left=0.07, right=right, top=0.94, bottom=0.08 if rows > 1 else 0.11, hspace=0.22)
    return fig, axes


def _legend_beside(ax: Axes) -> None:
    """The axis's legend to its right, where it hides no data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)


def _gapped(
    t_s: npt.NDArray[np.float64], y: npt.NDArray[np.float64], max_gap_s: float = 0.5
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(t, y) with a NaN inserted in every gap longer than ``max_gap_s``, so dropouts show as gaps."""
    if t_s.size < 2:
        return t_s, y
    cut = np.flatnonzero(np.diff(t_s) > max_gap_s) + 1
    return (
        np.insert(t_s.astype(np.float64), cut, np.nan),
        np.insert(y.astype(np.float64), cut, np.nan),
    )


def plot_predictions(
    path: Path,
    observed: ObservedSeries,
    scores: Sequence[HorizonScores],
    title: str,
    *,
    t0_s: float,
    t_label: str = T_LABEL,
) -> Path:
    """Observed roll and pitch against the values predicted 0.25/0.5/1.0 s earlier (paper Fig. 4/6).

    Times are seconds since ``t0_s`` (``t_label`` names it on the axis)."""
    fig, (ax_r, ax_p) = _figure(2, 6.5, legend_right=True)
    for ax, obs, attr, name in (
        (ax_r, observed.roll_rad, "pred_roll_rad", "roll"),
        (ax_p, observed.pitch_rad, "pred_pitch_rad", "pitch"),
    ):
        ax.plot(*_gapped(observed.t_s - t0_s, np.degrees(obs)), color="black", lw=1.0, label="observed")
        for colour, sc in zip(_COLOURS, scores, strict=False):
            ax.plot(
                *_gapped(sc.t_target_s - t0_s, np.degrees(getattr(sc, attr))),
                color=colour,
                lw=0.8,
                alpha=0.8,
                label=f"predicted {sc.horizon_s:g} s ahead",
            )
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(alpha=0.3)
        _legend_beside(ax)
    ax_p.set_xlabel(t_label)
    ax_r.set_title(title)
    fig.savefig(path, dpi=110)
    return path


def _spans(t: npt.NDArray[np.float64], mask: npt.NDArray[np.bool_]) -> list[tuple[float, float]]:
    """[start, end] times of the runs where ``mask`` is True."""
    if not t.size:
        return []
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def _plot_setpoints(ax_v: Axes, setpoints: Sequence[VelocitySetpoint], t0_s: float) -> None:
    t_sp = np.array([sp.t_s for sp in setpoints]) - t0_s
    climb = np.array([-sp.vel_ned_m_s[2] for sp in setpoints])
    hold = np.array([sp.hold for sp in setpoints])
    ax_v.plot(*_gapped(t_sp, climb), color="tab:blue", lw=0.8, label="commanded climb rate")
    if hold.any():
        ax_v.plot(t_sp[hold], climb[hold], "x", color="tab:red", ms=3, label="hold setpoint")
    ax_v.set_ylabel("climb (m/s)")


def _mark_transitions(
    fig: Figure,
    axes: Sequence[Axes],
    transitions: Sequence[MissionTransition],
    t0_s: float,
    touchdown: Touchdown | None,
) -> int:
    """Every mission transition as a grey dotted line on every axis, named in rows above the first
    axis so that no two names overlap; the landing gate (first entry into LAND) dashed orange and the
    touchdown (:mod:`companion.core.touchdown`, its source in the legend) red. Returns the rows used."""
    pairs = [(tr.t_s, tr.to_state) for tr in transitions]
    gate = landing_gate_s(pairs)
    for k, (t, _) in enumerate(pairs):
        for ax in axes:
            ax.axvline(t - t0_s, color="0.6", ls=":", lw=0.8, label="mission transition" if k == 0 else None)
    marks: list[tuple[float | None, dict[str, Any], str]] = [
        (gate, {"color": "tab:orange", "ls": "--", "lw": 1.2}, "landing gate")
    ]
    if touchdown is not None:
        marks.append(
            (
                touchdown.t_s,
                {"color": "tab:red", "ls": "-", "lw": 1.2},
                f"touchdown ({touchdown.source.value})",
            )
        )
    for when, style, label in marks:
        if when is not None:
            for ax in axes:
                ax.axvline(when - t0_s, label=label, **style)
    return _label_rows(fig, axes[0], [(t - t0_s, state) for t, state in pairs])


_LABEL_FONT_PT = 7.0
_LABEL_ROW = 0.075  # axes fraction between label rows
_LABEL_ROWS_MAX = 4


def _label_rows(fig: Figure, ax: Axes, labels: Sequence[tuple[float, str]]) -> int:
    """Names at data times ``labels`` placed above ``ax`` left to right, each in the lowest row
    where it does not run into the name before it (estimated text widths); returns the rows used."""
    if not labels:
        return 0
    lo, hi = ax.get_xlim()
    width_pt = ax.get_position().width * fig.get_size_inches()[0] * 72.0
    char_frac = 0.6 * _LABEL_FONT_PT / width_pt  # a character's width in axes fraction
    row_end: list[float] = []
    for t, text in sorted(labels):
        x = (t - lo) / (hi - lo) if hi > lo else 0.0
        row = next((r for r, end in enumerate(row_end) if x > end), len(row_end))
        row = min(row, _LABEL_ROWS_MAX - 1)
        end = x + (len(text) + 1) * char_frac
        if row == len(row_end):
            row_end.append(end)
        else:
            row_end[row] = max(row_end[row], end)
        ax.annotate(
            text,
            (x, 1.0 + 0.01 + row * _LABEL_ROW),
            xycoords="axes fraction",
            fontsize=_LABEL_FONT_PT,
            va="bottom",
            ha="left",
            color="0.3",
            annotation_clip=False,
        )
    return len(row_end)


def plot_altitude_tilt(
    path: Path,
    observed: ObservedSeries,
    uav: Sequence[UavState],
    mpc: Sequence[MpcSolution],
    transitions: Sequence[MissionTransition],
    setpoints: Sequence[VelocitySetpoint] = (),
    *,
    t0_s: float,
    level_deg: float,
    title: str,
    touchdown: Touchdown | None = None,
    t_label: str = T_LABEL,
) -> Path:
    """Drone altitude and deck height (up, m), deck tilt (deg) and, when logged, the commanded climb
    rate (m/s, holds marked) against time since ``t0_s``, with every mission transition (landing
    gates dashed orange, touchdown red, others grey and named), J2-on spans and level windows
    (tilt < ``level_deg``) shaded."""
    fig, axes = _figure(3 if setpoints else 2, 8.5 if setpoints else 6.5, legend_right=True)
    ax_z, ax_t = axes[0], axes[1]
    if setpoints:
        _plot_setpoints(axes[2], setpoints, t0_s)
    if uav:
        t_u = np.array([s.t_s for s in uav]) - t0_s
        alt = np.array([-s.pos_ned_m[2] for s in uav])
        ax_z.plot(*_gapped(t_u, alt), color="tab:blue", lw=1.0, label="drone altitude")
    t_o = observed.t_s - t0_s
    ax_z.plot(*_gapped(t_o, -observed.z_ned_m), color="black", lw=1.0, label="deck height")
    ax_z.set_ylabel("up (m)")
    tilt_deg = np.degrees(tilt_rad(observed.roll_rad, observed.pitch_rad))
    ax_t.plot(*_gapped(t_o, tilt_deg), color="black", lw=1.0, label="deck tilt")
    ax_t.axhline(level_deg, color="tab:green", lw=0.8, ls=":", label=f"level: {level_deg:g} deg")
    for k, (a, b) in enumerate(_spans(t_o, tilt_deg < level_deg)):
        ax_t.axvspan(
            a, b, color="tab:green", alpha=0.15, lw=0, label=f"tilt < {level_deg:g} deg" if k == 0 else None
        )
    if mpc:
        t_m = np.array([m.t_s for m in mpc]) - t0_s
        j2 = np.array([m.j2_enabled for m in mpc])
        for k, (a, b) in enumerate(_spans(t_m, j2)):
            ax_z.axvspan(a, b, color="tab:orange", alpha=0.15, lw=0, label="J2 on" if k == 0 else None)
    rows = _mark_transitions(fig, axes, transitions, t0_s, touchdown)
    for ax in axes:
        ax.grid(alpha=0.3)
        _legend_beside(ax)
    ax_t.set_ylabel("deck tilt (deg)")
    axes[-1].set_xlabel(t_label)
    _title_above(fig, ax_z, title, rows)
    fig.savefig(path, dpi=110)
    return path


def _title_above(fig: Figure, ax: Axes, title: str, label_rows: int) -> None:
    """The title above the rows of transition names (room made at the figure's top)."""
    height_pt = ax.get_position().height * fig.get_size_inches()[1] * 72.0
    pad_pt = 4.0 + label_rows * _LABEL_ROW * height_pt
    ax.set_title(title, pad=pad_pt)
    top = 1.0 - (pad_pt + 22.0) / (fig.get_size_inches()[1] * 72.0)
    fig.subplots_adjust(top=min(0.94, top))


def plot_error_by_horizon(
    path: Path, curves: Sequence[tuple[str, Sequence[dict[str, float | int]]]], title: str
) -> Path:
    """RMS roll and pitch error (deg) against horizon (s), one line pair per named curve."""
    fig, (ax,) = _figure(1, 4.5)
    styles = (("tab:blue", 1.2), ("tab:red", 3.0), ("tab:green", 1.2))
    for (colour, width), (name, rows) in zip(styles, curves, strict=False):
        ok = [r for r in rows if int(r["n"]) > 0]
        h = [float(r["horizon_s"]) for r in ok]
        kw: dict[str, Any] = {
            "lw": width,
            "alpha": 0.6 if width > 2 else 1.0,
            "zorder": 1 if width > 2 else 2,
        }
        ax.plot(
            h, np.degrees([float(r["rms_roll_rad"]) for r in ok]), color=colour, label=f"{name} roll", **kw
        )
        ax.plot(
            h,
            np.degrees([float(r["rms_pitch_rad"]) for r in ok]),
            color=colour,
            ls="--",
            label=f"{name} pitch",
            **kw,
        )
    ax.set_xlabel("horizon (s)")
    ax.set_ylabel("RMS error (deg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.savefig(path, dpi=110)
    return path


def _setpoint_series(
    ticks: Sequence[ReplayedTick], recorded: bool, t0_s: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(t, velocity (n, 3) NED) of the recorded or replayed setpoints; NaN where none was streamed."""
    t = np.array([tk.t_s for tk in ticks], dtype=np.float64) - t0_s
    vel = np.full((len(ticks), 3), np.nan)
    for i, tk in enumerate(ticks):
        sp = tk.recorded.setpoint if recorded else tk.setpoint
        if sp is not None:
            vel[i] = sp.vel_ned_m_s
    return t, vel


def _state_steps(
    pairs: Sequence[tuple[float, str]], t_start_s: float, t_end_s: float, t0_s: float
) -> tuple[list[float], list[int]]:
    """Step series (t, state index) of a mission that starts in PREFLIGHT at ``t_start_s`` and
    moves at ``pairs`` (time, new state)."""
    order = [s.value for s in MissionState]
    t, y = [t_start_s - t0_s], [0]
    for when, to in pairs:
        t.append(when - t0_s)
        y.append(order.index(to) if to in order else len(order))
    t.append(t_end_s - t0_s)
    y.append(y[-1])
    return t, y


def plot_decisions(
    path: Path,
    ticks: Sequence[ReplayedTick],
    recorded_transitions: Sequence[MissionTransition],
    replayed_transitions: Sequence[Transition],
    *,
    t0_s: float,
    title: str,
    t_label: str = T_LABEL,
) -> Path:
    """Recorded (solid) against replayed (dashed) decisions over time since ``t0_s``: horizontal
    velocity setpoints north/east (m/s), the commanded climb rate (m/s, up positive), their
    largest absolute difference per tick (log scale; exact agreement drawn at the floor), and the
    mission state, with the first landing gate (orange) and touchdown (red) of each marked."""
    fig, (ax_h, ax_v, ax_d, ax_s) = _figure(4, 11.0, legend_right=True)
    t_rec, v_rec = _setpoint_series(ticks, True, t0_s)
    t_rep, v_rep = _setpoint_series(ticks, False, t0_s)
    for k, (name, colour) in enumerate((("north", "tab:blue"), ("east", "tab:green"))):
        ax_h.plot(t_rec, v_rec[:, k], color=colour, lw=1.0, label=f"recorded v_{name}")
        ax_h.plot(t_rep, v_rep[:, k], color=colour, lw=1.2, ls="--", alpha=0.8, label=f"replayed v_{name}")
    ax_v.plot(t_rec, -v_rec[:, 2], color="black", lw=1.0, label="recorded climb rate")
    ax_v.plot(t_rep, -v_rep[:, 2], color="tab:red", lw=1.2, ls="--", alpha=0.8, label="replayed climb rate")
    floor = 1e-13
    diff = np.array(
        [setpoint_difference(tk.recorded.setpoint, tk.setpoint) for tk in ticks], dtype=np.float64
    )
    shown = np.where(np.isfinite(diff), np.maximum(diff, floor), np.nan)
    ax_d.semilogy(t_rec, shown, color="tab:purple", lw=0.9, label="|recorded - replayed|\n(floor: identical)")
    ax_d.set_ylim(floor / 3.0, max(1.0, float(np.nanmax(shown)) * 3.0) if np.isfinite(shown).any() else 1.0)
    t_start, t_end = (ticks[0].t_s, ticks[-1].t_s) if ticks else (t0_s, t0_s)
    rec_pairs = [(tr.t_s, tr.to_state.lower()) for tr in recorded_transitions]
    rep_pairs = [(tr.t_s, tr.to_state.value) for tr in replayed_transitions]
    lines: list[tuple[list[tuple[float, str]], dict[str, Any], str]] = [
        (rec_pairs, {"color": "black", "lw": 1.0}, "recorded"),
        (rep_pairs, {"color": "tab:red", "lw": 1.2, "ls": "--"}, "replayed"),
    ]
    for pairs, style, name in lines:
        st, sy = _state_steps(pairs, t_start, t_end, t0_s)
        ax_s.step(st, sy, where="post", label=f"{name} mission state", **style)
        gate = landing_gate_s(pairs)
        touch = next((w for w, to in pairs if to == "touchdown"), None)
        for when, colour, what in (
            (gate, "tab:orange", "landing gate"),
            (touch, "tab:red", "touchdown state"),
        ):
            if when is not None:
                for ax in (ax_h, ax_v, ax_d, ax_s):
                    ax.axvline(
                        when - t0_s, color=colour, lw=0.8, ls=style.get("ls", "-"), label=f"{name} {what}"
                    )
    states = [s.value for s in MissionState]
    ax_s.set_yticks(range(len(states)), states, fontsize=7)
    ax_h.set_ylabel("velocity (m/s)")
    ax_v.set_ylabel("climb (m/s)")
    ax_d.set_ylabel("|difference| (m/s)")
    ax_s.set_ylabel("mission state")
    for ax in (ax_h, ax_v, ax_d, ax_s):
        ax.grid(alpha=0.3)
        _legend_beside(ax)
    ax_s.set_xlabel(t_label)
    ax_h.set_title(title)
    fig.savefig(path, dpi=110)
    return path
