"""Exit statuses of ``zerotilt run`` and ``zerotilt sim``: one table, for the help text, the docs
(``docs/exit-status.md``) and the code that picks the status.

Precedence, first that applies: config error; error (a task failed, the link could not open);
no camera (not one frame arrived); then the mission's outcome. ``sim`` judges a touchdown by the
simulator's truth (a landing the companion believes safe may have tipped).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from typing import Any

__all__ = ["EXIT_TABLE", "ExitStatus", "exit_table_markdown", "exit_table_text", "run_status", "sim_status"]


class ExitStatus(enum.IntEnum):
    LANDED = 0
    ERROR = 1
    CONFIG_ERROR = 2
    ABORTED = 3
    RELINQUISHED = 4
    FAILSAFE = 5
    NO_CAMERA = 6
    EMERGENCY_LANDED = 7
    STOPPED = 8
    UNSAFE_TOUCHDOWN = 9


EXIT_TABLE: Mapping[ExitStatus, str] = {
    ExitStatus.LANDED: "touched down on the pad and disarmed (sim: safe by the simulator's truth)",
    ExitStatus.ERROR: "a task failed, or the MAVLink link could not be opened",
    ExitStatus.CONFIG_ERROR: "the config file or an option is invalid (one line per problem)",
    ExitStatus.ABORTED: "retries exhausted or a timeout; the autopilot was asked to hold",
    ExitStatus.RELINQUISHED: "the pilot left OFFBOARD or the ground station released us",
    ExitStatus.FAILSAFE: "the autopilot link was lost; its own failsafe took over",
    ExitStatus.NO_CAMERA: "not one frame arrived from [link] frame_url",
    ExitStatus.EMERGENCY_LANDED: "low battery: the autopilot landed where it was",
    ExitStatus.STOPPED: "stopped before the mission ended (signal, --max-time; sim: no touchdown in time)",
    ExitStatus.UNSAFE_TOUCHDOWN: "sim only: tipped, slid, bounced off the pad or touched down off it",
}

_BY_OUTCOME = {
    "landed": ExitStatus.LANDED,
    "emergency_landed": ExitStatus.EMERGENCY_LANDED,
    "aborted": ExitStatus.ABORTED,
    "relinquished": ExitStatus.RELINQUISHED,
    "failsafe": ExitStatus.FAILSAFE,
}


def exit_table_text() -> str:
    """The table as plain text (``zerotilt run --help``)."""
    return "exit status:\n" + "\n".join(
        f"  {int(s):>2}  {s.name.lower():<17} {text}" for s, text in EXIT_TABLE.items()
    )


def exit_table_markdown() -> str:
    """The table as Markdown (``docs/exit-status.md``)."""
    rows = "\n".join(f"| {int(s)} | {s.name.lower()} | {text} |" for s, text in EXIT_TABLE.items())
    return (
        "# Exit statuses of `zerotilt run` and `zerotilt sim`\n\n"
        "Generated from `companion/launch/exit_status.py`; `zerotilt run --help` prints the same table.\n"
        "When several apply, the first of these wins: config error, error, no camera, then the mission's "
        "outcome.\n\n| status | name | meaning |\n| ---: | --- | --- |\n" + rows + "\n"
    )


def run_status(report: Mapping[str, Any]) -> ExitStatus:
    """The status of a ``zerotilt run`` from its report (:meth:`companion.app.AppReport.to_json`)."""
    if report.get("error"):
        return ExitStatus.ERROR
    if not report.get("frames"):
        return ExitStatus.NO_CAMERA
    return _BY_OUTCOME.get(str(report.get("outcome")), ExitStatus.STOPPED)


def sim_status(outcome: str, app_report: Mapping[str, Any] | None) -> ExitStatus:
    """The status of a ``zerotilt sim``: ``outcome`` is the landing report's (the simulator's truth
    of the touchdown), ``app_report`` the companion's own report (None when it wrote none)."""
    if outcome == "landed":
        return ExitStatus.LANDED
    if outcome in ("tipped", "slid", "bounced", "missed"):
        return ExitStatus.UNSAFE_TOUCHDOWN
    if app_report is None:
        return ExitStatus.ERROR
    status = run_status(app_report)
    return ExitStatus.STOPPED if status is ExitStatus.LANDED else status
