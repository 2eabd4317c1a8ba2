"""Variants of one controller (a link or unit removed, inputs silenced, another wall height) run
side by side as one batch of robots, on common random numbers: every variant meets the same trial
starts and the same noise (robot and network) as the original, so that a difference in score is
the variant's, not the dice's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from sagabot.evolution.config import ExperimentConfig
from sagabot.evolution.controller.batch import from_networks
from sagabot.evolution.controller.genotype import Eyes
from sagabot.evolution.controller.network import N_INPUTS, Network, NetworkParams
from sagabot.evolution.task import Task, TrialDraws, TrialParams
from sagabot.evolution.trial import TrialTrace, run_trial
from sagabot.hal.sim import SimBackend
from sagabot.model.params import WorldParams

#: Resamples of the bootstrap intervals, and their fixed seed (the intervals are reproducible).
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 1993
#: The intervals' coverage, and the fewest trials a percentile bootstrap gets one from (below,
#: it covers far less than it says).
INTERVAL = 0.95
MIN_INTERVAL_TRIALS = 8


@dataclasses.dataclass(frozen=True)
class Variant:
    """A controller to score: eyes, network, and the input units held silent (8,) bool."""

    name: str
    eyes: Eyes
    network: Network
    silenced: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_INPUTS, dtype=bool))


@dataclasses.dataclass(frozen=True)
class Score:
    """A variant's trial scores E and its fitness: the worst of them, and their mean."""

    scores: np.ndarray

    @property
    def worst(self) -> float:
        return float(self.scores.min())

    @property
    def mean(self) -> float:
        return float(self.scores.mean())

    def to_dict(self) -> dict[str, float]:
        return {"worst": self.worst, "mean": self.mean}


def tile(draws: TrialDraws, k: int) -> TrialDraws:
    """(k, T) draws: the (1, T) ``draws`` for each of k variants (common random numbers)."""
    if draws.shape[0] != 1:
        raise ValueError(f"tile takes the draws of one individual, got {draws.shape[0]}")
    heights = None if draws.wall_heights is None else np.repeat(draws.wall_heights, k, axis=0)
    return TrialDraws(np.repeat(draws.poses, k, axis=0), heights, np.repeat(draws.seeds, k, axis=0))


def run_variants(
    variants: Sequence[Variant],
    draws: TrialDraws,
    task: Task,
    params: NetworkParams | None = None,
    world: WorldParams | None = None,
    *,
    nthread: int = 0,
) -> list[Score]:
    """Each variant's scores on its row of ``draws`` (K, T), all K x T robots as one batch (in
    a world of ``world``'s parameters: the task's when None) stepped by ``nthread`` threads
    (0: all CPUs; the scores do not depend on it)."""
    k, trials = draws.shape
    scores = _trace(variants, draws, task, params, world, nthread).score.reshape(k, trials)
    return [Score(row) for row in scores]


def _trace(
    variants: Sequence[Variant],
    draws: TrialDraws,
    task: Task,
    params: NetworkParams | None,
    world: WorldParams | None = None,
    nthread: int = 0,
) -> TrialTrace:
    """The trace of every variant's trials, variant k on row k of ``draws`` (K, T), one batch."""
    k, trials = draws.shape
    if len(variants) != k:
        raise ValueError(f"{len(variants)} variants but draws for {k}")
    controller = from_networks(
        [v.eyes for v in variants],
        [v.network for v in variants],
        draws.network_keys(),
        params,
        trials=trials,
        silenced=np.stack([v.silenced for v in variants]),
    )
    with SimBackend(k * trials, config=world or task.world, nthread=nthread) as robots:
        return run_trial(robots, controller, task, draws, activity=False)


def change_interval(
    original: np.ndarray, variant: np.ndarray, coverage: float = INTERVAL
) -> tuple[float, float | None, float | None]:
    """The mean change of E from ``original`` to ``variant`` (paired trial by trial) and a
    bootstrap percentile interval of it at ``coverage``: (change, low, high); no interval
    (None, None) from fewer than MIN_INTERVAL_TRIALS trials, where it would claim too much."""
    differences = np.asarray(variant, dtype=np.float64) - np.asarray(original, dtype=np.float64)
    if differences.size < MIN_INTERVAL_TRIALS:
        return float(differences.mean()), None, None
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    picks = rng.integers(0, differences.size, (BOOTSTRAP_RESAMPLES, differences.size))
    means = differences[picks].mean(axis=1)
    tail = (1.0 - coverage) / 2
    low, high = np.quantile(means, [tail, 1.0 - tail])
    return float(differences.mean()), float(low), float(high)


def run_trace(
    variant: Variant, draws: TrialDraws, task: Task, params: NetworkParams | None = None
) -> TrialTrace:
    """The trace of one variant's trials on its (1, T) ``draws``: poses, sensors, motors."""
    return _trace([variant], draws, task, params)


def fresh_task(config: ExperimentConfig, trials: int, wall_height: float) -> Task:
    """The task a saved controller is analysed on: ``trials`` trials of its run's length at
    ``wall_height``, scored by its run's E."""
    steps = config.trials.steps
    trial = TrialParams(trials=trials, steps=steps, wall_height=wall_height)
    return Task(trial, config.fitness, config.world.params())
