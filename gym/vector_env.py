"""``sagabot/ArenaCentre-v0`` as a Gymnasium vector environment: N robots stepped as one
SimBackend batch, one ``Batch.step`` and one ``Batch.ray`` call a timestep for all of them.

``gymnasium.make_vec("sagabot/ArenaCentre-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` makes it. Robot i runs exactly the episodes that
sub-environment i of a ``SyncVectorEnv`` of N single environments runs, seeded alike (a seed s
seeds robot i with s + i, as ``SyncVectorEnv`` does): same observations, rewards, truncations,
infos and autoresets, bit for bit (a test compares them in every autoreset mode). Only the
batch differs: N robots in one MuJoCo batch instead of N batches of one.

Autoreset (``autoreset_mode``, https://farama.org/Vector-Autoreset-Mode): NEXT_STEP (the
default) returns the last step of an episode with ``truncations`` True, and the next ``step``
ignores its actions, starts the next episodes and returns their first observations (rewards 0,
no truncation); SAME_STEP starts them within the last step, which returns their first
observations and ``info["final_obs"]``, ``info["final_info"]`` of the step; DISABLED leaves
``reset()`` to the caller (``options={"reset_mask": ...}`` may select every robot, no fewer:
all N episodes end together, as none terminates early).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sagabot.evolution.task import PAPER_FITNESS, STEPS, FitnessParams
from sagabot.gym.episodes import EpisodeOver, Episodes
from sagabot.gym.options import (
    ACCEPT,
    MOTION_NOISE,
    MOTOR_NOISE,
    MOUNT,
    NEAR_WALL,
    EpisodeOptions,
)
from sagabot.gym.spaces import action_space, observation_space
from sagabot.model.params import WALL_HEIGHT


class ArenaCentreVectorEnv(VectorEnv):
    """N robots of the paper's task, one batch.

    Args:
      num_envs: robots.
      autoreset_mode: AutoresetMode (or its value) NEXT_STEP, SAME_STEP or DISABLED.
      render_mode: None only: render one robot with ``gymnasium.make``.
      start: the start pose, or "near_wall" (the task's starts).
      wall_height: a wall height, or (low, high) to draw one each episode.
      mount: the eyes' mounting angle, radians.
      accept: the eyes' acceptance angle, radians.
      motor_noise: the world's motor noise amplitude.
      motion_noise: the world's motion noise amplitude. These six are every episode's
        options (``sagabot.gym.options.EpisodeOptions.of``): one value for all robots or, for
        start, mount and accept, one per robot; ``reset(options=...)`` overrides them for one
        episode.
      steps: control timesteps per episode.
      fitness: the constants of E.
      nthread: threads stepping the batch (0: all CPUs); results do not depend on it.
    """

    def __init__(
        self,
        num_envs: int,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        start: str | np.ndarray = NEAR_WALL,
        wall_height: float | tuple[float, float] = WALL_HEIGHT,
        mount: float | np.ndarray = MOUNT,
        accept: float | np.ndarray = ACCEPT,
        motor_noise: float = MOTOR_NOISE,
        motion_noise: float = MOTION_NOISE,
        steps: int = STEPS,
        fitness: FitnessParams = PAPER_FITNESS,
        nthread: int = 0,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(
                f"the vector environment renders nothing (got render_mode={render_mode!r}): "
                "render one robot with gymnasium.make"
            )
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError as error:
            modes = ", ".join(m.value for m in AutoresetMode)
            raise ValueError(
                f"autoreset_mode must be one of {modes}, got {autoreset_mode!r}"
            ) from error
        self.num_envs = num_envs
        self.metadata = {"autoreset_mode": self.autoreset_mode, "render_modes": []}
        self.render_mode = None
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.options = EpisodeOptions.of(
            num_envs,
            start=start,
            wall_height=wall_height,
            mount=mount,
            accept=accept,
            motor_noise=motor_noise,
            motion_noise=motion_noise,
        )
        self._episodes = Episodes(num_envs, steps=steps, fitness=fitness, nthread=nthread)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._ended = False

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start every robot's next episode.

        Args:
          seed: None (robots keep their generators; fresh ones at the first reset), an int s
            (robot i's generator seeded with s + i) or one seed (or None) per robot.
          options: this episode's options over the environment's; ``reset_mask`` (bool (N,))
            must select every robot.

        Returns:
          (N, 8) observations and info: the episodes' draws ``start`` (N, 3), ``wall_height``
          (N,) and ``noise_seed`` (N,), each with its ``_key`` mask, as ``SyncVectorEnv``
          gathers them.
        """
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None and not (
            isinstance(mask, np.ndarray)
            and mask.dtype == np.bool_
            and mask.shape == (self.num_envs,)
            and mask.all()
        ):
            raise ValueError(
                f"reset_mask must be a bool array of shape ({self.num_envs},) selecting every "
                f"robot: all episodes end together, so they start together; got {mask!r:.80}"
            )
        seeds = self._seeds(seed)
        if seed is not None and not isinstance(seed, Sequence):
            super().reset(seed=int(seed))
        for i, robot_seed in enumerate(seeds):
            if robot_seed is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(robot_seed)
        return self._start(self.options.updated(options))

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One control timestep of every robot under ``actions`` (N, 2), clipped to [-1, 1];
        after the episodes' last step, as ``autoreset_mode`` says."""
        n = self.num_envs
        actions = np.asarray(actions)
        if actions.shape != (n, 2):
            raise ValueError(f"actions must have shape ({n}, 2) (left, right), got {actions.shape}")
        if self._ended:
            if self.autoreset_mode is AutoresetMode.DISABLED:
                raise EpisodeOver(
                    "the episodes are over and autoreset_mode is DISABLED: call reset()"
                )
            observations, info = self._start(self.options)
            return observations, np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), info
        observations, rewards, poses = self._episodes.step(actions)
        truncations = np.full(n, self._episodes.over)
        info = _gathered({"pose": poses}, n)
        self._ended = self._episodes.over
        if self._ended and self.autoreset_mode is AutoresetMode.SAME_STEP:
            info = {
                "final_obs": _rows(observations),
                "_final_obs": np.ones(n, bool),
                "final_info": info,
                "_final_info": np.ones(n, bool),
            }
            observations, started = self._start(self.options)
            info.update(started)
        return observations, rewards, np.zeros(n, bool), truncations, info

    def close_extras(self, **kwargs: Any) -> None:
        """Release the simulation."""
        self._episodes.close()

    def _start(self, episode: EpisodeOptions) -> tuple[np.ndarray, dict[str, Any]]:
        observations = self._episodes.reset(self._rngs, episode)
        draws = self._episodes.draws
        self._ended = False
        info = {
            "start": draws.poses.reshape(self.num_envs, 3).copy(),
            "wall_height": draws.wall_heights.reshape(self.num_envs).copy(),
            "noise_seed": draws.seeds.reshape(self.num_envs).copy(),
        }
        return observations, _gathered(info, self.num_envs)

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        if not isinstance(seed, Sequence):
            raise ValueError(f"seed must be None, an int or {n} seeds, got {seed!r}")
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed must be None, an int or {n} seeds, got {len(seeds)} seeds")
        return seeds


def _gathered(info: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """``info`` with a True ``_key`` mask beside each key: every robot has every entry."""
    gathered = {}
    for key, value in info.items():
        gathered[key] = value
        gathered[f"_{key}"] = np.ones(n, bool)
    return gathered


def _rows(observations: np.ndarray) -> np.ndarray:
    """(N,) object array of each robot's observation (8,): ``final_obs`` as Gymnasium keeps it."""
    rows = np.empty(len(observations), dtype=object)
    for i, row in enumerate(observations):
        rows[i] = row.copy()
    return rows
