"""bench predict: variant rows from [waves] overrides, measured beside the defaults."""

from __future__ import annotations

import pytest

from benchmarks.bench_predict import _table, parse_variant, run
from companion.config.sections.waves import WavesConfig
from companion.core.waves.methods.ar_kf import ArKfConfig


def test_a_variant_parses_into_a_checked_waves_config() -> None:
    label, method, cfg = parse_variant(
        "old=lsq-kf:ar-kf.order=32,ar-kf.forward_backward=false,ar-kf.dt_s=0.2,skill_window_s=30"
    )
    assert (label, method) == ("old", "lsq-kf")
    table = cfg.methods.get(ArKfConfig)
    assert (table.order, table.forward_backward, table.dt_s) == (32, False, 0.2)
    assert cfg.skill_window_s == 30.0
    assert parse_variant("plain=ar")[2] == WavesConfig()


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("old", "LABEL=METHOD"),
        ("old=nope", "LABEL=METHOD"),
        ("old=ar:order", "not key=value"),
        ("old=ar:no_such_key=1", "no_such_key"),
        ("old=ar:ar-kf.order=100000", "order"),
        ("old=ar:ar-kf.forward_backward=maybe", "forward_backward"),
    ],
)
def test_a_malformed_variant_is_refused_with_the_part_named(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_variant(text)


def test_a_variant_is_a_row_of_its_own_with_its_own_config() -> None:
    out = run(
        harsh_seeds=1,
        other_seeds=1,
        duration_s=14.0,
        warmup_s=12.0,
        eval_every_s=1.0,
        only=("calm",),
        limit_every_s=2.0,
        variants=(parse_variant("short=ar-kf:ar-kf.order=4"),),
    )
    results = out["results"]
    assert isinstance(results, list)
    rms = {r["method"]: r["rms_rad"] for r in results if r["horizon_s"] == 1.0}
    assert {"lsq-kf", "ar-kf", "short", "limit"} <= set(rms)
    assert rms["short"] != rms["ar-kf"]  # AR(4) instead of the order the 14 s window allows


def test_each_seed_has_its_own_rms_and_the_roll_pitch_limit_is_a_row() -> None:
    out = run(
        harsh_seeds=1,
        other_seeds=2,
        duration_s=14.0,
        warmup_s=11.0,
        eval_every_s=0.5,
        only=("calm",),
        limit_every_s=1.0,
        estimators=("ar-kf", "ar"),
        limit_roll_pitch=True,
    )
    results = out["results"]
    assert isinstance(results, list)
    rows = {(r["method"], r["horizon_s"]): r for r in results}
    for method in ("ar-kf", "limit", "limit-rp"):
        row = rows[(method, 1.0)]
        per_seed = row["seed_rms_rad"]
        assert len(per_seed) == 2
        assert min(per_seed) <= row["rms_rad"] <= max(per_seed)
    # calm's heave shares no component with roll or pitch: reading it changes nothing.
    assert rows[("limit-rp", 1.0)]["seed_rms_rad"] == rows[("limit", 1.0)]["seed_rms_rad"]
    assert "seed by seed" in _table(out)
    # Coverage counts the predictions that carry a std, and the row says how many did.
    assert rows[("ar-kf", 1.0)]["std_fraction"] == 1.0
    assert rows[("ar", 1.0)]["std_fraction"] == 0.0
    assert rows[("ar", 1.0)]["coverage_90"] is None
