"""Errors of the campaign machinery. A landing that fails inside a worker is not an error here: it is
recorded in ``results.jsonl`` as an ``"error"`` result and the campaign goes on."""

from __future__ import annotations

__all__ = ["CampaignError", "ClusterError", "GridError", "ResultsFileError"]


class CampaignError(Exception):
    """Base of every campaign error."""


class GridError(CampaignError):
    """The grid names an unknown scenario, method or fidelity, or a wind or count out of range."""


class ResultsFileError(CampaignError):
    """``results.jsonl`` or ``campaign.json`` cannot be read, is corrupt, or belongs to another config."""


class ClusterError(CampaignError):
    """The Dask cluster cannot be reached, or ``dask[distributed]`` is not installed."""
