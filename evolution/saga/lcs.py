"""Longest-common-subsequence lengths of one sequence against every prefix of another.

SAGA crossover needs, for a cut in parent A, the LCS of A's prefix with every prefix of B (and
of A's suffix with every suffix of B). That is the last row of the classic LCS table, which
``lcs_row`` computes bit-parallel (Allison & Dix 1986; Hyyrö 2004, Crochemore et al. 2001):
column j of the row is bit j of one big integer, and each symbol of A updates every column at
once with a handful of Python big-int operations, O(n * m / 64) word operations in all.
``lcs_table_reference`` is the plain dynamic programme it is tested against.
"""

from __future__ import annotations

import numpy as np


def lcs_row(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """LCS lengths of the whole of ``a`` against every prefix of ``b``.

    Args:
      a: (n,) token sequence; tokens are compared for equality only (non-negative ints, say).
      b: (m,) token sequence of the same kind.

    Returns:
      (m + 1,) int64 array L with L[j] = LCS length of ``a`` and ``b[:j]``; L[0] = 0 and
      L[m] = LCS length of ``a`` and ``b``. Equal to ``lcs_table_reference(a, b)[-1]``.
    """
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim != 1 or b.ndim != 1:
        raise ValueError(f"a and b must be 1-D, got shapes {a.shape} and {b.shape}")
    m = len(b)
    match: dict[object, int] = {}
    bit = 1
    for token in b.tolist():
        match[token] = match.get(token, 0) | bit
        bit <<= 1
    # Bit j of v is 0 exactly where the table row steps up between columns j and j + 1, so
    # the row is a running count of zero bits. Carries in the addition run towards higher
    # columns only, which is why the low j bits alone give the LCS against b[:j], and why bits
    # that carry out above m can be masked off once at the end.
    full = (1 << m) - 1
    v = full
    get = match.get
    for token in a.tolist():
        u = v & get(token, 0)
        v = (v + u) | (v - u)
    v &= full
    ones = np.unpackbits(
        np.frombuffer(v.to_bytes((m + 7) // 8, "little"), dtype=np.uint8),
        count=m,
        bitorder="little",
    )
    row = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(1 - ones.astype(np.int64), out=row[1:])
    return row


def lcs_table_reference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The full LCS table by the textbook O(n * m) dynamic programme; for tests and timing.

    Args:
      a: (n,) token sequence.
      b: (m,) token sequence.

    Returns:
      (n + 1, m + 1) int64 array T with T[i, j] = LCS length of ``a[:i]`` and ``b[:j]``.
    """
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim != 1 or b.ndim != 1:
        raise ValueError(f"a and b must be 1-D, got shapes {a.shape} and {b.shape}")
    a_list, b_list = a.tolist(), b.tolist()
    table = [[0] * (len(b_list) + 1) for _ in range(len(a_list) + 1)]
    for i, x in enumerate(a_list, start=1):
        for j, y in enumerate(b_list, start=1):
            if x == y:
                table[i][j] = table[i - 1][j - 1] + 1
            else:
                table[i][j] = max(table[i - 1][j], table[i][j - 1])
    return np.array(table, dtype=np.int64)
