"""One SAGA generation: elitism, population size, length bounds, determinism."""

import numpy as np
import pytest

from sagabot.evolution.controller.genotype import random_genotype
from sagabot.evolution.saga.generation import SagaParams, generation_stats, next_generation


@pytest.fixture
def population():
    rng = np.random.default_rng(0)
    return [random_genotype(rng) for _ in range(9)]


def test_the_best_is_carried_over_unchanged_and_the_size_kept(population):
    fitness = np.arange(9.0)
    children = next_generation(
        population, fitness, np.random.default_rng(1), SagaParams(population=9)
    )
    assert len(children) == 9
    assert children[0] == population[8]


def test_children_stay_within_the_length_bounds(population):
    params = SagaParams(population=9, min_bits=990, max_bits=1010)
    rng = np.random.default_rng(2)
    for _ in range(10):
        population = next_generation(population, rng.random(9), rng, params)
        assert all(990 <= len(g) <= 1010 for g in population)


def test_a_generation_is_a_function_of_its_generator(population):
    fitness = np.linspace(0, 1, 9)
    a = next_generation(population, fitness, np.random.default_rng(3), SagaParams(population=9))
    b = next_generation(population, fitness, np.random.default_rng(3), SagaParams(population=9))
    assert a == b


def test_statistics_describe_the_generation(population):
    stats = generation_stats(4, population, np.arange(9.0))
    assert (stats.generation, stats.best, stats.worst, stats.mean) == (4, 8.0, 0.0, 4.0)
    assert stats.length_min == stats.length_max == 1000
    assert 1 <= stats.hidden_mean <= 2


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"token_bits": 0}, "token_bits"),
        ({"eye_flips": 20}, "eye_flips"),
        ({"flips_per_genotype": -1}, "flips_per_genotype"),
        ({"population": 1}, "population"),
        ({"pressure": 3}, "pressure"),
    ],
)
def test_bad_parameters_are_refused(kwargs, word):
    with pytest.raises(ValueError, match=word):
        SagaParams(**kwargs)
