"""[link]: the MAVLink connection to the autopilot, the command protocol and the setpoint stream."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["LinkConfig"]


@dataclass(frozen=True, kw_only=True)
class LinkConfig:
    url: str = param(
        "udpin:127.0.0.1:14540",
        unit="-",
        description="MAVLink endpoint: udpin:HOST:PORT, udpout:HOST:PORT or serial:/dev/DEVICE:BAUD",
    )
    udp_peer: str = param(
        "",
        unit="-",
        description="udpin only: the autopilot's numeric HOST:PORT, the only sender accepted; empty: lock to "
        "the first sender of a HEARTBEAT from target_system/component",
    )
    frame_url: str = param(
        "tcp:127.0.0.1:5601",
        unit="-",
        description="Camera: tcp:HOST:PORT (frame socket, the SITL serves it) or device:/dev/videoN (OpenCV)",
    )
    system_id: int = param(1, unit="-", min=1, max=255, description="Our MAVLink system id")
    component_id: int = param(
        191, unit="-", min=1, max=255, description="Our component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER)"
    )
    target_system: int = param(1, unit="-", min=1, max=255, description="Autopilot's system id")
    target_component: int = param(1, unit="-", min=0, max=255, description="Autopilot's component id")
    setpoint_rate_hz: float = param(
        20.0,
        unit="Hz",
        min=5.0,
        max=50.0,
        description="Setpoint stream rate; PX4 leaves offboard after COM_OF_LOSS_T without one",
    )
    setpoint_stale_s: float = param(
        0.25,
        unit="s",
        min=0.01,
        max=5.0,
        description="A controller output older than this is replaced by the hold setpoint",
    )
    heartbeat_rate_hz: float = param(1.0, unit="Hz", min=0.2, max=10.0, description="Our HEARTBEAT rate")
    command_timeout_s: float = param(
        0.5, unit="s", min=0.01, max=10.0, description="Wait this long for a COMMAND_ACK before resending"
    )
    command_retries: int = param(
        3, unit="-", min=0, max=20, description="Resends of a COMMAND_LONG after the first attempt"
    )
    command_in_progress_timeout_s: float = param(
        5.0,
        unit="s",
        min=0.1,
        max=120.0,
        description="Longest wait for a final ACK after MAV_RESULT_IN_PROGRESS",
    )
    signing_key_hex: str = param(
        "",
        unit="-",
        description="MAVLink 2 signing secret, 64 hex digits (32 bytes); empty disables signing",
    )
    signing_key_file: str = param(
        "",
        unit="-",
        description="MAVLink 2 signing key file in PX4's SD-card layout (32-byte key + 8-byte timestamp); "
        "the timestamp is written back on exit. Use this or signing_key_hex, not both",
    )
    signing_link_id: int = param(0, unit="-", min=0, max=255, description="Link id in our signatures")
    accept_unsigned: bool = param(
        False,
        unit="-",
        description="With signing on, still accept unsigned packets from the autopilot",
    )
    telemetry_window_s: float = param(
        10.0,
        unit="s",
        min=0.5,
        max=600.0,
        description="How much UavState history the telemetry buffer keeps for frame matching",
    )
    clock_offset_window_s: float = param(
        10.0,
        unit="s",
        min=0.5,
        max=600.0,
        description="Window of the min-latency estimate of the autopilot boot-time offset",
    )
    max_extrapolation_s: float = param(
        0.1,
        unit="s",
        min=0.0,
        max=1.0,
        description="Longest span a position is extrapolated by its velocity to an attitude sample",
    )
