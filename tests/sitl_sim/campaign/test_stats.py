import pytest

from sitl_sim.campaign.stats import paired_comparison, wilson_interval


def test_wilson_interval_known_values() -> None:
    low, high = wilson_interval(0, 100)  # type: ignore[misc]
    assert low == 0.0
    assert high == pytest.approx(0.0370, abs=1e-4)  # "0 of 100" still allows 3.7 %
    low, high = wilson_interval(50, 100)  # type: ignore[misc]
    assert (low, high) == pytest.approx((0.4038, 0.5962), abs=1e-4)
    assert wilson_interval(0, 0) is None


@pytest.mark.parametrize(("k", "n", "conf"), [(-1, 5, 0.95), (6, 5, 0.95), (1, 5, 1.0)])
def test_wilson_interval_rejects_bad_input(k: int, n: int, conf: float) -> None:
    with pytest.raises(ValueError, match=r"must|need"):
        wilson_interval(k, n, conf)


def test_paired_comparison_without_discordant_seeds_has_p_one() -> None:
    c = paired_comparison("a", "b", "x", {1: True, 2: False}, {1: True, 2: False, 3: True})
    assert (c.pairs, c.both, c.neither, c.a_only, c.b_only, c.p_value) == (2, 1, 1, 0, 0, 1.0)


def test_paired_comparison_is_symmetric_in_its_p_value() -> None:
    a = {s: s < 6 for s in range(10)}
    b = {s: s < 2 for s in range(10)}
    ab, ba = paired_comparison("a", "b", "x", a, b), paired_comparison("b", "a", "x", b, a)
    assert (ab.a_only, ab.b_only) == (ba.b_only, ba.a_only) == (4, 0)
    assert ab.p_value == pytest.approx(ba.p_value) == pytest.approx(2 * 0.5**4)
