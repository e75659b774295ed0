"""What the companion and the SITL share of MAVLink: the codec, PX4's conventions, signing.

Each side keeps only its role: :mod:`companion.io.mavlink_link` (the companion's link to its
autopilot) and :mod:`sitl_sim.mavlink_link` (the simulated PX4) both build on these modules.
"""

from companion.io.mavlink.codec import CodecCounters, MavlinkCodec
from companion.io.mavlink.px4 import (
    ARM_FORCE_MAGIC,
    MAV_CMD_ENGAGE,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    TYPE_MASK_VELOCITY_YAW_RATE,
    Px4AutoSubMode,
    Px4MainMode,
    custom_mode,
    split_custom_mode,
)
from companion.io.mavlink.signing import (
    PX4_UNSIGNED_ALLOWED,
    SIGNING_EPOCH_UNIX_S,
    SignatureVerdict,
    SigningKey,
    SigningState,
    load_signing_key,
    parse_signing_key,
    read_key_file,
    signing_timestamp,
    write_key_file,
)

__all__ = [
    "ARM_FORCE_MAGIC",
    "MAV_CMD_ENGAGE",
    "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
    "MAV_MODE_FLAG_SAFETY_ARMED",
    "PX4_UNSIGNED_ALLOWED",
    "SIGNING_EPOCH_UNIX_S",
    "TYPE_MASK_VELOCITY_YAW_RATE",
    "CodecCounters",
    "MavlinkCodec",
    "Px4AutoSubMode",
    "Px4MainMode",
    "SignatureVerdict",
    "SigningKey",
    "SigningState",
    "custom_mode",
    "load_signing_key",
    "parse_signing_key",
    "read_key_file",
    "signing_timestamp",
    "split_custom_mode",
    "write_key_file",
]
