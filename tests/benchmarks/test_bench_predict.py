"""bench predict: variant rows from [waves] overrides, measured beside the defaults."""

from __future__ import annotations

import pytest

from benchmarks.bench_predict import parse_variant, run


def test_a_variant_parses_into_typed_waves_overrides() -> None:
    label, method, kw = parse_variant("old=lsq-kf:ar_kf_order=32,ar_kf_forward_backward=false,ar_kf_dt_s=0.2")
    assert (label, method) == ("old", "lsq-kf")
    assert kw == {"ar_kf_order": 32, "ar_kf_forward_backward": False, "ar_kf_dt_s": 0.2}
    assert parse_variant("plain=ar")[2] == {}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("old", "LABEL=METHOD"),
        ("old=nope", "LABEL=METHOD"),
        ("old=ar:no_such_key=1", "not key=value"),
        ("old=ar:ar_kf_forward_backward=maybe", "true or false"),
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
        variants=(parse_variant("short=ar-kf:ar_kf_order=4"),),
    )
    results = out["results"]
    assert isinstance(results, list)
    rms = {r["method"]: r["rms_rad"] for r in results if r["horizon_s"] == 1.0}
    assert {"lsq-kf", "ar-kf", "short", "limit"} <= set(rms)
    assert rms["short"] != rms["ar-kf"]  # AR(4) instead of the order the 14 s window allows
