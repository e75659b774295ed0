"""[logs]: the flight log every `zerotilt run` and `zerotilt sim` writes (rosbag2, MCAP storage).

Not the process's text log on stderr: that is ``[logging]`` (:mod:`companion.config.sections.text_log`).
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["FlightLogConfig"]


@dataclass(frozen=True, kw_only=True)
class FlightLogConfig:
    enabled: bool = param(True, unit="-", description="Write a flight log for this run")
    directory: str = param(
        "logs", unit="-", description="Directory the run's log directory is created in (relative to cwd)"
    )
    flush_interval_s: float = param(
        1.0,
        unit="s",
        min=0.05,
        max=10.0,
        description="Longest time data waits in memory: a crash or SIGKILL loses at most about this much",
    )
    fsync: bool = param(
        False,
        unit="-",
        description="fsync at every flush (survives power loss, costs disk latency; a process crash "
        "needs no fsync)",
    )
    compression: str = param("zstd", unit="-", choices=("zstd", "none"), description="MCAP chunk compression")
    image_rate_hz: float = param(
        2.0,
        unit="Hz",
        min=0.0,
        max=60.0,
        description="Camera frames logged per second (JPEG); 0 logs no images",
    )
    image_max_width_px: int = param(
        640, unit="px", min=16, max=8192, description="Logged frames wider than this are scaled down"
    )
    image_jpeg_quality: int = param(
        75, unit="-", min=10, max=100, description="JPEG quality of logged frames"
    )
    queue_max_messages: int = param(
        20000,
        unit="-",
        min=100,
        max=1000000,
        description="Records waiting for the writer thread; beyond this new records are dropped and counted",
    )
