"""SAGA crossover (LCS-matched cuts, lengths that change) and one-point crossover."""

import numpy as np
import pytest

from sagabot.evolution.saga.crossover import (
    one_point_crossover,
    saga_crossover,
    saga_cut_scores,
    saga_cuts,
    tokenize,
)
from sagabot.evolution.saga.lcs import lcs_table_reference


def _bits(rng, length):
    return rng.integers(0, 2, length, dtype=np.uint8)


def test_tokens_read_msb_first_and_a_partial_token_never_equals_a_full_one():
    bits = np.array([0, 0, 0, 0, 0, 0, 0, 1, 0, 1], dtype=np.uint8)
    tokens = tokenize(bits, 8)
    assert tokens.tolist() == [(1 << 8) | 1, (1 << 2) | 1]
    assert tokenize(np.array([1, 0, 1]), 1).tolist() == [3, 2, 3]
    assert tokenize(np.zeros(0, dtype=np.uint8), 8).size == 0


def test_wide_tokens_compare_like_narrow_ones():
    rng = np.random.default_rng(0)
    bits = _bits(rng, 300)
    wide = tokenize(bits, 70)
    assert len(wide) == 5
    assert wide[0] == (1 << 70) | int("".join(map(str, bits[:70])), 2)
    assert wide[-1] == (1 << 20) | int("".join(map(str, bits[280:])), 2)


@pytest.mark.parametrize("token_bits", [1, 3, 8, 16, 70])
def test_children_lengths_add_up_to_the_parents(token_bits):
    rng = np.random.default_rng(token_bits)
    for _ in range(50):
        a, b = _bits(rng, rng.integers(0, 300)), _bits(rng, rng.integers(0, 300))
        c, d = saga_crossover(a, b, rng, token_bits=token_bits)
        assert len(c) + len(d) == len(a) + len(b)
        assert c.dtype == d.dtype == np.uint8


@pytest.mark.parametrize("token_bits", [1, 3, 8, 70])
def test_identical_parents_give_identical_children(token_bits):
    rng = np.random.default_rng(10 + token_bits)
    for length in (0, 1, 7, 8, 100, 1003):
        a = _bits(rng, length)
        for _ in range(10):
            i, j = saga_cuts(a, a.copy(), rng, token_bits=token_bits)
            assert i == j
            c, d = saga_crossover(a, a.copy(), rng, token_bits=token_bits)
            np.testing.assert_array_equal(c, a)
            np.testing.assert_array_equal(d, a)


def test_identical_parents_of_one_repeated_token_still_cut_alike():
    # Every cut in B gives an LCS sum of n - |i - j|, so only j = i is best.
    a = np.zeros(80, dtype=np.uint8)
    rng = np.random.default_rng(4)
    for _ in range(20):
        i, j = saga_cuts(a, a.copy(), rng)
        assert i == j


def test_cuts_fall_on_token_boundaries():
    rng = np.random.default_rng(5)
    for _ in range(200):
        a, b = _bits(rng, rng.integers(0, 100)), _bits(rng, rng.integers(0, 100))
        i, j = saga_cuts(a, b, rng, token_bits=8)
        assert i % 8 == 0 or i == len(a)
        assert j % 8 == 0 or j == len(b)


@pytest.mark.parametrize("token_bits", [1, 2, 4])
def test_cut_in_b_maximises_the_lcs_sum(token_bits):
    rng = np.random.default_rng(20 + token_bits)
    for _ in range(100):
        a = _bits(rng, rng.integers(0, 40))
        b = _bits(rng, rng.integers(0, 40))
        # Similar parents, as in a converged population, as well as unrelated ones.
        if rng.random() < 0.5:
            b = np.concatenate([a[: len(a) // 2], b[:5], a[len(a) // 2 :]])
        i, j = saga_cuts(a, b, rng, token_bits=token_bits)
        ta, tb = tokenize(a, token_bits), tokenize(b, token_bits)
        cut_a = -(-i // token_bits)
        brute = [
            lcs_table_reference(ta[:cut_a], tb[:k])[-1, -1]
            + lcs_table_reference(ta[cut_a:], tb[k:])[-1, -1]
            for k in range(len(tb) + 1)
        ]
        np.testing.assert_array_equal(saga_cut_scores(ta, tb, cut_a), brute)
        assert brute[-(-j // token_bits)] == max(brute)


def test_ties_in_the_lcs_sum_are_broken_uniformly():
    # No token of A occurs in B, so every cut in B scores 0.
    a = np.zeros(40, dtype=np.uint8)
    b = np.ones(40, dtype=np.uint8)
    rng = np.random.default_rng(6)
    cuts_b = [saga_cuts(a, b, rng)[1] for _ in range(3000)]
    counts = np.bincount(np.array(cuts_b) // 8, minlength=6)
    assert len(counts) == 6
    # Uniform over 6 boundaries: 500 each, s.d. ~20.
    assert np.all(np.abs(counts - 500) < 100)


def test_same_seed_gives_same_children():
    rng = np.random.default_rng(7)
    a, b = _bits(rng, 500), _bits(rng, 450)
    first = saga_crossover(a, b, np.random.default_rng(99))
    second = saga_crossover(a, b, np.random.default_rng(99))
    for x, y in zip(first, second, strict=True):
        np.testing.assert_array_equal(x, y)


def test_different_seeds_give_different_cuts():
    rng = np.random.default_rng(8)
    a, b = _bits(rng, 500), _bits(rng, 450)
    cuts = {saga_cuts(a, b, np.random.default_rng(seed)) for seed in range(20)}
    assert len(cuts) > 10


def test_parents_of_different_lengths_give_children_of_varying_lengths():
    rng = np.random.default_rng(9)
    a = _bits(rng, 400)
    b = np.concatenate([a[:200], _bits(rng, 64), a[200:]])
    lengths = {len(saga_crossover(a, b, rng)[0]) for _ in range(100)}
    # Cuts away from the 64 inserted bits line up exactly: the child keeps A's length or gains
    # all of them (cuts near the insertion can line up partway into it).
    assert {400, 464} <= lengths


def test_parents_are_left_alone():
    rng = np.random.default_rng(10)
    a, b = _bits(rng, 100), _bits(rng, 120)
    a0, b0 = a.copy(), b.copy()
    saga_crossover(a, b, rng)
    one_point_crossover(a, a0, rng)
    np.testing.assert_array_equal(a, a0)
    np.testing.assert_array_equal(b, b0)


def test_one_point_crossover_swaps_tails_at_one_cut():
    rng = np.random.default_rng(11)
    a, b = np.zeros(50, dtype=np.uint8), np.ones(50, dtype=np.uint8)
    for _ in range(50):
        c, d = one_point_crossover(a, b, rng)
        cut = int(np.count_nonzero(c == 0))
        np.testing.assert_array_equal(c, np.r_[a[:cut], b[cut:]])
        np.testing.assert_array_equal(d, np.r_[b[:cut], a[cut:]])


def test_bad_arguments_are_rejected():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="equal lengths"):
        one_point_crossover(np.zeros(3), np.zeros(4), rng)
    with pytest.raises(ValueError, match="only 0 and 1"):
        saga_crossover(np.array([0, 2]), np.zeros(3), rng)
    with pytest.raises(ValueError, match="1-D"):
        saga_crossover(np.zeros((2, 2)), np.zeros(3), rng)
    with pytest.raises(ValueError, match="token_bits"):
        saga_crossover(np.zeros(8), np.zeros(8), rng, token_bits=0)
