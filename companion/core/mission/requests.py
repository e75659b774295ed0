"""Which mode or arming request the shell sends next: one pure rule for the app and the lockstep SITL.

The mission (:func:`companion.core.mission.machine.step`) says what it wants (:class:`MissionCommand`:
``want_mode``, ``want_armed``); the autopilot says what it is (:class:`AutopilotView`, from the
HEARTBEAT in flight or from the simulator in lockstep). :func:`next_request` reconciles the two into at
most one request at a time, the mode first: PX4 accepts OFFBOARD only while setpoints are already
flowing, so the shell reports that (``setpoints_flowing``) and the request waits for it.
How a request is carried out (a MAVLink COMMAND_LONG with retries, or a call on the simulator) is
the shell's business.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from companion.core.mission.records import MissionCommand, ModeRequest

__all__ = ["AutopilotView", "Request", "pending_requests"]


class Request(enum.Enum):
    """One request to the autopilot."""

    OFFBOARD = "offboard"
    HOLD = "hold"  # AUTO.LOITER
    LAND = "land"  # AUTO.LAND
    ARM = "arm"
    DISARM = "disarm"


@dataclass(frozen=True, kw_only=True, slots=True)
class AutopilotView:
    """What the autopilot is doing now, as far as mode and arming requests care.

    ``holding``: in AUTO.LOITER; ``landing``: in AUTO.LAND; ``setpoints_flowing``: the offboard
    setpoint stream has run long enough for PX4 to accept OFFBOARD.
    """

    armed: bool
    offboard: bool
    holding: bool
    landing: bool
    setpoints_flowing: bool


def pending_requests(cmd: MissionCommand, autopilot: AutopilotView) -> tuple[Request, ...]:
    """The requests that bring the autopilot to ``cmd``, in the order to send them: the mode (none
    while OFFBOARD is wanted but the setpoints are not flowing yet), then arming. Empty when the
    autopilot already is where the mission wants it. A shell that keeps one request in flight sends
    the first; the lockstep simulator carries them all out at once."""
    out: list[Request] = []
    want = cmd.want_mode
    if want is ModeRequest.OFFBOARD and not autopilot.offboard and autopilot.setpoints_flowing:
        out.append(Request.OFFBOARD)
    elif want is ModeRequest.HOLD and not autopilot.holding:
        out.append(Request.HOLD)
    elif want is ModeRequest.LAND and not autopilot.landing:
        out.append(Request.LAND)
    if cmd.want_armed is True and not autopilot.armed:
        out.append(Request.ARM)
    elif cmd.want_armed is False and autopilot.armed:
        out.append(Request.DISARM)
    return tuple(out)
