"""[waves]: the deck-motion estimator's shared parameters, and one sub-table per method.

The method (``method``) and the sub-tables (``[waves.lsq-kf]``, ``[waves.ar-kf]``, ...) come from the
estimator registry, :data:`companion.core.waves.registry.ESTIMATORS`: a method's own parameters are
declared in its module. What every method shares (the identification window and cadence, the band,
the amplitude gate, the online skill and the confidence thresholds) stays here.

:func:`migrate_waves` moves the flat keys of files and flight logs written before the sub-tables
(``lsq_process_noise``, ``kalman_r``, ``ar_kf_order``, ...) to their tables.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from companion.config.schema import Tables, param, plugin_tables

__all__ = ["FLAT_KEYS", "Migration", "WavesConfig", "migrate_waves", "wave_methods"]


def wave_methods() -> tuple[str, ...]:
    """The registered deck estimators' names (read from the registry when asked)."""
    from companion.core.waves.registry import estimator_names

    return estimator_names()


def _method_tables() -> Mapping[str, type[Any]]:
    from companion.core.waves.registry import config_tables

    return config_tables()


@dataclass(frozen=True, kw_only=True)
class WavesConfig:
    method: str = param(
        "lsq-kf",
        unit="-",
        choices=wave_methods,
        description="Deck-motion estimator: lsq-kf (least squares on real timestamps + Kalman), "
        "paper-fft-kf (the paper's FFT + Kalman baseline), ar (AR(p) least squares), hold (last value), "
        "ar-kf (AR model of the signal in a Kalman filter, for continuous spectra; predicts its std)",
    )
    fft_interval_s: float = param(
        5.0, unit="s", min=0.5, max=120.0, description="Period between mode identifications (dT_FFT)"
    )
    amplitude_gate: float = param(
        0.02,
        unit="-",
        min=0.0,
        max=1.0,
        description="Modes below this fraction of the largest mode are discarded (A_gate, eq. 2)",
    )
    window_s: float = param(
        120.0,
        unit="s",
        min=5.0,
        max=600.0,
        description="Longest window of observations an identification uses (FFT accuracy = 1/window)",
    )
    min_window_s: float = param(
        10.0, unit="s", min=1.0, max=600.0, description="Observations needed before the first identification"
    )
    max_modes_per_axis: int = param(8, unit="-", min=1, max=20, description="Most modes identified per axis")
    min_freq_hz: float = param(
        0.005, unit="Hz", min=0.0, max=1.0, description="Lowest mode frequency considered"
    )
    max_freq_hz: float = param(
        1.0, unit="Hz", min=0.05, max=10.0, description="Highest mode frequency considered"
    )
    skill_interval_s: float = param(
        0.1,
        unit="s",
        min=0.01,
        max=5.0,
        description="How often the estimator records its own 0.5 s and 1.0 s predictions for skill",
    )
    skill_window_s: float = param(
        20.0, unit="s", min=1.0, max=600.0, description="Online skill: RMS over checks in this recent window"
    )
    skill_match_s: float = param(
        0.05,
        unit="s",
        min=0.001,
        max=1.0,
        description="A prediction is checked against an observation within this of its target time",
    )
    min_skill_samples: int = param(
        30, unit="-", min=1, max=10000, description="Checks per horizon needed before confidence"
    )
    confident_skill_0p5_rad: float = param(
        0.04,
        unit="rad",
        min=0.0,
        max=1.0,
        description="Confident only if the online RMS error at 0.5 s (vs noisy observations) is below",
    )
    confident_skill_1p0_rad: float = param(
        0.06,
        unit="rad",
        min=0.0,
        max=1.0,
        description="Confident only if the online RMS error at 1.0 s (vs noisy observations) is below",
    )
    stale_after_s: float = param(
        1.0, unit="s", min=0.05, max=60.0, description="No observation for this long: not confident"
    )
    methods: Tables = plugin_tables(  # noqa: RUF009 - a dataclasses.field with a default_factory
        _method_tables, description="Each estimator's own parameters, one table [waves.<method>] each"
    )


FLAT_KEYS: Mapping[str, tuple[tuple[str, str], ...]] = {
    "kalman_r": (("paper-fft-kf", "r"),),
    "kalman_q": (("paper-fft-kf", "q"),),
    "kalman_p0": (("paper-fft-kf", "p0"), ("lsq-kf", "p0")),
    "fft_accuracy_threshold_hz": (("paper-fft-kf", "fft_accuracy_threshold_hz"),),
    "lsq_process_noise": (("lsq-kf", "process_noise"),),
    "lsq_offset_noise": (("lsq-kf", "offset_noise"),),
    "lsq_heave_noise_scale": (("lsq-kf", "heave_noise_scale"),),
    "lsq_p0_scale": (("lsq-kf", "p0_scale"),),
    "lsq_match_tolerance_hz": (("lsq-kf", "match_tolerance_hz"),),
    "lsq_cluster_factor": (("lsq-kf", "cluster_factor"),),
    "lsq_decimate_hz": (("lsq-kf", "decimate_hz"),),
    "lsq_fallback": (("lsq-kf", "fallback"),),
    "ar_order": (("ar", "order"),),
    "ar_dt_s": (("ar", "dt_s"),),
    "ar_kf_order": (("ar-kf", "order"),),
    "ar_kf_dt_s": (("ar-kf", "dt_s"),),
}
"""A flat ``[waves]`` key of the old layout -> the (table, key) places it moved to (``kalman_p0`` was
shared by the two Kalman methods, so it moves to both)."""


@dataclass(frozen=True, kw_only=True)
class Migration:
    """A ``[waves]`` table in the current layout, the moves made (``waves.kalman_r ->
    waves.paper-fft-kf.r``) and the keys given both in the old and the new place."""

    section: dict[str, Any]
    moved: tuple[str, ...] = ()
    clashes: tuple[str, ...] = ()


def migrate_waves(section: Mapping[str, Any]) -> Migration:
    """Move the old flat keys of a ``[waves]`` table (:data:`FLAT_KEYS`) into their sub-tables.

    Pure: ``section`` is not modified. A sub-table that is not a table is left for the loader to
    report; a value given in both places is a clash (the new place's value is kept)."""
    out = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in section.items()}
    moved: list[str] = []
    clashes: list[str] = []
    for old, places in FLAT_KEYS.items():
        if old not in out:
            continue
        value = out.pop(old)
        for table, key in places:
            sub = out.setdefault(table, {})
            if not isinstance(sub, dict):
                continue
            if key in sub:
                clashes.append(f"waves.{old} is the old name of waves.{table}.{key}: give only the latter")
                continue
            sub[key] = value
            moved.append(f"waves.{old} -> waves.{table}.{key}")
    return Migration(section=out, moved=tuple(moved), clashes=tuple(clashes))
