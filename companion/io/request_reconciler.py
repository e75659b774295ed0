"""Carries the mission's mode and arming wishes to the autopilot over MAVLink, one command at a time.

The rule of which request comes next is pure and shared with the lockstep simulator
(:func:`companion.core.mission.requests.pending_requests`); this is the flight shell around it: it
reads the autopilot's state from the HEARTBEAT, keeps at most one COMMAND_LONG in flight (the
link's command protocol retries and waits for the COMMAND_ACK), and re-sends the same kind of
request no faster than every ``retry_s``. PX4 accepts OFFBOARD only while setpoints already flow:
the caller says since when the stream runs, and OFFBOARD is asked ``prestream_s`` after that.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable, Coroutine
from typing import Any, Protocol

from companion.core.mission.records import MissionCommand
from companion.core.mission.requests import AutopilotView, Request, pending_requests
from companion.io.errors import LinkError
from companion.io.telemetry import Heartbeat, Px4AutoSubMode, Px4MainMode

__all__ = ["AutopilotCommands", "RequestReconciler", "autopilot_view"]

_log = logging.getLogger(__name__)


class AutopilotCommands(Protocol):
    """The link's mode and arming commands (each a COMMAND_LONG awaited to its COMMAND_ACK)."""

    async def set_offboard(self) -> object: ...
    async def hold(self) -> object: ...
    async def land(self) -> object: ...
    async def arm(self) -> object: ...
    async def disarm(self) -> object: ...


def autopilot_view(hb: Heartbeat, *, setpoints_flowing: bool) -> AutopilotView:
    """The mode/arming part of a HEARTBEAT, as the pure request rule reads it."""
    modes = (hb.px4_main_mode, hb.px4_sub_mode)
    return AutopilotView(
        armed=hb.armed,
        offboard=hb.offboard,
        holding=modes == (Px4MainMode.AUTO, Px4AutoSubMode.LOITER),
        landing=modes == (Px4MainMode.AUTO, Px4AutoSubMode.LAND),
        setpoints_flowing=setpoints_flowing,
    )


class RequestReconciler:
    """Turns each tick's :class:`MissionCommand` into at most one request in flight."""

    def __init__(self, link: AutopilotCommands, *, retry_s: float = 1.0, prestream_s: float = 0.5) -> None:
        self._link = link
        self._retry_s = retry_s
        self._prestream_s = prestream_s
        self._task: asyncio.Task[None] | None = None
        self._last_request_s: dict[Request, float] = {}
        self.sent: list[Request] = []  # every request started, in order (for the report and tests)

    def update(
        self, cmd: MissionCommand, hb: Heartbeat | None, now_s: float, *, streaming_since_s: float | None
    ) -> Request | None:
        """Start the next request ``cmd`` needs (returned), unless one is in flight, the autopilot
        has not been heard, or the same kind was sent less than ``retry_s`` ago."""
        if hb is None or (self._task is not None and not self._task.done()):
            return None
        flowing = streaming_since_s is not None and now_s - streaming_since_s >= self._prestream_s
        pending = pending_requests(cmd, autopilot_view(hb, setpoints_flowing=flowing))
        if not pending:
            return None
        request = pending[0]  # one request in flight at a time
        if now_s - self._last_request_s.get(request, -math.inf) < self._retry_s:
            return None
        self._last_request_s[request] = now_s
        self.sent.append(request)
        self._task = asyncio.create_task(self._carry_out(request), name=f"command-{request.value}")
        return request

    def _call(self, request: Request) -> Callable[[], Coroutine[Any, Any, object]]:
        link = self._link
        return {
            Request.OFFBOARD: link.set_offboard,
            Request.HOLD: link.hold,
            Request.LAND: link.land,
            Request.ARM: link.arm,
            Request.DISARM: link.disarm,
        }[request]

    async def _carry_out(self, request: Request) -> None:
        try:
            await self._call(request)()
            _log.info("autopilot accepted", extra={"request": request.value})
        except LinkError as err:
            _log.warning("autopilot request failed", extra={"request": request.value, "error": str(err)})

    def cancel(self) -> None:
        """Abandon the request in flight (shutdown)."""
        if self._task is not None:
            self._task.cancel()
