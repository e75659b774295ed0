"""PX4's MAVLink conventions that the companion and the SITL both speak: modes, flags, magic numbers.

PX4 packs its flight mode into HEARTBEAT.custom_mode: main mode in bits 16..23, sub mode (of AUTO)
in bits 24..31, valid only with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in base_mode.
"""

from __future__ import annotations

import enum

__all__ = [
    "ARM_FORCE_MAGIC",
    "MAV_CMD_ENGAGE",
    "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
    "MAV_MODE_FLAG_SAFETY_ARMED",
    "TYPE_MASK_VELOCITY_YAW_RATE",
    "Px4AutoSubMode",
    "Px4MainMode",
    "custom_mode",
    "split_custom_mode",
]

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
ARM_FORCE_MAGIC = 21196.0  # param2 of COMPONENT_ARM_DISARM that overrides PX4's pre-arm/landed checks
# SET_POSITION_TARGET_LOCAL_NED type_mask: ignore position (1|2|4), acceleration (64|128|256), yaw (1024)
TYPE_MASK_VELOCITY_YAW_RATE = 1479
MAV_CMD_ENGAGE = 31010  # MAV_CMD_USER_1 addressed to the companion: param1 1 engage, 0 release


class Px4MainMode(enum.IntEnum):
    """PX4's custom main mode (HEARTBEAT.custom_mode bits 16..23)."""

    UNKNOWN = 0
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7
    RATTITUDE = 8


class Px4AutoSubMode(enum.IntEnum):
    """PX4's custom sub mode of AUTO (bits 24..31)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6
    FOLLOW_TARGET = 8
    PRECLAND = 9


def custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode of PX4 main mode ``main`` and sub mode ``sub``."""
    return ((main & 0xFF) << 16) | ((sub & 0xFF) << 24)


def split_custom_mode(value: int) -> tuple[int, int]:
    """(main mode, sub mode) of a HEARTBEAT.custom_mode."""
    return (value >> 16) & 0xFF, (value >> 24) & 0xFF
