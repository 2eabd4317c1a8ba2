"""The bit-parallel LCS row against the textbook dynamic programme."""

import numpy as np
import pytest

from sagabot.evolution.saga.lcs import lcs_row, lcs_table_reference


def test_reference_gives_the_textbook_answer():
    a = np.array([ord(c) for c in "ABCBDAB"])
    b = np.array([ord(c) for c in "BDCABA"])
    table = lcs_table_reference(a, b)
    assert table.shape == (8, 7)
    assert table[-1, -1] == 4
    assert table[0].sum() == 0 and table[:, 0].sum() == 0


def _random_case(rng, max_length):
    alphabet = int(rng.choice([1, 2, 3, 4, 8, 16, 64, 256]))
    a = rng.integers(0, alphabet, rng.integers(0, max_length + 1))
    b = rng.integers(0, alphabet, rng.integers(0, max_length + 1))
    return a, b


def test_row_equals_reference_last_row_on_random_sequences():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        a, b = _random_case(rng, 60)
        np.testing.assert_array_equal(lcs_row(a, b), lcs_table_reference(a, b)[-1])


def test_row_equals_reference_beyond_one_machine_word():
    rng = np.random.default_rng(2)
    for _ in range(20):
        a, b = _random_case(rng, 200)
        np.testing.assert_array_equal(lcs_row(a, b), lcs_table_reference(a, b)[-1])


def test_row_of_identical_sequences_counts_up_to_their_length():
    rng = np.random.default_rng(3)
    for alphabet in (1, 2, 256):
        a = rng.integers(0, alphabet, 50)
        np.testing.assert_array_equal(lcs_row(a, a.copy()), np.arange(51))


@pytest.mark.parametrize(("n", "m"), [(0, 0), (0, 5), (5, 0)])
def test_row_with_an_empty_sequence_is_all_zero(n, m):
    row = lcs_row(np.ones(n, dtype=np.int64), np.ones(m, dtype=np.int64))
    np.testing.assert_array_equal(row, np.zeros(m + 1))


def test_row_of_disjoint_alphabets_is_all_zero():
    np.testing.assert_array_equal(lcs_row(np.zeros(30), np.ones(40)), np.zeros(41))


def test_row_rejects_non_1d_input():
    with pytest.raises(ValueError, match="1-D"):
        lcs_row(np.zeros((2, 2)), np.zeros(3))
