"""Mode and arming requests: what the shell asks the autopilot for, given what the mission wants."""

from __future__ import annotations

import pytest

from companion.core.mission.records import MissionCommand, ModeRequest, Reference
from companion.core.mission.requests import AutopilotView, Request, pending_requests


def _cmd(mode: ModeRequest, armed: bool | None) -> MissionCommand:
    return MissionCommand(reference=Reference.TRACK_PAD, stream=True, want_mode=mode, want_armed=armed)


def _ap(
    *,
    armed: bool = True,
    offboard: bool = False,
    holding: bool = False,
    landing: bool = False,
    flowing: bool = True,
) -> AutopilotView:
    return AutopilotView(
        armed=armed, offboard=offboard, holding=holding, landing=landing, setpoints_flowing=flowing
    )


@pytest.mark.parametrize(
    ("cmd", "ap", "expected"),
    [
        (_cmd(ModeRequest.OFFBOARD, True), _ap(), (Request.OFFBOARD,)),
        (_cmd(ModeRequest.OFFBOARD, True), _ap(offboard=True), ()),
        # PX4 refuses OFFBOARD before setpoints flow: wait for them, but arming goes ahead
        (_cmd(ModeRequest.OFFBOARD, True), _ap(armed=False, flowing=False), (Request.ARM,)),
        (_cmd(ModeRequest.OFFBOARD, True), _ap(armed=False), (Request.OFFBOARD, Request.ARM)),
        (_cmd(ModeRequest.HOLD, None), _ap(offboard=True), (Request.HOLD,)),
        (_cmd(ModeRequest.HOLD, None), _ap(holding=True), ()),
        (_cmd(ModeRequest.LAND, None), _ap(offboard=True), (Request.LAND,)),
        (_cmd(ModeRequest.LAND, False), _ap(landing=True), (Request.DISARM,)),
        (_cmd(ModeRequest.NONE, False), _ap(armed=False), ()),
        (_cmd(ModeRequest.NONE, None), _ap(), ()),
    ],
)
def test_requests_follow_the_mission_mode_first(
    cmd: MissionCommand, ap: AutopilotView, expected: tuple[Request, ...]
) -> None:
    assert pending_requests(cmd, ap) == expected
