"""The deck estimators by name: the one list the config's choices and tables, the estimator facade,
``zerotilt bench predict``, replay and the CLI read.

Adding an estimator: a module under :mod:`companion.core.waves.methods` that implements
:class:`~companion.core.waves.protocol.DeckEstimator` and defines its ``ENTRY`` (its builder, the
record type of its table ``[waves.<name>]``, a summary), and one line here.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from companion.core.waves.methods import ar, ar_kf, hold, lsq_kf, paper_fft_kf
from companion.core.waves.protocol import EstimatorEntry

__all__ = ["ESTIMATORS", "config_tables", "estimator_names"]

ESTIMATORS: Mapping[str, EstimatorEntry] = MappingProxyType(
    {
        "lsq-kf": lsq_kf.ENTRY,
        "ar-kf": ar_kf.ENTRY,
        "paper-fft-kf": paper_fft_kf.ENTRY,
        "ar": ar.ENTRY,
        "hold": hold.ENTRY,
    }
)


def estimator_names() -> tuple[str, ...]:
    """The registered names, in registry order."""
    return tuple(ESTIMATORS)


def config_tables() -> Mapping[str, type[Any]]:
    """Table name -> record type, for the estimators that have parameters."""
    return {name: entry.config for name, entry in ESTIMATORS.items() if entry.config is not None}
