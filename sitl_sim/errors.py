"""Errors of the SITL. The simulator raises these for bad use of its API; bad MAVLink input is
counted and answered, never raised."""

from __future__ import annotations

__all__ = ["SitlConfigError", "SitlError", "SitlStateError"]


class SitlError(Exception):
    """Base of every SITL error."""


class SitlConfigError(SitlError):
    """The SITL cannot be built from this configuration (e.g. an unknown scenario)."""


class SitlStateError(SitlError):
    """An API call that makes no sense in the simulator's state (e.g. stepping backwards)."""
