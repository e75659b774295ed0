"""What the operator sees of the landing and how they engage it, through the autopilot's link.

Out (PX4 forwards all of these to the ground station):

- STATUSTEXT on every mission transition, with its reason; severity CRITICAL for FAILSAFE, WARNING
  for aborts and retries, INFO otherwise; at most :data:`STATUSTEXT_BURST` texts in a burst, one
  more every ``1 / STATUSTEXT_RATE_HZ`` s (drops counted); in STANDBY a reminder of how to engage
  every :data:`STANDBY_REMINDER_S`; a warning when the flight log starts losing records.
- NAMED_VALUE_FLOAT at ``mission.gcs_values_rate_hz``: ``zt_tilt`` (deck tilt now, deg), ``zt_tilt_td``
  (predicted deck tilt at the planned touchdown, deg, NaN when not planning a touchdown: not sent),
  ``zt_skill`` (the predictor's 1 s skill, deg RMS), ``zt_conf`` (1 trusted, 0 not), ``zt_phase``
  (the mission state's index in :class:`~companion.core.mission.records.MissionState`).
- LANDING_TARGET for every pad detection fused into a deck observation
  (``mission.gcs_landing_target``), so PX4's precision landing can monitor or take over.

In: the engage command, ``MAV_CMD_USER_1`` (31010) addressed to the companion; param1 1 engages,
0 releases; answered with COMMAND_ACK (:class:`OperatorCommands`). Nothing here raises into the
flight: a send that fails is logged and counted.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol

from companion.core.mission.records import Landed, MissionState, Transition
from companion.core.records import DeckObservation, PadPoseInCamera
from companion.io.errors import LinkError
from companion.io.mavlink import MAV_CMD_ENGAGE
from companion.io.mavlink_link import LandingTarget, landing_target_from_pad_pose
from companion.io.telemetry import IncomingCommand

__all__ = [
    "STANDBY_REMINDER_S",
    "STATUSTEXT_BURST",
    "STATUSTEXT_RATE_HZ",
    "GroundStation",
    "GroundStationLink",
    "OperatorCommands",
    "engage_answer",
]

_log = logging.getLogger(__name__)

STATUSTEXT_RATE_HZ = 2.0
STATUSTEXT_BURST = 5
STANDBY_REMINDER_S = 10.0

# MAV_SEVERITY and MAV_RESULT values (MAVLink common.xml)
SEVERITY_CRITICAL = 2
SEVERITY_WARNING = 4
SEVERITY_INFO = 6
RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3

_WARN_STATES = frozenset(
    {
        MissionState.ABORTED,
        MissionState.RELINQUISHED,
        MissionState.LAND_NOW,
        MissionState.HOLD,
        MissionState.REACQUIRE,
    }
)
_PHASE_INDEX = {state: float(i) for i, state in enumerate(MissionState)}


class GroundStationLink(Protocol):
    """The link's messages to and from the ground station."""

    def send_statustext(self, severity: int, text: str) -> int: ...
    def send_named_value_float(self, name: str, value: float) -> bool: ...
    def send_landing_target(self, target: LandingTarget) -> bool: ...
    def answer_command(self, cmd: IncomingCommand, result: int) -> None: ...


def engage_answer(  # noqa: PLR0911  (one return per answer)
    param1: float, state: MissionState, landed: Landed, *, camera_ready: bool = True
) -> tuple[int, str]:
    """The MAV_RESULT for an engage command (``param1`` 1 engage, 0 release) in mission ``state``,
    and what to tell the operator. Pure: the rule in one place (the mission engages under the same
    conditions: in STANDBY, in the air, frames arriving)."""
    if param1 == 0.0:
        if state.commanding:
            return RESULT_ACCEPTED, "released: not commanding"
        return RESULT_ACCEPTED, f"release: not commanding ({state.value})"
    if param1 != 1.0:
        return RESULT_DENIED, f"engage param1 {param1!r} is neither 1 (engage) nor 0 (release)"
    if state.commanding:
        return RESULT_ACCEPTED, f"already engaged ({state.value})"
    if state is MissionState.STANDBY:
        if landed is not Landed.IN_AIR:
            return RESULT_DENIED, "engage refused: not in the air (the companion never takes off by itself)"
        if not camera_ready:
            return RESULT_TEMPORARILY_REJECTED, "engage refused for now: no camera frames"
        return RESULT_ACCEPTED, "engaged: taking over"
    if state in (MissionState.PREFLIGHT, MissionState.FAILSAFE, MissionState.RELINQUISHED):
        return RESULT_TEMPORARILY_REJECTED, f"engage refused for now: {state.value}, not ready"
    return RESULT_DENIED, f"engage refused: mission {state.value}"


class OperatorCommands:
    """Counts the operator's accepted engages and releases (the core's ``engage_count`` /
    ``release_count``) and answers each command."""

    def __init__(self, link: GroundStationLink, station: GroundStation) -> None:
        self._link = link
        self._station = station
        self.engage_count = 0
        self.release_count = 0
        self._last_answered: tuple[int, int, int] | None = None

    def handle(
        self, cmd: IncomingCommand, state: MissionState, landed: Landed, *, camera_ready: bool = True
    ) -> int:
        """Answer ``cmd`` (COMMAND_ACK); the MAV_RESULT sent. A resend of the command already
        answered (same sender, ``confirmation`` > 0) is answered again without counting twice."""
        if cmd.command != MAV_CMD_ENGAGE:
            result, text = RESULT_UNSUPPORTED, ""
        else:
            result, text = engage_answer(cmd.params[0], state, landed, camera_ready=camera_ready)
            key = (cmd.src_system, cmd.src_component, cmd.command)
            resend = cmd.confirmation > 0 and self._last_answered == key
            if result == RESULT_ACCEPTED and not resend:
                if cmd.params[0] == 1.0 and state is MissionState.STANDBY:
                    self.engage_count += 1
                elif cmd.params[0] == 0.0 and state.commanding:
                    self.release_count += 1
            self._last_answered = key
        try:
            self._link.answer_command(cmd, result)
        except (LinkError, ValueError) as err:
            _log.warning("command not answered", extra={"command": cmd.command, "error": str(err)})
        if text:
            severity = SEVERITY_INFO if result == RESULT_ACCEPTED else SEVERITY_WARNING
            self._station.say(cmd.t_s, severity, text)
        return result


@dataclass
class _Bucket:
    """Token bucket: ``burst`` texts at once, refilled at ``rate_hz``."""

    rate_hz: float
    burst: float
    tokens: float
    t_s: float = -math.inf

    def take(self, t_s: float) -> bool:
        if math.isfinite(self.t_s):
            self.tokens = min(self.burst, self.tokens + (t_s - self.t_s) * self.rate_hz)
        self.t_s = t_s
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class GroundStation:
    """The companion's messages to the ground station (see the module docstring)."""

    def __init__(
        self, link: GroundStationLink, *, values_rate_hz: float, landing_target: bool, pad_size_m: float
    ) -> None:
        self._link = link
        self._values_period_s = math.inf if values_rate_hz <= 0.0 else 1.0 / values_rate_hz
        self._landing_target = landing_target
        self._pad_size_m = pad_size_m
        self._bucket = _Bucket(rate_hz=STATUSTEXT_RATE_HZ, burst=STATUSTEXT_BURST, tokens=STATUSTEXT_BURST)
        self._next_values_s = -math.inf
        self._next_reminder_s = -math.inf
        self._log_problem_told = False
        self.texts_sent = 0
        self.texts_dropped = 0
        self.values_sent = 0
        self.targets_sent = 0
        self.send_errors = 0

    def say(self, t_s: float, severity: int, text: str) -> bool:
        """One STATUSTEXT (prefixed ``zerotilt``) if the rate limit allows; True when sent."""
        if not self._bucket.take(t_s):
            self.texts_dropped += 1
            return False
        try:
            self._link.send_statustext(severity, f"zerotilt {text}")
        except (LinkError, ValueError) as err:
            self.send_errors += 1
            _log.warning("STATUSTEXT not sent", extra={"error": str(err)})
            return False
        self.texts_sent += 1
        return True

    def transition(self, tr: Transition) -> None:
        to = tr.to_state
        severity = (
            SEVERITY_CRITICAL
            if to is MissionState.FAILSAFE
            else SEVERITY_WARNING
            if to in _WARN_STATES
            else SEVERITY_INFO
        )
        self.say(tr.t_s, severity, f"{to.value}: {tr.reason}")

    def tick(
        self,
        t_s: float,
        state: MissionState,
        *,
        deck_tilt_rad: float | None,
        touchdown_tilt_rad: float | None,
        skill_rad: float,
        trusted: bool,
        log_problem: str | None,
    ) -> None:
        """Once per control tick: the values at their rate, the STANDBY reminder, a log warning."""
        if state is MissionState.STANDBY and t_s >= self._next_reminder_s:
            self._next_reminder_s = t_s + STANDBY_REMINDER_S
            self.say(t_s, SEVERITY_INFO, "standby: engage with OFFBOARD or MAV_CMD_USER_1 param1=1")
        if log_problem is not None and not self._log_problem_told:
            self._log_problem_told = self.say(t_s, SEVERITY_WARNING, log_problem)
        if t_s < self._next_values_s:
            return
        self._next_values_s = t_s + self._values_period_s
        values = {
            "zt_tilt": math.degrees(deck_tilt_rad) if deck_tilt_rad is not None else math.nan,
            "zt_tilt_td": math.degrees(touchdown_tilt_rad) if touchdown_tilt_rad is not None else math.nan,
            "zt_skill": math.degrees(skill_rad),
            "zt_conf": 1.0 if trusted else 0.0,
            "zt_phase": _PHASE_INDEX[state],
        }
        for name, value in values.items():
            try:
                if self._link.send_named_value_float(name, value):
                    self.values_sent += 1
            except (LinkError, ValueError) as err:
                self.send_errors += 1
                _log.debug("NAMED_VALUE_FLOAT not sent", extra={"name": name, "error": str(err)})

    def detection(self, pose: PadPoseInCamera, obs: DeckObservation) -> None:
        """A pad detection fused into ``obs``: its LANDING_TARGET, when enabled."""
        if not self._landing_target:
            return
        try:
            target = landing_target_from_pad_pose(pose, pos_ned_m=obs.pos_ned_m, pad_size_m=self._pad_size_m)
            if self._link.send_landing_target(target):
                self.targets_sent += 1
        except (LinkError, ValueError) as err:
            self.send_errors += 1
            _log.debug("LANDING_TARGET not sent", extra={"error": str(err)})

    def report(self) -> dict[str, int]:
        return {
            "statustexts_sent": self.texts_sent,
            "statustexts_dropped": self.texts_dropped,
            "named_values_sent": self.values_sent,
            "landing_targets_sent": self.targets_sent,
            "send_errors": self.send_errors,
        }
