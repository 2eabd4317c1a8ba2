"""N robots' episodes of the paper's task on one SimBackend: what both Gymnasium environments
run (the single one with N = 1).

An episode is a trial as ``sagabot.evolution.trial.run_trial`` runs it: the eyes are set, the
robots rest at their starts in their arenas with their noise seeds, and each step drives with the
actions, advances one control timestep and scores the pose under the task (the reward; E is the
episode's return). The observation after a step is what the controller would read before the
next. Every episode lasts ``task.steps`` steps and none ends sooner (the task has no terminal
state), so the N episodes always run in lock-step and are reset together.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sagabot.evolution.task import (
    PAPER_FITNESS,
    STEPS,
    FitnessParams,
    Task,
    TrialDraws,
    TrialParams,
)
from sagabot.gym.options import EpisodeOptions
from sagabot.gym.spaces import observe
from sagabot.hal.sim import SimBackend


class EpisodeOver(RuntimeError):
    """A step was asked for after the episode's last: reset first."""


class Episodes:
    """N robots' episodes, stepped as one batch.

    Args:
      n: robots.
      steps: control timesteps per episode.
      fitness: the constants of E, whose per-pose term is the reward.
      nthread: threads stepping the batch (0: all CPUs); results do not depend on it.
    """

    def __init__(
        self,
        n: int,
        *,
        steps: int = STEPS,
        fitness: FitnessParams = PAPER_FITNESS,
        nthread: int = 0,
    ) -> None:
        if not isinstance(fitness, FitnessParams):
            raise ValueError(f"fitness must be a FitnessParams, got {type(fitness).__name__}")
        self.n = n
        self.task = Task(TrialParams(trials=1, steps=steps), fitness)
        self.nthread = nthread
        self.backend: SimBackend | None = None
        self.draws: TrialDraws | None = None
        self.t = 0

    @property
    def steps(self) -> int:
        """Control timesteps per episode."""
        return self.task.steps

    @property
    def over(self) -> bool:
        """Whether the episodes have run all their steps (they are truncated)."""
        return self.t >= self.task.steps

    def reset(self, rngs: Sequence[np.random.Generator], options: EpisodeOptions) -> np.ndarray:
        """Start every robot's next episode from its generator's draws (kept as ``draws``) and
        ``options``; returns the (n, 8) float32 first observations."""
        if self.backend is None or self.backend.world.config != options.world:
            # The noise amplitudes are the world's: another noise is another world (18 ms).
            self.close()
            self.backend = SimBackend(self.n, config=options.world, nthread=self.nthread)
        draws = options.draw(rngs)
        n = self.n
        self.backend.set_eyes(options.mount, options.accept)
        self.backend.reset(
            draws.poses.reshape(n, 3),
            wall_heights=draws.wall_heights.reshape(n),
            seeds=draws.seeds.reshape(n),
        )
        self.draws = draws
        self.t = 0
        return observe(self.backend.read())

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control timestep under (n, 2) wheel commands, clipped to [-1, 1].

        Returns:
          (n, 8) float32 observations, (n,) rewards (each pose's term of E) and (n, 3) poses.
        """
        if self.backend is None:
            raise EpisodeOver("reset() must be called before the first step()")
        if self.over:
            raise EpisodeOver(
                f"the episode is over (truncated after {self.task.steps} steps); call reset()"
            )
        self.backend.drive(np.clip(actions, -1.0, 1.0))
        self.backend.step()
        self.t += 1
        pose = self.backend.pose()
        return observe(self.backend.read()), self.task.pose_scores(pose), pose

    def close(self) -> None:
        """Release the batch; safe to call again."""
        if self.backend is not None:
            self.backend.close()
            self.backend = None
