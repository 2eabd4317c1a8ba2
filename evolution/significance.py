"""Tests of a difference between two groups of populations, exact where the groups are small:
Fisher's exact test for two shares, the Wilcoxon-Mann-Whitney rank-sum test for two samples
of a measure (each population's one number), and McNemar's exact test for two shares of the same
populations measured two ways; all two-sided."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

#: Above this many ways to split the pooled sample, the rank-sum test uses the normal
#: approximation (with ties and continuity corrected) instead of counting every split.
EXACT_SPLITS = 200_000


def fisher_exact(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided p of Fisher's exact test that k1 of n1 and k2 of n2 come from one share: the
    probability, with the margins fixed, of a table no more likely than the one seen."""
    if not (0 <= k1 <= n1 and 0 <= k2 <= n2):
        raise ValueError(f"need 0 <= k <= n, got {k1} of {n1} and {k2} of {n2}")
    total, successes = n1 + n2, k1 + k2
    low, high = max(0, successes - n2), min(successes, n1)

    def probability(k: int) -> float:
        return math.comb(n1, k) * math.comb(n2, successes - k) / math.comb(total, successes)

    seen = probability(k1)
    p = sum(q for q in map(probability, range(low, high + 1)) if q <= seen * (1 + 1e-9))
    return min(1.0, p)


def mcnemar_exact(gained: int, lost: int) -> float:
    """Two-sided p of McNemar's exact test on paired yes/no outcomes, from the discordant pairs
    alone: ``gained`` pairs no under the first measure and yes under the second, ``lost`` the
    other way; the binomial test that either way is as likely."""
    if gained < 0 or lost < 0:
        raise ValueError(f"need counts of at least 0, got {gained} and {lost}")
    n = gained + lost
    tail = sum(math.comb(n, k) for k in range(min(gained, lost) + 1)) / 2**n
    return min(1.0, 2 * tail)


def rank_sum(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided p of the Wilcoxon-Mann-Whitney test that ``a`` and ``b`` come from one
    distribution: exact (every split of the pooled ranks, ties given their mean rank) where
    there are at most EXACT_SPLITS splits, else the normal approximation."""
    if not a or not b:
        raise ValueError("the rank-sum test needs a value in each group")
    pooled = list(a) + list(b)
    ranks = _ranks(pooled)
    n1, n = len(a), len(pooled)
    observed = sum(ranks[:n1])
    expected = n1 * (n + 1) / 2
    if math.comb(n, n1) <= EXACT_SPLITS:
        far = abs(observed - expected) - 1e-9
        splits = [sum(c) for c in itertools.combinations(ranks, n1)]
        return sum(abs(s - expected) >= far for s in splits) / len(splits)
    counts: dict[float, int] = {}
    for r in ranks:
        counts[r] = counts.get(r, 0) + 1
    ties = sum(t**3 - t for t in counts.values())
    n2 = n - n1
    variance = n1 * n2 / 12 * ((n + 1) - ties / (n * (n - 1)))
    if variance <= 0:
        return 1.0
    z = max(0.0, abs(observed - expected) - 0.5) / math.sqrt(variance)
    return math.erfc(z / math.sqrt(2))


def _ranks(values: list[float]) -> list[float]:
    """1-based ranks, ties given the mean of the ranks they span."""
    order = sorted(range(len(values)), key=lambda i: values[i])
    ranks = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return ranks
