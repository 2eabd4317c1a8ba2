"""``sagabot/ArenaCentre-v0``: one robot of the paper's task as a Gymnasium environment.

The robot starts near the wall of a circular arena and should get to the centre and stay there:
each step's reward is exp(-s (|r| / 18)^2) of its distance r from the centre after the step, so
an episode's return is the paper's E (``sagabot.evolution.task``). Observations, actions and
options: ``sagabot.gym.spaces`` and ``sagabot.gym.options``. An episode is 100 control
timesteps (``steps``), then truncated; nothing terminates it.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from sagabot.evolution.task import PAPER_FITNESS, STEPS, FitnessParams
from sagabot.gym.episodes import Episodes
from sagabot.gym.frames import FPS, Frames
from sagabot.gym.options import (
    ACCEPT,
    MOTION_NOISE,
    MOTOR_NOISE,
    MOUNT,
    NEAR_WALL,
    EpisodeOptions,
)
from sagabot.gym.spaces import action_space, observation_space
from sagabot.gym.window import Window, display_available
from sagabot.model.params import WALL_HEIGHT
from sagabot.model.render import DEFAULT_VIDEO_SIZE, MIN_VIDEO_SIZE

#: What the environment can render somewhere; an instance's ``metadata`` lists what it can here
#: ("human" only where a display exists).
RENDER_MODES = ("rgb_array", "human")


class ArenaCentreEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One robot in the paper's arena, on the sim backend.

    Args:
      render_mode: None, "rgb_array" (``render()`` returns the latest frame, (size, size, 3)
        uint8 RGB, top view) or "human" (a window shows every step; needs a display).
      start: the start pose, or "near_wall" (the task's starts).
      wall_height: a wall height, or (low, high) to draw one each episode.
      mount: the eyes' mounting angle, radians.
      accept: the eyes' acceptance angle, radians.
      motor_noise: the world's motor noise amplitude.
      motion_noise: the world's motion noise amplitude. These six are every episode's
        options (``sagabot.gym.options.EpisodeOptions.of``);
        ``reset(options=...)`` overrides them for one episode.
      steps: control timesteps per episode.
      fitness: the constants of E.
      render_size: the frames' side, pixels.
    """

    # What gymnasium.make reads before it makes one; each instance has its own (see __init__).
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": FPS}  # noqa: RUF012

    def __init__(
        self,
        *,
        render_mode: str | None = None,
        start: str | np.ndarray = NEAR_WALL,
        wall_height: float | tuple[float, float] = WALL_HEIGHT,
        mount: float = MOUNT,
        accept: float = ACCEPT,
        motor_noise: float = MOTOR_NOISE,
        motion_noise: float = MOTION_NOISE,
        steps: int = STEPS,
        fitness: FitnessParams = PAPER_FITNESS,
        render_size: int = DEFAULT_VIDEO_SIZE,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None or one of {', '.join(RENDER_MODES)}, got {render_mode!r}"
            )
        if not (
            isinstance(render_size, int)
            and not isinstance(render_size, bool)
            and render_size >= MIN_VIDEO_SIZE
            and render_size % 2 == 0
        ):
            raise ValueError(
                f"render_size must be an even int >= {MIN_VIDEO_SIZE}, got {render_size!r}"
            )
        self.render_mode = render_mode
        self.metadata = {
            "render_modes": [m for m in RENDER_MODES if m != "human" or display_available()],
            "render_fps": FPS,
        }
        self.observation_space = observation_space()
        self.action_space = action_space()
        self.options = EpisodeOptions.of(
            1,
            start=start,
            wall_height=wall_height,
            mount=mount,
            accept=accept,
            motor_noise=motor_noise,
            motion_noise=motion_noise,
        )
        self._episodes = Episodes(1, steps=steps, fitness=fitness, nthread=1)
        self._render_size = render_size
        self._frames: Frames | None = None
        self._window = Window("sagabot ArenaCentre", fps=FPS) if render_mode == "human" else None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: its start, wall height and noise seed drawn from ``np_random``
        (seeded by ``seed``), the options over the environment's for this episode only.

        Returns:
          The first observation, and info: the episode's draws, ``start`` (3,) x, y, heading,
          ``wall_height`` and ``noise_seed`` (``TrialDraws.single(start, wall_height,
          noise_seed)`` runs the same trial in evaluation, replay or transfer).
        """
        super().reset(seed=seed)
        episode = self.options.updated(options)
        observation = self._episodes.reset([self.np_random], episode)
        draws = self._episodes.draws
        info = {
            "start": draws.poses[0, 0].copy(),
            "wall_height": float(draws.wall_heights[0, 0]),
            "noise_seed": int(draws.seeds[0, 0]),
        }
        if self.render_mode is not None:
            self._record(observation, restart=True)
        return observation[0], info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Drive the wheels with ``action`` (2,) (clipped to [-1, 1]) for one control timestep.

        Returns:
          The observation, the reward (this pose's term of E), terminated (never), truncated
          (after the episode's last step) and info: ``pose`` (3,) after the step.
        """
        action = np.asarray(action)
        if action.shape != (2,):
            raise ValueError(f"action must have shape (2,) (left, right), got {action.shape}")
        observation, reward, pose = self._episodes.step(action[None])
        if self.render_mode is not None:
            self._record(observation, restart=False)
        return observation[0], float(reward[0]), False, self._episodes.over, {"pose": pose[0]}

    def render(self) -> np.ndarray | None:
        """The latest frame, (size, size, 3) uint8 RGB, in "rgb_array" mode; None otherwise
        (in "human" mode the window shows every step by itself)."""
        if self.render_mode != "rgb_array":
            return None
        if self._frames is None:
            raise RuntimeError("nothing to render before the first reset()")
        return self._frames.frame()

    def close(self) -> None:
        """Release the simulation, the renderer and the window."""
        if self._frames is not None:
            self._frames.close()
            self._frames = None
        if self._window is not None:
            self._window.close()
        self._episodes.close()

    def _record(self, observation: np.ndarray, *, restart: bool) -> None:
        backend = self._episodes.backend
        if self._frames is None or self._frames.recorder.world is not backend.world:
            # A new world (the first, or another noise): a recorder of it.
            if self._frames is not None:
                self._frames.close()
            self._frames = Frames(backend, size=self._render_size)
        if restart:
            self._frames.clear()
        self._frames.record(observation[0, -2:])
        if self._window is not None:
            self._window.show(self._frames.frame())
