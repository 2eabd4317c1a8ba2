"""Executors: the same scores whatever runs the evaluation."""

import numpy as np
import pytest

from evolution.evaluate import TrialConditions, draw_trials
from evolution.executor import LocalExecutor
from evolution.genotype import random_genotype
from evolution.network import NetworkParams


def test_scores_are_identical_for_any_worker_count():
    rng = np.random.default_rng(0)
    population = [random_genotype(rng) for _ in range(5)]
    draws = draw_trials(rng, 5, TrialConditions(trials=2, steps=15))
    options = {"steps": 15, "params": NetworkParams(), "score_kwargs": {}}
    results = []
    for workers in (1, 2, 3):
        with LocalExecutor(workers) as executor:
            results.append(executor.evaluate(population, draws, **options))
    np.testing.assert_array_equal(results[0], results[1])
    np.testing.assert_array_equal(results[0], results[2])


@pytest.mark.parametrize("workers", [-1, 1.5, True])
def test_bad_worker_counts_are_refused(workers):
    with pytest.raises(ValueError, match="workers"):
        LocalExecutor(workers)
