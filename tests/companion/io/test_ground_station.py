"""The ground station's view: engage/release answers, STATUSTEXT per transition, values, targets."""

from __future__ import annotations

import math
from typing import Any

import pytest

from companion.core.mission.records import Landed, MissionState, Transition
from companion.core.records import DeckObservation, PadPoseInCamera
from companion.io.ground_station import (
    RESULT_ACCEPTED,
    RESULT_DENIED,
    RESULT_TEMPORARILY_REJECTED,
    RESULT_UNSUPPORTED,
    STATUSTEXT_BURST,
    GroundStation,
    OperatorCommands,
)
from companion.io.mavlink import MAV_CMD_ENGAGE
from companion.io.telemetry import IncomingCommand

S = MissionState


class FakeLink:
    def __init__(self) -> None:
        self.texts: list[tuple[int, str]] = []
        self.values: list[tuple[str, float]] = []
        self.targets: list[Any] = []
        self.acks: list[tuple[int, int]] = []

    def send_statustext(self, severity: int, text: str) -> int:
        self.texts.append((severity, text))
        return 1

    def send_named_value_float(self, name: str, value: float) -> bool:
        if not math.isfinite(value):
            return False
        self.values.append((name, value))
        return True

    def send_landing_target(self, target: Any) -> bool:
        self.targets.append(target)
        return True

    def answer_command(self, cmd: IncomingCommand, result: int) -> None:
        self.acks.append((cmd.command, result))


def _cmd(
    param1: float, *, command: int = MAV_CMD_ENGAGE, confirmation: int = 0, t_s: float = 1.0
) -> IncomingCommand:
    return IncomingCommand(
        t_s=t_s, src_system=255, src_component=190, command=command,
        params=(param1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), confirmation=confirmation,
    )  # fmt: skip


def _station(link: FakeLink, **kw: Any) -> GroundStation:
    return GroundStation(
        link, values_rate_hz=kw.get("rate", 2.0), landing_target=kw.get("target", False), pad_size_m=2.0
    )


@pytest.mark.parametrize(
    ("param1", "state", "landed", "result", "engages", "releases"),
    [
        (1.0, S.STANDBY, Landed.IN_AIR, RESULT_ACCEPTED, 1, 0),
        (1.0, S.STANDBY, Landed.ON_GROUND, RESULT_DENIED, 0, 0),
        (1.0, S.LAND, Landed.IN_AIR, RESULT_ACCEPTED, 0, 0),  # already engaged
        (1.0, S.FAILSAFE, Landed.IN_AIR, RESULT_TEMPORARILY_REJECTED, 0, 0),
        (1.0, S.DONE, Landed.ON_GROUND, RESULT_DENIED, 0, 0),
        (0.0, S.LAND, Landed.IN_AIR, RESULT_ACCEPTED, 0, 1),
        (0.0, S.STANDBY, Landed.IN_AIR, RESULT_ACCEPTED, 0, 0),
        (2.0, S.STANDBY, Landed.IN_AIR, RESULT_DENIED, 0, 0),
    ],
)
def test_engage_commands_are_answered_and_counted(
    param1: float, state: MissionState, landed: Landed, result: int, engages: int, releases: int
) -> None:
    link = FakeLink()
    ops = OperatorCommands(link, _station(link))
    assert ops.handle(_cmd(param1), state, landed) == result
    assert link.acks == [(MAV_CMD_ENGAGE, result)]
    assert (ops.engage_count, ops.release_count) == (engages, releases)
    assert link.texts  # the operator is told why


def test_an_engage_without_camera_frames_is_temporarily_rejected() -> None:
    link = FakeLink()
    ops = OperatorCommands(link, _station(link))
    assert ops.handle(_cmd(1.0), S.STANDBY, Landed.IN_AIR, camera_ready=False) == RESULT_TEMPORARILY_REJECTED
    assert ops.engage_count == 0


def test_a_resent_engage_is_acked_again_but_counted_once() -> None:
    link = FakeLink()
    ops = OperatorCommands(link, _station(link))
    ops.handle(_cmd(1.0), S.STANDBY, Landed.IN_AIR)
    ops.handle(_cmd(1.0, confirmation=1), S.STANDBY, Landed.IN_AIR)
    assert ops.engage_count == 1
    assert [r for _, r in link.acks] == [RESULT_ACCEPTED, RESULT_ACCEPTED]


def test_other_commands_are_unsupported() -> None:
    link = FakeLink()
    ops = OperatorCommands(link, _station(link))
    assert ops.handle(_cmd(1.0, command=400), S.STANDBY, Landed.IN_AIR) == RESULT_UNSUPPORTED
    assert ops.engage_count == 0


def test_every_transition_is_a_statustext_with_a_severity_and_bursts_are_limited() -> None:
    link = FakeLink()
    gs = _station(link)
    gs.transition(Transition(t_s=0.0, from_state=S.LAND, to_state=S.FAILSAFE, reason="link lost"))
    gs.transition(Transition(t_s=0.0, from_state=S.LAND, to_state=S.REACQUIRE, reason="pad lost"))
    gs.transition(Transition(t_s=0.0, from_state=S.GATHER, to_state=S.LAND, reason="gate open"))
    assert [sev for sev, _ in link.texts] == [2, 4, 6]
    assert link.texts[0][1] == "zerotilt failsafe: link lost"
    for _ in range(10):
        gs.transition(Transition(t_s=0.0, from_state=S.SEARCH, to_state=S.ALIGN, reason="flap"))
    assert len(link.texts) == STATUSTEXT_BURST
    assert gs.texts_dropped == 13 - STATUSTEXT_BURST
    gs.transition(Transition(t_s=1.0, from_state=S.SEARCH, to_state=S.ALIGN, reason="later"))
    assert link.texts[-1][1].endswith("later")  # the bucket refills at 2 Hz


def test_values_at_their_rate_and_the_log_warning_once() -> None:
    link = FakeLink()
    gs = _station(link)
    for i in range(20):  # 1 s of 20 Hz ticks
        gs.tick(i * 0.05, S.GATHER, deck_tilt_rad=math.radians(4.0), touchdown_tilt_rad=None,
                skill_rad=math.radians(1.0), trusted=True, log_problem="log failing: disk full")  # fmt: skip
    tilts = [v for n, v in link.values if n == "zt_tilt"]
    assert len(tilts) == 2  # 2 Hz
    assert tilts[0] == pytest.approx(4.0)
    assert ("zt_conf", 1.0) in link.values
    assert not any(n == "zt_tilt_td" for n, _ in link.values)  # NaN: not sent
    warnings = [t for t in link.texts if "disk full" in t[1]]
    assert len(warnings) == 1
    assert warnings[0][0] == 4


def test_landing_targets_only_when_enabled() -> None:
    pose = PadPoseInCamera(
        t_s=2.0, t_cam_pad_m=(0.1, -0.2, 3.0), rvec_cam_pad=(0.0, 0.0, 0.0), n_tags=3, reproj_err_px=0.3
    )
    obs = DeckObservation(t_s=2.0, pos_ned_m=(1.0, 2.0, 0.5), roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0,
                          tilt_noise_rad=0.01, pos_noise_m=0.02)  # fmt: skip
    off, on = FakeLink(), FakeLink()
    _station(off).detection(pose, obs)
    _station(on, target=True).detection(pose, obs)
    assert off.targets == []
    assert len(on.targets) == 1
    assert on.targets[0].pos_ned_m == (1.0, 2.0, 0.5)
    assert on.targets[0].t_s == 2.0
