"""[link]: the MAVLink connection to the autopilot and the setpoint stream."""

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
    heartbeat_rate_hz: float = param(1.0, unit="Hz", min=0.2, max=10.0, description="Our HEARTBEAT rate")
