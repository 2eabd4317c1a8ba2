"""The options of ArenaCentre episodes: where the robots start, the wall height, the eyes and the
noise, checked and shaped for N robots; and each robot's draws for one episode.

The same keys are ``gymnasium.make`` keywords (the environment's defaults, for every episode)
and ``reset(options=...)`` keys (that episode only; the next reset without them goes back to the
defaults). ``noise_seed`` is a reset key only: it replays a trial whose noise seed was drawn
elsewhere (``sagabot trial`` uses its own seed, evaluation a ``Task.draw``).

Each robot's episode is one trial of ``sagabot.evolution.task.Task.draw`` from the robot's
own generator: its start near the wall, its wall height (where it varies), its noise seed, in that
order. A given ``start`` or ``noise_seed`` replaces what was drawn; the draws are made all the same,
so that given values do not shift the episodes that follow.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from sagabot.evolution.controller import handwritten
from sagabot.evolution.task import Task, TrialDraws, TrialParams
from sagabot.hal.checks import checked_array, checked_poses
from sagabot.model.params import (
    ACCEPT_RANGE,
    MAX_CENTRE_DISTANCE,
    MOUNT_RANGE,
    WALL_HEIGHT,
    WALL_HEIGHT_RANGE,
    WorldParams,
)

#: ``start``'s default: the task's start distribution (14 to 17 from the centre, uniform over the
#: annulus' area, any heading), as evaluation draws it.
NEAR_WALL = "near_wall"
#: The eyes of a new environment: the hand-written controller's (30 degrees either side of the
#: midline, 72 degrees acceptance), wide enough to see floor and ceiling across the arena.
MOUNT = handwritten.MOUNT
ACCEPT = handwritten.ACCEPT
#: The noise of a new environment: the world's (each wheel command + uniform 0.05; a push of 5%).
MOTOR_NOISE = WorldParams.motor_noise
MOTION_NOISE = WorldParams.motion_noise
#: The keys of ``make`` and of ``reset(options=...)``; RESET_KEYS are reset's alone.
KEYS = ("start", "wall_height", "mount", "accept", "motor_noise", "motion_noise")
RESET_KEYS = ("noise_seed",)
#: Noise seeds are drawn below this, as ``Task.draw`` draws them.
SEED_LIMIT = 2**62


@dataclasses.dataclass(frozen=True, eq=False)
class EpisodeOptions:
    """N robots' episode options, checked: build with ``of``.

    Attributes:
      n: robots.
      start: (n, 3) given starts x, y, heading, or None: drawn near the wall.
      trials: the wall height (``wall_height``, or None: drawn uniformly from ``wall_range``).
      mount, accept: (n,) each robot's eyes, radians.
      world: the physical world, with the noise amplitudes.
      noise_seed: (n,) given noise seeds, or None: drawn.
    """

    n: int
    start: np.ndarray | None
    trials: TrialParams
    mount: np.ndarray
    accept: np.ndarray
    world: WorldParams
    noise_seed: np.ndarray | None = None

    @classmethod
    def of(
        cls,
        n: int,
        *,
        start: str | Sequence[float] | np.ndarray = NEAR_WALL,
        wall_height: float | tuple[float, float] = WALL_HEIGHT,
        mount: float | np.ndarray = MOUNT,
        accept: float | np.ndarray = ACCEPT,
        motor_noise: float = MOTOR_NOISE,
        motion_noise: float = MOTION_NOISE,
        noise_seed: int | np.ndarray | None = None,
    ) -> EpisodeOptions:
        """Check and shape the options of n robots; bad values raise ValueError naming the key.

        Args:
          n: robots.
          start: "near_wall", or a pose x, y, heading (3,) for every robot, or (n, 3) one each;
            arena units and radians, each centre within 18 of the arena centre.
          wall_height: one height in [5, 40], or (low, high): drawn uniformly in that range for
            each robot and episode (``(5, 40)`` is the paper's varying-height experiment).
          mount: the eyes' mounting angle in [0, pi], radians: one for every robot or (n,)
            one each.
          accept: the eyes' acceptance angle in [pi/36, pi/2], radians: one for every robot or
            (n,) one each.
          motor_noise: the world's motor noise amplitude, in [0, 1].
          motion_noise: the world's motion noise amplitude, in [0, 1].
          noise_seed: None (drawn), or one non-negative int for every robot, or (n,) one each.
        """
        return cls(
            n=n,
            start=_start(start, n),
            trials=_trials(wall_height),
            mount=_angles("mount", mount, n, MOUNT_RANGE),
            accept=_angles("accept", accept, n, ACCEPT_RANGE),
            world=WorldParams(motor_noise=motor_noise, motion_noise=motion_noise),
            noise_seed=_noise_seed(noise_seed, n),
        )

    def keywords(self) -> dict[str, object]:
        """These options as ``of``'s keywords (noise_seed aside)."""
        trials = self.trials
        return {
            "start": NEAR_WALL if self.start is None else self.start,
            "wall_height": trials.wall_range if trials.wall_height is None else trials.wall_height,
            "mount": self.mount,
            "accept": self.accept,
            "motor_noise": self.world.motor_noise,
            "motion_noise": self.world.motion_noise,
        }

    def updated(self, options: Mapping[str, object] | None) -> EpisodeOptions:
        """These options with one episode's ``reset(options=...)`` over them."""
        if not options:
            return self
        unknown = sorted(set(options) - set(KEYS) - set(RESET_KEYS))
        if unknown:
            raise ValueError(
                f"unknown option(s) {', '.join(map(repr, unknown))}; the options are "
                f"{', '.join(KEYS + RESET_KEYS)}"
            )
        return EpisodeOptions.of(self.n, **{**self.keywords(), **options})

    def draw(self, rngs: Sequence[np.random.Generator]) -> TrialDraws:
        """Each robot's episode (P = n individuals of T = 1 trial): robot i's trial of
        ``Task.draw`` from ``rngs[i]``, with the given start and noise seed put in."""
        if len(rngs) != self.n:
            raise ValueError(f"{len(rngs)} generators for {self.n} robots")
        task = Task(self.trials)
        each = [task.draw(rng, 1) for rng in rngs]
        poses = np.concatenate([d.poses for d in each])
        heights = np.concatenate([d.wall_heights for d in each])
        seeds = np.concatenate([d.seeds for d in each])
        if self.start is not None:
            poses = self.start.reshape(self.n, 1, 3).copy()
        if self.noise_seed is not None:
            seeds = self.noise_seed.reshape(self.n, 1).copy()
        return TrialDraws(poses, heights, seeds)


def _start(start: object, n: int) -> np.ndarray | None:
    if isinstance(start, str):
        if start != NEAR_WALL:
            raise ValueError(f"start must be {NEAR_WALL!r} or a pose x, y, heading, got {start!r}")
        return None
    pose = np.asarray(start)
    if pose.shape == (3,):
        pose = np.broadcast_to(pose, (n, 3))
    return checked_poses("start", pose, n, MAX_CENTRE_DISTANCE)


def _trials(wall_height: object) -> TrialParams:
    if isinstance(wall_height, bool):
        raise ValueError(f"wall_height must be a number or (low, high), got {wall_height!r}")
    if isinstance(wall_height, int | float | np.integer | np.floating):
        return TrialParams(trials=1, wall_height=float(wall_height))
    try:
        low, high = (float(h) for h in wall_height)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"wall_height must be a number or (low, high) within {WALL_HEIGHT_RANGE}, "
            f"got {wall_height!r}"
        ) from error
    return TrialParams(trials=1, wall_height=None, wall_range=(low, high))


def _angles(name: str, value: object, n: int, bounds: tuple[float, float]) -> np.ndarray:
    array = np.asarray(value)
    if array.ndim == 0:
        array = np.full(n, array)
    return checked_array(name, array, (n,), low=bounds[0], high=bounds[1])


def _noise_seed(value: object, n: int) -> np.ndarray | None:
    if value is None:
        return None
    array = np.asarray(value)
    if array.ndim == 0:
        array = np.full(n, array)
    if (
        array.shape != (n,)
        or array.dtype.kind not in "iu"
        or (array < 0).any()
        or (array >= 2**63).any()
    ):
        raise ValueError(
            f"noise_seed must be a non-negative int or ({n},) non-negative ints, got {value!r}"
        )
    return array.astype(np.int64)
