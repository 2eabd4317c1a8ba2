"""Point mutation: independent bit flips at a per-genotype rate."""

import numpy as np
import pytest

from sagabot.evolution.saga.mutation import mutate_bits, per_genotype_rate


def test_mean_number_of_flips_is_rate_times_length():
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2, 1000, dtype=np.uint8)
    rate = 0.01
    flips = [np.count_nonzero(mutate_bits(bits, rng, rate=rate) != bits) for _ in range(2000)]
    # Binomial(1000, 0.01) has mean 10, s.d. ~3.1; the mean of 2000 draws has s.d. ~0.07.
    assert np.mean(flips) == pytest.approx(rate * len(bits), abs=0.4)


def test_mutation_leaves_the_input_alone_and_returns_bits():
    rng = np.random.default_rng(1)
    bits = rng.integers(0, 2, 500, dtype=np.uint8)
    before = bits.copy()
    child = mutate_bits(bits, rng, rate=0.5)
    np.testing.assert_array_equal(bits, before)
    assert child is not bits and child.dtype == np.uint8 and set(np.unique(child)) <= {0, 1}


def test_rate_zero_copies_and_rate_one_inverts():
    rng = np.random.default_rng(2)
    bits = rng.integers(0, 2, 100, dtype=np.uint8)
    np.testing.assert_array_equal(mutate_bits(bits, rng, rate=0.0), bits)
    np.testing.assert_array_equal(mutate_bits(bits, rng, rate=1.0), 1 - bits)


def test_same_seed_gives_same_mutant():
    bits = np.zeros(300, dtype=np.uint8)
    first = mutate_bits(bits, np.random.default_rng(7), rate=0.05)
    second = mutate_bits(bits, np.random.default_rng(7), rate=0.05)
    np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize("length", [1, 10, 1000, 4321])
def test_per_genotype_rate_flips_about_one_bit_whatever_the_length(length):
    assert per_genotype_rate(length) * length == pytest.approx(1.0)
    assert per_genotype_rate(length, 2.0) * length == pytest.approx(min(2.0, length))


def test_per_genotype_rate_of_an_empty_genotype_is_zero():
    assert per_genotype_rate(0) == 0.0


def test_bad_arguments_are_rejected():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="rate"):
        mutate_bits(np.zeros(4), rng, rate=1.5)
    with pytest.raises(ValueError, match="1-D"):
        mutate_bits(np.zeros((2, 2)), rng, rate=0.1)
    with pytest.raises(ValueError, match="length"):
        per_genotype_rate(-1)
