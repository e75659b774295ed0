"""The landing mission's finite-state machine (pure): ``step(status, MissionInput, cfg)``."""

from companion.core.mission.errors import MissionError, MissionInputError
from companion.core.mission.machine import approach_target_offset_ne_m, command_for, initial_status, step
from companion.core.mission.records import (
    Landed,
    MissionCommand,
    MissionInput,
    MissionState,
    MissionStatus,
    MissionStep,
    ModeRequest,
    MpcHealth,
    Outcome,
    Reference,
    Transition,
)

__all__ = [
    "Landed",
    "MissionCommand",
    "MissionError",
    "MissionInput",
    "MissionInputError",
    "MissionState",
    "MissionStatus",
    "MissionStep",
    "ModeRequest",
    "MpcHealth",
    "Outcome",
    "Reference",
    "Transition",
    "approach_target_offset_ne_m",
    "command_for",
    "initial_status",
    "step",
]
