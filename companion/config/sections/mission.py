"""[mission]: the landing state machine's thresholds."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["MissionConfig"]


@dataclass(frozen=True, kw_only=True)
class MissionConfig:
    hover_height_m: float = param(
        3.0, unit="m", min=0.5, max=30.0, description="Height above the pad to hover while gathering"
    )
    search_alt_max_m: float = param(
        15.0, unit="m", min=1.0, max=100.0, description="Highest altitude to climb to while searching"
    )
