"""The companion's model of the vehicle agrees with the simulated vehicle in the shipped configs."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.config import load_config

CONFIGS = sorted((Path(__file__).resolve().parents[3] / "configs").glob("*.toml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_the_controller_knows_the_simulated_gear_height(path: Path) -> None:
    """The touchdown envelope and the planners aim the gear at the deck; the SITL's contact model
    touches down at its own gear height. A mismatch would land at the wrong speed and time."""
    cfg = load_config(path)
    assert cfg.control.gear_height_m == pytest.approx(cfg.sim.gear_height_m)
