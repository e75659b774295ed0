"""The world's per-step shortcuts never hide a contact: they only skip checks that would find none."""

from __future__ import annotations

import functools
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from sitl_sim.contact import gear_in_pad_frame
from sitl_sim.world import _DRIFT_BOUND_STD, SitlWorld


@functools.lru_cache(maxsize=32)
def _world(scenario: str, seed: int, drift_std_m: float = 0.5) -> SitlWorld:
    data = config_to_mapping(Config())
    data["sim"].update(
        {"scenario": scenario, "seed": seed, "camera_mode": "off", "boat_drift_std_m": drift_std_m}
    )
    return SitlWorld(config_from_mapping(data))


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 20),
    t_s=st.floats(0.0, 300.0),
    offset_n_m=st.floats(-4.0, 4.0),
    offset_e_m=st.floats(-4.0, 4.0),
    height_m=st.floats(-0.5, 4.0),
)
def test_clear_of_deck_plane_implies_no_contact(
    seed: int, t_s: float, offset_n_m: float, offset_e_m: float, height_m: float
) -> None:
    world = _world("harsh", seed)
    c = world.cfg.sim
    world.t_s = t_s
    pad = world.boat.pose(t_s)
    n, e = c.boat_pos_ned_m[0] + offset_n_m, c.boat_pos_ned_m[1] + offset_e_m
    d = pad.pos_ned_m[2] - height_m  # height above the pad centre's level
    radius = math.hypot(offset_n_m, offset_e_m) + _DRIFT_BOUND_STD * c.boat_drift_std_m + 0.5
    if world._clear_of_deck_plane(d, radius):
        _, _, z = gear_in_pad_frame((n, e, d), pad)
        assert z + c.gear_height_m < 0.0  # the exact check finds the gear above the deck


def test_drift_stays_within_the_bound_the_touchdown_shortcut_assumes() -> None:
    world = _world("calm", 3, drift_std_m=1.0)
    base = world.cfg.sim.boat_pos_ned_m
    worst = max(
        math.hypot(p.pos_ned_m[0] - base[0], p.pos_ned_m[1] - base[1])
        for p in (world.boat.pose(0.5 * k) for k in range(20_000))
    )
    assert worst <= _DRIFT_BOUND_STD * 1.0
    assert worst > 1.0  # the bound is not vacuous: the boat does drift by more than one std


def test_shortcut_applies_most_of_the_time_hovering_over_a_rolling_deck() -> None:
    world = _world("harsh", 1)
    c = world.cfg.sim
    radius = 0.2 + _DRIFT_BOUND_STD * c.boat_drift_std_m + 0.5
    times = [0.1 * k for k in range(1000)]
    clear = 0
    for t_s in times:
        world.t_s = t_s
        clear += world._clear_of_deck_plane(world.boat.pose(t_s).pos_ned_m[2] - 2.0, radius)
    assert clear > 0.5 * len(times)  # 2 m above the pad: the exact check is rarely needed
