"""[logging]: the process's text log on stderr (levels, key=value or JSON lines).

Not the flight log: that is ``[logs]`` (:mod:`companion.config.sections.flight_log`). The
command line's ``--log-level`` and ``--log-json`` override these for one run.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["TextLogConfig"]


@dataclass(frozen=True, kw_only=True)
class TextLogConfig:
    level: str = param(
        "INFO",
        unit="-",
        description="Minimum level of log records written",
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
    )
    json_lines: bool = param(
        False, unit="-", description="Write log records as JSON lines instead of key=value text"
    )
