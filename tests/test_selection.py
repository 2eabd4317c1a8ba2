"""Linear rank selection: probabilities, ties, and the draws that follow them."""

import numpy as np
import pytest

from sagabot.evolution.saga.selection import rank_weights, select_parents


def test_best_is_pressure_times_as_likely_as_the_median():
    fitness = np.random.default_rng(0).normal(size=11)
    order = np.argsort(fitness)
    for pressure in (1.0, 1.5, 2.0):
        w = rank_weights(fitness, pressure=pressure)
        assert w[order[-1]] / w[order[5]] == pytest.approx(pressure)


def test_weights_are_a_distribution_rising_with_fitness():
    fitness = np.random.default_rng(1).normal(size=30)
    w = rank_weights(fitness)
    assert w.sum() == pytest.approx(1.0)
    assert np.all(w >= 0)
    assert np.all(np.diff(w[np.argsort(fitness)]) > 0)


def test_worst_never_breeds_at_pressure_two():
    w = rank_weights(np.arange(10.0), pressure=2.0)
    assert w[0] == pytest.approx(0.0)


def test_equal_fitness_gives_uniform_weights():
    np.testing.assert_allclose(rank_weights(np.full(7, 3.5)), np.full(7, 1 / 7))
    np.testing.assert_allclose(rank_weights(np.array([4.0])), [1.0])


def test_tied_fitnesses_share_the_average_rank():
    w = rank_weights(np.array([1.0, 5.0, 5.0, 9.0, 5.0]))
    assert w[1] == pytest.approx(w[2]) == pytest.approx(w[4])
    # Ranks 1, 2 and 3 averaged give the median rank, so the tied ones sit at 1 / N.
    assert w[1] == pytest.approx(1 / 5)
    assert w[0] < w[1] < w[3]


def test_empirical_frequencies_match_the_weights():
    rng = np.random.default_rng(2)
    fitness = rng.normal(size=10)
    w = rank_weights(fitness)
    pairs = select_parents(fitness, 100_000, rng)
    assert pairs.shape == (100_000, 2) and pairs.dtype == np.int64
    freq = np.bincount(pairs.ravel(), minlength=10) / pairs.size
    # 200k draws: the s.d. of each frequency is at most ~0.0011.
    np.testing.assert_allclose(freq, w, atol=0.005)


def test_same_seed_gives_same_parents():
    fitness = np.arange(20.0)
    first = select_parents(fitness, 50, np.random.default_rng(3))
    second = select_parents(fitness, 50, np.random.default_rng(3))
    np.testing.assert_array_equal(first, second)


def test_bad_arguments_are_rejected():
    with pytest.raises(ValueError, match="pressure"):
        rank_weights(np.arange(3.0), pressure=2.5)
    with pytest.raises(ValueError, match="shape"):
        rank_weights(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        rank_weights(np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="n_pairs"):
        select_parents(np.arange(3.0), -1, np.random.default_rng(0))
