"""[logging]: how the process logs."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["LoggingConfig"]


@dataclass(frozen=True, kw_only=True)
class LoggingConfig:
    level: str = param(
        "INFO",
        unit="-",
        description="Minimum level of log records written",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
    )
    json_lines: bool = param(
        False, unit="-", description="Write log records as JSON lines instead of key=value text"
    )
