import pytest

from sitl_sim.campaign.errors import GridError
from sitl_sim.campaign.grid import CampaignGrid, LandingKey, landing_seed


def _grid(**changes: object) -> CampaignGrid:
    base: dict[str, object] = {
        "scenarios": ("harsh", "calm"),
        "winds_m_s": (0.0, 7.0),
        "methods": ("mpc-ne", "standard"),
        "fidelities": ("numeric",),
        "landings": 3,
        "seed": 5,
    }
    base.update(changes)
    return CampaignGrid(**base)  # type: ignore[arg-type]


def test_every_cell_gets_n_landings_with_distinct_seeds() -> None:
    keys = _grid().landing_keys()
    assert len(keys) == 2 * 2 * 2 * 3 == len(set(keys))
    by_cell: dict[tuple[str, float, str, str], list[int]] = {}
    for key in keys:
        by_cell.setdefault(key.cell, []).append(key.seed)
    assert len(by_cell) == 8
    assert all(len(set(seeds)) == 3 for seeds in by_cell.values())


def test_methods_meet_the_same_seeds_in_the_same_sea() -> None:
    keys = _grid().landing_keys()
    seeds = {
        m: sorted(k.seed for k in keys if k.method == m and k.scenario == "harsh")
        for m in ("mpc-ne", "standard")
    }
    assert seeds["mpc-ne"] == seeds["standard"]


def test_landing_index_is_outermost_so_a_partial_campaign_covers_every_cell() -> None:
    grid = _grid()
    first = grid.landing_keys()[: grid.n_cells]
    assert {k.cell for k in first} == {k.cell for k in grid.landing_keys()}


def test_neighbouring_campaign_seeds_share_no_landing() -> None:
    a = {landing_seed(0, i) for i in range(200)}
    b = {landing_seed(1, i) for i in range(200)}
    assert not a & b
    assert all(0 <= s <= 2**31 - 1 for s in a | b)
    assert landing_seed(0, 7) == landing_seed(0, 7)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"methods": ("mpc-ne", "pid")}, "unknown method 'pid'"),
        ({"scenarios": ()}, "at least one scenario"),
        ({"fidelities": ("fast", "fast")}, "listed twice"),
        ({"winds_m_s": (25.0,)}, "wind 25.0 m/s"),
        ({"landings": 0}, "landings per cell must be >= 1, got 0"),
        ({"seed": -1}, "campaign seed -1"),
    ],
)
def test_bad_grids_are_refused_naming_the_value(changes: dict[str, object], message: str) -> None:
    with pytest.raises(GridError, match=message):
        _grid(**changes)


def test_key_json_round_trip_and_bad_key() -> None:
    key = LandingKey(scenario="harsh", wind_m_s=7.0, method="oracle", fidelity="fast", seed=9)
    assert LandingKey.from_json(key.to_json()) == key
    with pytest.raises(GridError, match="seed"):
        LandingKey.from_json({**key.to_json(), "seed": "9"})
    with pytest.raises(GridError, match="lacks field 'method'"):
        LandingKey.from_json({k: v for k, v in key.to_json().items() if k != "method"})
