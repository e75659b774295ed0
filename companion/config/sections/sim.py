"""[sim]: the software-in-the-loop world: scenario, wind, seed."""

from __future__ import annotations

from dataclasses import dataclass

from companion.config.schema import param

__all__ = ["SimConfig"]


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    scenario: str = param(
        "paper-gazebo",
        unit="-",
        choices=("calm", "paper-gazebo", "harsh", "irregular"),
        description="Deck-motion scenario",
    )
    wind_mean_m_s: float = param(
        7.0, unit="m/s", min=0.0, max=20.0, description="Mean wind speed (turbulence on top)"
    )
    seed: int = param(0, unit="-", min=0, max=2**31 - 1, description="Seed of every random process")
