"""Evaluating genotypes: every individual's trials as one batch of robots behind the HAL.

A population of P individuals with T trials each is one sim backend of N = P x T robots: robot
p * T + t is individual p's trial t. Each trial starts at its own random pose near the wall
(``evolution.trial.near_wall_poses``), in its own wall height (fixed, or drawn per trial), with
its own noise seed; all of that is drawn up front from the caller's generator
(:func:`draw_trials`), so the scores depend only on the genotypes and those draws, never on how
the population is split into batches or workers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from sagabot.evolution.controller.genotype import Genotype, decode
from sagabot.evolution.controller.network import NetworkBatch, NetworkParams
from sagabot.evolution.task import PAPER_FITNESS, FitnessParams
from sagabot.evolution.trial import near_wall_poses, run_trial
from sagabot.hal.api import Backend
from sagabot.hal.sim import SimBackend
from sagabot.model.noise import robot_keys
from sagabot.model.params import WALL_HEIGHT, WALL_HEIGHT_RANGE

#: *paper*: 8 trials of 100 timesteps; fitness is the worst trial.
TRIALS = 8
STEPS = 100


@dataclasses.dataclass(frozen=True)
class TrialParams:
    """How trials are set up. ``wall_height`` None draws each trial's height uniformly from
    ``wall_range`` (the paper's generalisation experiments)."""

    trials: int = TRIALS
    steps: int = STEPS
    wall_height: float | None = WALL_HEIGHT
    wall_range: tuple[float, float] = WALL_HEIGHT_RANGE

    def __post_init__(self) -> None:
        for name in ("trials", "steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        low, high = WALL_HEIGHT_RANGE
        heights = list(self.wall_range) + ([] if self.wall_height is None else [self.wall_height])
        if not all(low <= h <= high for h in heights) or self.wall_range[0] > self.wall_range[1]:
            raise ValueError(
                f"wall heights must lie in [{low:g}, {high:g}] (wall_range low <= high), got "
                f"wall_height {self.wall_height!r}, wall_range {self.wall_range!r}"
            )


@dataclasses.dataclass(frozen=True)
class TrialDraws:
    """The random set-up of every trial of P individuals: poses (P, T, 3), wall heights (P, T),
    noise seeds (P, T) (non-negative int64, one per robot: the network's noise key derives from
    it too)."""

    poses: np.ndarray
    wall_heights: np.ndarray
    seeds: np.ndarray

    def chunk(self, start: int, stop: int) -> TrialDraws:
        """The draws of individuals start..stop-1."""
        return TrialDraws(
            self.poses[start:stop], self.wall_heights[start:stop], self.seeds[start:stop]
        )


def draw_trials(rng: np.random.Generator, individuals: int, conditions: TrialParams) -> TrialDraws:
    """Draw every trial's start pose, wall height and noise seed."""
    t = conditions.trials
    poses = near_wall_poses(rng, individuals * t).reshape(individuals, t, 3)
    if conditions.wall_height is None:
        heights = rng.uniform(*conditions.wall_range, (individuals, t))
    else:
        heights = np.full((individuals, t), float(conditions.wall_height))
    seeds = rng.integers(0, 2**62, (individuals, t))
    return TrialDraws(poses, heights, seeds)


def network_keys(seeds: np.ndarray) -> np.ndarray:
    """(N,) network noise keys of N trial seeds: the second key of each seed's stream (the
    robot's own noise takes the first, in the sim backend), so the two never share noise."""
    return np.array([robot_keys(int(s), 2)[1] for s in np.ravel(seeds)], dtype=np.uint64)


def evaluate(
    genotypes: Sequence[Genotype],
    draws: TrialDraws,
    *,
    steps: int = STEPS,
    params: NetworkParams | None = None,
    backend: Backend | None = None,
    fitness: FitnessParams | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> np.ndarray:
    """(P, T) trial scores E of P genotypes under their draws.

    Args:
      genotypes: the P individuals.
      draws: their trials, shaped (P, T, ...).
      steps: control timesteps per trial.
      params: the network constants.
      backend: N = P x T robots to run on (made, and closed, here if None).
      fitness: the constants of E (the run's ``config.fitness``); None: the paper's.
      progress: called as progress(t, steps) before each timestep.
    """
    p, t = draws.wall_heights.shape
    if len(genotypes) != p:
        raise ValueError(f"{len(genotypes)} genotypes but draws for {p} individuals")
    decoded = [decode(g) for g in genotypes]
    n = p * t
    mount = np.repeat([eyes.mount for eyes, _ in decoded], t)
    accept = np.repeat([eyes.accept for eyes, _ in decoded], t)
    networks = [net for _, net in decoded for _ in range(t)]
    seeds = draws.seeds.reshape(n)
    nets = NetworkBatch(networks, network_keys(seeds), params)
    robots = SimBackend(n) if backend is None else backend
    try:
        robots.set_eyes(mount, accept)
        robots.reset(
            draws.poses.reshape(n, 3), wall_heights=draws.wall_heights.reshape(n), seeds=seeds
        )
        trace = run_trial(
            robots,
            lambda s: nets.step(s.tactile, s.photo),
            steps,
            on_step=None if progress is None else lambda step, _s: progress(step, steps),
            fitness=PAPER_FITNESS if fitness is None else fitness,
        )
    finally:
        if backend is None:
            robots.close()
    return trace.score.reshape(p, t)


def fitness(scores: np.ndarray) -> np.ndarray:
    """(P,) the worst trial of each individual's (P, T) scores: the paper's fitness."""
    return scores.min(axis=1)
