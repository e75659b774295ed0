"""The paper's published landing figures (seed paper, section IV-B and Fig. 5), for the summary.

"numeric" is the paper's numerical comparison (true future known, MPC-NE vs SHMPC); "vision" is its
realistic Gazebo simulation (camera and AprilTag in the loop, MPC-NE vs a standard MPC that lands after
a uniform 0-100 s delay). Our ``fast`` and ``render`` fidelities are compared with the Gazebo figures.
The paper states no landing count; its failure count for MPC-NE is an absolute number.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PAPER_FIGURES", "PaperFigure", "paper_figures_for"]


@dataclass(frozen=True, kw_only=True)
class PaperFigure:
    """One published figure: which of our summary metrics it sits beside, and its text."""

    method: str
    setting: str  # "numeric" | "vision"
    metric: str  # a row name of summary.md ("within 10 deg", "failures", ...)
    value: float | None  # a share in [0, 1] or a count; None when only text
    text: str


PAPER_FIGURES: tuple[PaperFigure, ...] = (
    PaperFigure(method="mpc-ne", setting="numeric", metric="within 10°", value=0.94, text="≈94 %"),
    PaperFigure(method="shrinking-horizon", setting="numeric", metric="within 10°", value=0.71, text="≈71 %"),
    PaperFigure(method="mpc-ne", setting="vision", metric="within 15°", value=0.72, text="72 %"),
    PaperFigure(method="mpc-ne", setting="vision", metric="failures", value=3, text="3 (of an unstated N)"),
    PaperFigure(
        method="mpc-ne",
        setting="vision",
        metric="touched down within 50 s of the gate",
        value=0.70,
        text="70 % (within 50 s of the FFT accuracy threshold)",
    ),
    PaperFigure(method="standard", setting="vision", metric="within 15°", value=0.23, text="23 %"),
    PaperFigure(method="standard", setting="vision", metric="failures", value=0.5, text="≈50 %"),
    PaperFigure(
        method="mpc-ne",
        setting="vision",
        metric="p80 tilt",
        value=None,
        text="9° lower than the standard MPC's",
    ),
)


def paper_figures_for(method: str, fidelity: str) -> dict[str, str]:
    """The paper's figures comparable with a cell, keyed by summary.md row name."""
    setting = "numeric" if fidelity == "numeric" else "vision"
    return {f.metric: f.text for f in PAPER_FIGURES if f.method == method and f.setting == setting}
