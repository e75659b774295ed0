"""Monte-Carlo landing campaigns: a grid of seeded landings (scenario x wind x method x fidelity) flown
by ``sitl_sim.episode.run_landing`` on a local process pool or a Dask cluster, resumable, summarised
against the paper's published figures (its Fig. 5)."""

from __future__ import annotations

from sitl_sim.campaign.backends import Backend, DaskBackend, InlineBackend, LocalPoolBackend
from sitl_sim.campaign.errors import CampaignError, ClusterError, GridError, ResultsFileError
from sitl_sim.campaign.grid import FIDELITIES, METHODS, SCENARIOS, CampaignGrid, LandingKey, landing_seed
from sitl_sim.campaign.records import LandingRecord
from sitl_sim.campaign.runner import CampaignRun, run_campaign, write_outputs
from sitl_sim.campaign.summary import summarize
from sitl_sim.campaign.tasks import LandingFn, real_landing

__all__ = [
    "FIDELITIES",
    "METHODS",
    "SCENARIOS",
    "Backend",
    "CampaignError",
    "CampaignGrid",
    "CampaignRun",
    "ClusterError",
    "DaskBackend",
    "GridError",
    "InlineBackend",
    "LandingFn",
    "LandingKey",
    "LandingRecord",
    "LocalPoolBackend",
    "ResultsFileError",
    "landing_seed",
    "real_landing",
    "run_campaign",
    "summarize",
    "write_outputs",
]
