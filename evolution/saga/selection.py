"""Linear rank selection of parents, the Sussex habit for SAGA.

Breeding probability depends on a genotype's rank in the population, not on its raw fitness,
so selection pressure stays the same as fitnesses spread or bunch up over the run (and noisy
fitness is less able to let one lucky genotype take over).

With N genotypes ranked r = 0 (worst) .. N - 1 (best), genotype i is picked with probability

    p_i = (1 / N) * (2 - s + 2 (s - 1) r_i / (N - 1)),

a straight line in r through 1/N at the median rank (N - 1) / 2, rising to s / N for the best
and falling to (2 - s) / N for the worst. So best / median = s, the selection ``pressure``; s
must lie in [1, 2] for the worst to keep a non-negative chance (s = 2: the worst never breeds;
s = 1: uniform). Tied fitnesses share the average of their ranks, hence equal probability.
"""

from __future__ import annotations

import numpy as np

# The best about twice as likely to breed as the median.
PRESSURE = 2.0


def _average_ranks(fitness: np.ndarray) -> np.ndarray:
    _, inverse, counts = np.unique(fitness, return_inverse=True, return_counts=True)
    first = np.cumsum(counts) - counts
    return (first + (counts - 1) / 2.0)[inverse]


def rank_weights(fitness: np.ndarray, *, pressure: float = PRESSURE) -> np.ndarray:
    """Probability that each genotype is picked as a parent, by linear ranking.

    Args:
      fitness: (N,) finite fitnesses, higher is better, N >= 1.
      pressure: best-to-median probability ratio, in [1, 2].

    Returns:
      (N,) float64 probabilities summing to 1 (see the module docstring for the formula).
    """
    fitness = np.asarray(fitness, dtype=np.float64)
    if fitness.ndim != 1 or fitness.size == 0:
        raise ValueError(f"fitness must have shape (N,) with N >= 1, got {fitness.shape}")
    if not np.all(np.isfinite(fitness)):
        raise ValueError("fitness must be finite, got NaN or infinity")
    if not 1.0 <= pressure <= 2.0:
        raise ValueError(f"pressure must be in [1, 2], got {pressure}")
    n = fitness.size
    if n == 1:
        return np.ones(1)
    ranks = _average_ranks(fitness)
    weights = (2.0 - pressure + 2.0 * (pressure - 1.0) * ranks / (n - 1)) / n
    # The formula sums to 1 exactly; renormalising only removes rounding, which
    # Generator.choice is strict about.
    return weights / weights.sum()


def select_parents(
    fitness: np.ndarray,
    n_pairs: int,
    rng: np.random.Generator,
    *,
    pressure: float = PRESSURE,
) -> np.ndarray:
    """Draw ``n_pairs`` pairs of parents with replacement, by ``rank_weights``.

    Both members of a pair are drawn independently, so a genotype may be paired with itself.

    Args:
      fitness: (N,) finite fitnesses, higher is better.
      n_pairs: pairs wanted, >= 0.
      rng: the only source of randomness.
      pressure: best-to-median probability ratio, in [1, 2].

    Returns:
      (n_pairs, 2) int64 indices into ``fitness``.
    """
    if n_pairs < 0:
        raise ValueError(f"n_pairs must be >= 0, got {n_pairs}")
    weights = rank_weights(fitness, pressure=pressure)
    return rng.choice(weights.size, size=(n_pairs, 2), p=weights).astype(np.int64)
