"""Fisher's exact test and the rank-sum test, against values worked out by hand."""

import math

import pytest

from sagabot.evolution.significance import fisher_exact, rank_sum


def test_fisher_exact_sums_the_tables_no_more_likely_than_the_one_seen():
    # 7 of 8 against 1 of 8: the tables 8-0, 7-1, 1-7, 0-8 of C(16, 8) = 12870.
    assert fisher_exact(7, 8, 1, 8) == pytest.approx(2 * (64 + 1) / 12870)
    assert fisher_exact(4, 8, 4, 8) == pytest.approx(1.0)
    assert fisher_exact(0, 8, 0, 8) == 1.0
    # 3 of 3 against 0 of 3: 2 tables of C(6, 3) = 20.
    assert fisher_exact(3, 3, 0, 3) == pytest.approx(2 / 20)
    with pytest.raises(ValueError, match="need 0 <= k <= n"):
        fisher_exact(9, 8, 0, 8)


def test_rank_sum_is_exact_for_small_groups_and_gives_ties_their_mean_rank():
    # Complete separation of 3 and 3: 2 of the 20 splits are as far from the middle.
    assert rank_sum([1, 2, 3], [4, 5, 6]) == pytest.approx(2 / 20)
    assert rank_sum([4, 5, 6], [1, 2, 3]) == pytest.approx(2 / 20)
    assert rank_sum([1, 1, 1], [1, 1, 1]) == pytest.approx(1.0)
    assert rank_sum(list(range(8)), [x + 100 for x in range(8)]) == pytest.approx(2 / 12870)


def test_rank_sum_uses_the_normal_approximation_for_large_groups():
    """30 and 30 (C(60, 30) splits, too many to count): b is a shifted by 10, so values 10 to
    29 are tied pairs, each pair sharing the mean of its two ranks; p is the normal z's."""
    a = [float(x) for x in range(30)]
    b = [x + 10.0 for x in a]
    p = rank_sum(a, b)
    ranks_a = sum(range(1, 11)) + sum(11.5 + 2 * i for i in range(20))
    expected = 30 * 61 / 2
    ties = 20 * (2**3 - 2)
    variance = 30 * 30 / 12 * (61 - ties / (60 * 59))
    z = (abs(ranks_a - expected) - 0.5) / math.sqrt(variance)
    assert p == pytest.approx(math.erfc(z / math.sqrt(2)))
    assert p < 0.05 and rank_sum(b, a) == pytest.approx(p)
    assert rank_sum(a, a) > 0.9


def test_mcnemar_exact_is_the_binomial_test_on_the_pairs_that_changed():
    from sagabot.evolution.significance import mcnemar_exact

    # Worked by hand: 6 of 6 changed one way, 2 / 2**6; 5 against 1, 2 (1 + 6) / 2**6.
    assert mcnemar_exact(6, 0) == pytest.approx(2 / 64)
    assert mcnemar_exact(1, 5) == pytest.approx(14 / 64)
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(0, 0) == 1.0  # nothing changed: nothing to tell
    with pytest.raises(ValueError, match="at least 0"):
        mcnemar_exact(-1, 2)
