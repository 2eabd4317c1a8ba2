"""Timing of SAGA crossover, against the plain LCS dynamic programme it replaces."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from evolution.crossover import saga_crossover, tokenize
from evolution.lcs import lcs_table_reference

BENCH_TOKEN_BITS = (1, 4, 8, 16)
BENCH_LENGTH = 1000
BENCH_CROSSOVERS = 200
# The reference is pure-Python O(n * m); a few runs at one token size make the comparison.
REFERENCE_TOKEN_BITS = 8
REFERENCE_RUNS = 3


def _median_ms(run: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def bench_crossover(
    n: int = BENCH_CROSSOVERS,
    length: int = BENCH_LENGTH,
    token_bits: tuple[int, ...] = BENCH_TOKEN_BITS,
    seed: int = 0,
    *,
    reference_token_bits: int = REFERENCE_TOKEN_BITS,
    reference_runs: int = REFERENCE_RUNS,
) -> dict:
    """Median wall time of one SAGA crossover of two random ``length``-bit parents.

    Args:
      n: crossovers timed per token size.
      length: bits in each parent.
      token_bits: token sizes to time.
      seed: seeds the parents and the crossovers.
      reference_token_bits: token size at which to time the reference DP.
      reference_runs: runs of the reference DP (it is slow).

    Returns:
      ``{"length": length, "crossover_ms": {k: median ms for k in token_bits},
      "reference_ms": median ms of ``lcs_table_reference`` over the parents' tokens,
      "reference_token_bits": reference_token_bits}``. The reference fills the same n * m
      cells as the two LCS rows of one crossover do, so it is the crossover's cost without
      the bit-parallel algorithm.
    """
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 2, length, dtype=np.uint8)
    b = rng.integers(0, 2, length, dtype=np.uint8)
    crossover_ms = {
        k: _median_ms(lambda k=k: saga_crossover(a, b, rng, token_bits=k), n) for k in token_bits
    }
    a_tokens = tokenize(a, reference_token_bits)
    b_tokens = tokenize(b, reference_token_bits)
    reference_ms = _median_ms(lambda: lcs_table_reference(a_tokens, b_tokens), reference_runs)
    return {
        "length": length,
        "crossover_ms": crossover_ms,
        "reference_ms": reference_ms,
        "reference_token_bits": reference_token_bits,
    }
