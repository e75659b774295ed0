"""Error bars of a campaign: Wilson intervals on shares and exact paired tests between methods.

A share k/n of landings is reported with its 95 % Wilson score interval (``scipy.stats.binomtest``'s
``proportion_ci(method="wilson")``): unlike the normal approximation it stays inside [0, 1] and is
honest at 0/n and n/n (0 failures in 100 landings still allows about 3.7 %).

Methods are flown on the same seeds (:mod:`sitl_sim.campaign.grid`), so two methods are compared
pair by pair: for a yes/no criterion (e.g. "touched the pad within 10°") only the discordant seeds
count, b where method A succeeded and B did not, c the reverse. Under "no difference" b is
Binomial(b + c, 1/2); the two-sided exact p-value of that (the exact McNemar test, i.e. a sign test on
the pairs) says how surprising the split is. Seeds flown by only one of the two methods, and worker
errors, are left out of the pairing.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from scipy.stats import binomtest

__all__ = ["CONFIDENCE", "PairedComparison", "paired_comparison", "wilson_interval"]

CONFIDENCE = 0.95


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float] | None:
    """The Wilson score interval (low, high) of the share ``successes`` / ``n``; None when n is 0."""
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes} of {n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if n == 0:
        return None
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return (max(0.0, float(ci.low)), min(1.0, float(ci.high)))


@dataclass(frozen=True, kw_only=True)
class PairedComparison:
    """Method ``a`` against method ``b`` on the ``pairs`` seeds both flew, for one criterion.

    ``a_only``: seeds where only ``a`` met it; ``b_only``: only ``b``; ``both``/``neither`` the
    concordant ones; ``p_value``: two-sided exact McNemar (1.0 when no seed is discordant).
    """

    a: str
    b: str
    criterion: str
    pairs: int
    both: int
    a_only: int
    b_only: int
    neither: int
    p_value: float

    def to_json(self) -> dict[str, object]:
        return {
            "a": self.a,
            "b": self.b,
            "criterion": self.criterion,
            "pairs": self.pairs,
            "both": self.both,
            "a_only": self.a_only,
            "b_only": self.b_only,
            "neither": self.neither,
            "p_value": self.p_value,
        }


def paired_comparison(
    a: str,
    b: str,
    criterion: str,
    outcomes_a: Mapping[int, bool],
    outcomes_b: Mapping[int, bool],
) -> PairedComparison:
    """Compare two methods' yes/no ``outcomes`` keyed by seed on the seeds both have."""
    seeds = sorted(set(outcomes_a) & set(outcomes_b))
    both = sum(1 for s in seeds if outcomes_a[s] and outcomes_b[s])
    a_only = sum(1 for s in seeds if outcomes_a[s] and not outcomes_b[s])
    b_only = sum(1 for s in seeds if outcomes_b[s] and not outcomes_a[s])
    discordant = a_only + b_only
    p = float(binomtest(a_only, discordant, 0.5).pvalue) if discordant else 1.0
    return PairedComparison(
        a=a,
        b=b,
        criterion=criterion,
        pairs=len(seeds),
        both=both,
        a_only=a_only,
        b_only=b_only,
        neither=len(seeds) - both - a_only - b_only,
        p_value=min(p, 1.0),
    )


def all_pairs(
    methods: Sequence[str],
    criteria: Mapping[str, Callable[[object], bool]],
    by_method: Mapping[str, Mapping[int, object]],
) -> list[PairedComparison]:
    """Every pair of ``methods`` (in order) under every criterion; ``by_method[m][seed]`` is the record
    a criterion reads."""
    out: list[PairedComparison] = []
    for i, a in enumerate(methods):
        for b in methods[i + 1 :]:
            for name, met in criteria.items():
                oa = {s: met(r) for s, r in by_method[a].items()}
                ob = {s: met(r) for s, r in by_method[b].items()}
                out.append(paired_comparison(a, b, name, oa, ob))
    return out
