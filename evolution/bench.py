"""Timing of SAGA crossover, against the plain LCS dynamic programme it replaces."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from sagabot.evolution.saga.crossover import saga_crossover, tokenize
from sagabot.evolution.saga.lcs import lcs_table_reference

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


@dataclasses.dataclass(frozen=True)
class EvaluationBench:
    """Evaluation of one generation against the physics alone, on the same batch."""

    robots: int
    physics_seconds: float
    evaluation_seconds: float

    @property
    def ratio(self) -> float:
        """Evaluation throughput as a fraction of physics-only throughput."""
        return self.physics_seconds / self.evaluation_seconds


def bench_evaluation(
    population: int = 60, *, rounds: int = 5, seed: int = 0, steps: int = 100
) -> EvaluationBench:
    """Median seconds of one generation's evaluation (sensing, networks, physics, scores) and of
    the same batch's physics alone under random motors, rounds interleaved."""
    from sagabot.evolution.controller.genotype import random_genotype
    from sagabot.evolution.evaluate import TrialParams, draw_trials, evaluate
    from sagabot.hal.sim import SimBackend

    rng = np.random.default_rng(seed)
    genotypes = [random_genotype(rng) for _ in range(population)]
    conditions = TrialParams(steps=steps)
    draws = draw_trials(rng, population, conditions)
    n = population * conditions.trials
    motors = rng.uniform(-1, 1, (steps, n, 2))
    with SimBackend(n) as robots:

        def physics() -> None:
            robots.reset(draws.poses.reshape(n, 3), seeds=draws.seeds.reshape(n))
            for command in motors:
                robots.drive(command)
                robots.step()

        def evaluation() -> None:
            evaluate(genotypes, draws, steps=steps, backend=robots)

        evaluation()  # warm-up
        times: dict[str, list[float]] = {"physics": [], "evaluation": []}
        for _ in range(rounds):
            for name, run in (("physics", physics), ("evaluation", evaluation)):
                start = time.perf_counter()
                run()
                times[name].append(time.perf_counter() - start)
    return EvaluationBench(
        robots=n,
        physics_seconds=float(np.median(times["physics"])),
        evaluation_seconds=float(np.median(times["evaluation"])),
    )
