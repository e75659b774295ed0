"""The campaign grid: scenario x wind x method x fidelity cells of N seeded landings each.

A landing is identified by its :class:`LandingKey` (the episode's ``LandingSpec`` fields). The key is
what ``results.jsonl`` is resumed on, and what the worker turns into a ``LandingSpec``.

Seeds are common random numbers: landing ``i`` of every cell of a campaign with seed ``S`` gets the
same seed, so each method meets the same seas, wind and noise realisations and the comparison between
methods is paired. The seed is derived with :class:`numpy.random.SeedSequence` (not ``S + i``) so that
campaigns with neighbouring ``--seed`` values share no landings.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from companion.core.control.methods import METHOD_NAMES
from sitl_sim.campaign.errors import GridError

__all__ = [
    "FIDELITIES",
    "METHODS",
    "SCENARIOS",
    "CampaignGrid",
    "LandingKey",
    "landing_seed",
]

SCENARIOS: tuple[str, ...] = ("calm", "paper-gazebo", "harsh", "irregular", "rough", "swell")
METHODS: tuple[str, ...] = METHOD_NAMES  # the landing-method registry's names
FIDELITIES: tuple[str, ...] = ("numeric", "fast", "render")
MAX_WIND_M_S = 20.0  # [sim] wind_mean_m_s's upper bound
MAX_SEED = 2**31 - 1  # [sim] seed's upper bound


@dataclass(frozen=True, kw_only=True, order=True)
class LandingKey:
    """One landing of a campaign: the fields of the episode's ``LandingSpec``, ordered for sorting."""

    scenario: str
    wind_m_s: float
    method: str
    fidelity: str
    seed: int

    @property
    def cell(self) -> tuple[str, float, str, str]:
        """The grid cell the landing belongs to: (scenario, wind_m_s, method, fidelity)."""
        return (self.scenario, self.wind_m_s, self.method, self.fidelity)

    def to_json(self) -> dict[str, object]:
        return {
            "scenario": self.scenario,
            "wind_m_s": self.wind_m_s,
            "method": self.method,
            "fidelity": self.fidelity,
            "seed": self.seed,
        }

    @classmethod
    def from_json(cls, d: dict[str, object]) -> LandingKey:
        """Inverse of :meth:`to_json`; raises :class:`GridError` naming the bad field."""
        try:
            scenario, method, fidelity = d["scenario"], d["method"], d["fidelity"]
            wind, seed = d["wind_m_s"], d["seed"]
        except KeyError as err:
            raise GridError(f"landing key {d!r} lacks field {err.args[0]!r}") from err
        if not (isinstance(scenario, str) and isinstance(method, str) and isinstance(fidelity, str)):
            raise GridError(f"landing key {d!r}: scenario, method and fidelity must be strings")
        if isinstance(wind, bool) or not isinstance(wind, int | float):
            raise GridError(f"landing key {d!r}: wind_m_s must be a number, got {wind!r}")
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise GridError(f"landing key {d!r}: seed must be an integer, got {seed!r}")
        return cls(scenario=scenario, wind_m_s=float(wind), method=method, fidelity=fidelity, seed=seed)


def landing_seed(campaign_seed: int, index: int) -> int:
    """The seed of landing ``index`` of a campaign seeded ``campaign_seed``, in [0, 2**31 - 1]."""
    if campaign_seed < 0 or index < 0:
        raise GridError(f"seed {campaign_seed} and landing index {index} must be >= 0")
    state = np.random.SeedSequence(entropy=campaign_seed, spawn_key=(index,)).generate_state(1)
    return int(state[0]) & MAX_SEED


def scenario_rank(scenario: str) -> int:
    """Sort key of a scenario: the order of :data:`SCENARIOS`, recorded decks (``trace:``) last."""
    return SCENARIOS.index(scenario) if scenario in SCENARIOS else len(SCENARIOS)


def _check_choices(
    kind: str, values: tuple[str, ...], allowed: tuple[str, ...], *, allow_empty: bool = False
) -> None:
    if not values and not allow_empty:
        raise GridError(f"the grid needs at least one {kind}")
    for value in values:
        if value not in allowed:
            raise GridError(f"unknown {kind} {value!r}; choose from {', '.join(allowed)}")
    if len(set(values)) != len(values):
        raise GridError(f"{kind} listed twice in {values!r}")


@dataclass(frozen=True, kw_only=True)
class CampaignGrid:
    """N landings in every cell of scenarios x winds x methods x fidelities."""

    scenarios: tuple[str, ...]
    winds_m_s: tuple[float, ...]
    methods: tuple[str, ...]
    fidelities: tuple[str, ...]
    landings: int
    seed: int

    def __post_init__(self) -> None:
        if not self.scenarios:
            raise GridError("the grid needs at least one scenario")
        generated = tuple(s for s in self.scenarios if not s.startswith("trace:"))
        _check_choices("scenario", generated, SCENARIOS, allow_empty=True)
        if len(set(self.scenarios)) != len(self.scenarios):
            raise GridError(f"scenario listed twice in {self.scenarios!r}")
        _check_choices("method", self.methods, METHODS)
        _check_choices("fidelity", self.fidelities, FIDELITIES)
        if not self.winds_m_s:
            raise GridError("the grid needs at least one wind speed")
        for wind in self.winds_m_s:
            if not 0.0 <= wind <= MAX_WIND_M_S:
                raise GridError(f"wind {wind!r} m/s is outside [0, {MAX_WIND_M_S:g}] m/s")
        if len(set(self.winds_m_s)) != len(self.winds_m_s):
            raise GridError(f"wind listed twice in {self.winds_m_s!r}")
        if self.landings < 1:
            raise GridError(f"landings per cell must be >= 1, got {self.landings}")
        if not 0 <= self.seed <= MAX_SEED:
            raise GridError(f"campaign seed {self.seed} is outside [0, {MAX_SEED}]")

    @property
    def n_cells(self) -> int:
        return len(self.scenarios) * len(self.winds_m_s) * len(self.methods) * len(self.fidelities)

    def landing_keys(self) -> tuple[LandingKey, ...]:
        """Every landing, landing index outermost so that a partial campaign covers all cells evenly."""
        seeds = [landing_seed(self.seed, i) for i in range(self.landings)]
        return tuple(
            LandingKey(scenario=sc, wind_m_s=float(w), method=m, fidelity=f, seed=s)
            for s, sc, w, f, m in itertools.product(
                seeds, self.scenarios, self.winds_m_s, self.fidelities, self.methods
            )
        )

    def to_json(self) -> dict[str, object]:
        return {
            "scenarios": list(self.scenarios),
            "winds_m_s": list(self.winds_m_s),
            "methods": list(self.methods),
            "fidelities": list(self.fidelities),
            "landings": self.landings,
            "seed": self.seed,
        }
