"""Evaluation: E of trials run through the HAL, the worst of 8, and what the draws decide."""

import numpy as np
import pytest

from sagabot.evolution.controller.genotype import EYE_BITS, Genotype, random_genotype
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.executors.local import LocalExecutor
from sagabot.evolution.task import FitnessParams, Task, TrialDraws, TrialParams


def draw_trials(rng, individuals, trials):
    return Task(trials).draw(rng, individuals)


#: 12 unit markers and nothing else: a network without links, which never drives the wheels.
STILL = Genotype(
    eyes=np.zeros(EYE_BITS, np.uint8), network=np.unpackbits(np.full(12, 240, np.uint8))
)


def fixed_draws(poses, trials=2):
    poses = np.asarray(poses, dtype=float)
    p = len(poses)
    return TrialDraws(
        poses=np.repeat(poses[:, None], trials, axis=1),
        wall_heights=np.full((p, trials), 15.0),
        seeds=np.arange(p * trials).reshape(p, trials),
    )


def test_staying_put_at_the_centre_scores_about_100():
    scores = evaluate([STILL], fixed_draws([(0.0, 0.0, 0.0)]))
    assert scores.shape == (1, 2)
    assert (scores > 99).all()


def test_staying_pinned_at_the_wall_scores_about_nothing():
    scores = evaluate([STILL], fixed_draws([(18.0, 0.0, 0.0)]))
    assert (scores < 1e-3).all()


def test_scores_do_not_depend_on_how_the_population_is_split():
    rng = np.random.default_rng(0)
    population = [random_genotype(rng) for _ in range(6)]
    task = Task(TrialParams(trials=3, steps=30))
    draws = task.draw(rng, 6)
    whole = evaluate(population, draws, task=task)
    parts = np.concatenate(
        [evaluate(population[i : i + 2], draws.chunk(i, i + 2), task=task) for i in (0, 2, 4)]
    )
    np.testing.assert_array_equal(whole, parts)


def test_the_fitness_given_scores_the_trials_here_and_in_pool_workers():
    rng = np.random.default_rng(2)
    population = [random_genotype(rng) for _ in range(3)]
    trials = TrialParams(trials=2, steps=15)
    draws = Task(trials).draw(rng, 3)
    s4 = Task(trials, FitnessParams(s=4.0))
    expected = evaluate(population, draws, task=s4)
    assert not np.allclose(expected, evaluate(population, draws, task=Task(trials)))
    options = {"task": s4, "params": NetworkParams()}
    for workers in (1, 2):
        with LocalExecutor(workers) as executor:
            np.testing.assert_array_equal(executor.evaluate(population, draws, **options), expected)


def test_varying_height_draws_come_from_the_range_and_fixed_ones_are_fixed():
    rng = np.random.default_rng(1)
    varying = draw_trials(rng, 50, TrialParams(wall_height=None))
    assert varying.wall_heights.shape == (50, 8)
    assert varying.wall_heights.min() >= 5 and varying.wall_heights.max() <= 40
    assert varying.wall_heights.std() > 5
    assert (draw_trials(rng, 3, TrialParams()).wall_heights == 15).all()


def test_genotype_count_must_match_the_draws():
    with pytest.raises(ValueError, match="2 genotypes but draws for 1"):
        evaluate([STILL, STILL], fixed_draws([(0.0, 0.0, 0.0)]))
