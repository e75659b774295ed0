"""The replay's figures as a reader needs them: a legend entry for every line, units on every axis,
phase names that do not overlap."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Annotation

from companion.core.records import UavState, VelocitySetpoint
from companion.core.touchdown import Touchdown, TouchdownSource
from companion.io.flight_log import MissionTransition, MpcSolution
from companion.replay.analysis import ObservedSeries
from companion.replay.plots import plot_altitude_tilt

# a real landing's ending: touchdown, disarm and done within a second, as in `zerotilt sim`
STATES = [
    (3.8, "search"), (3.85, "align"), (9.9, "gather"), (38.3, "land"),
    (42.8, "touchdown"), (43.2, "disarm"), (43.9, "done"),
]  # fmt: skip


@pytest.fixture
def saved(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    figures: list[Figure] = []

    def keep(self: Figure, *args: object, **kwargs: object) -> None:
        figures.append(self)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def uav(t_s: float) -> UavState:
    return UavState(
        t_s=t_s, pos_ned_m=(0.0, 0.0, -3.0), vel_ned_m_s=(0.0,) * 3, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0
    )


def mpc(t_s: float) -> MpcSolution:
    return MpcSolution(
        t_s=t_s,
        solve_time_s=0.01,
        cost=1.0,
        iterations=3,
        status="ok",
        j2_enabled=t_s > 38.3,
        vel_cmd_ned_m_s=(0.0, 0.0, 0.1),
        yaw_rate_cmd_rad_s=0.0,
    )


def draw_altitude_tilt(tmp_path: Path) -> None:
    t = np.arange(0.0, 46.0, 0.05)
    observed = ObservedSeries(
        t_s=t, roll_rad=0.2 * np.sin(t), pitch_rad=0.1 * np.cos(t), z_ned_m=0.1 * np.sin(t)
    )
    few = [float(x) for x in t[::10]]
    setpoints = [VelocitySetpoint(t_s=x, vel_ned_m_s=(0.0, 0.0, 0.1), yaw_rate_rad_s=0.0) for x in few]
    transitions = [MissionTransition(t_s=w, from_state="x", to_state=s) for w, s in STATES]
    td = Touchdown(t_s=42.2, deck_tilt_rad=0.1, source=TouchdownSource.SIMULATOR, gate_t_s=38.3)
    plot_altitude_tilt(
        tmp_path / "a.png",
        observed,
        [uav(x) for x in few],
        [mpc(x) for x in few],
        transitions,
        setpoints,
        t0_s=0.0,
        level_deg=5.0,
        title="t",
        touchdown=td,
    )


def test_every_line_has_a_legend_entry_and_every_axis_a_unit(tmp_path: Path, saved: list[Figure]) -> None:
    draw_altitude_tilt(tmp_path)
    (fig,) = saved
    for ax in fig.axes:
        legend = ax.get_legend()
        assert legend is not None
        shown = {t.get_text() for t in legend.get_texts()}
        named = {(ln.get_color(), ln.get_linestyle()) for ln in ax.get_lines() if ln.get_label() in shown}
        for line in ax.get_lines():  # each line, or one drawn the same way, named in the legend
            assert (line.get_color(), line.get_linestyle()) in named, (ax.get_ylabel(), line.get_label())
        ylabel = ax.get_ylabel()
        assert ylabel.endswith(")"), ylabel
        assert "(" in ylabel, ylabel
    assert fig.axes[-1].get_xlabel() == "time since the run's start (s)"
    labels = {t.get_text() for t in fig.axes[0].get_legend().get_texts()}
    assert "touchdown (simulator truth)" in labels
    assert "landing gate" in labels


def test_phase_names_do_not_overlap(tmp_path: Path, saved: list[Figure]) -> None:
    draw_altitude_tilt(tmp_path)
    (fig,) = saved
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    names = [c for c in fig.axes[0].get_children() if isinstance(c, Annotation)]
    assert sorted(n.get_text() for n in names) == sorted(s for _, s in STATES)
    boxes = [n.get_window_extent(renderer) for n in names]
    overlapping = [
        (a.get_text(), b.get_text())
        for (a, ba), (b, bb) in itertools.combinations(zip(names, boxes, strict=True), 2)
        if ba.overlaps(bb)
    ]
    assert overlapping == []
    title = fig.axes[0].title.get_window_extent(renderer)
    assert all(not box.overlaps(title) for box in boxes)
