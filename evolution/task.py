"""The paper's task: where trials start, how many and how long, how a trial is scored (E), and
how an individual's trials make its fitness (the worst).

E = sum_t exp(-s (|r(t)| / 18)^2), s = 16, r the robot's distance from the arena centre after
each control timestep. A ``Task`` holds the run's ``[trials]`` and ``[fitness]`` tables; the
one trial loop (``sagabot.evolution.trial.run_trial``) takes it, as dm_control's environment
takes its task, and every score in sagabot (evaluation, replay, transfer, ``sagabot trial``)
comes from ``Task.pose_scores``.

Every trial's random set-up (start pose, wall height, noise seed) is drawn up front from the
caller's generator (``Task.draw``), so scores depend only on the controllers and those draws,
never on how the robots are split into batches or workers.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sagabot.files.config import is_int, is_number
from sagabot.model.noise import robot_keys
from sagabot.model.params import MAX_CENTRE_DISTANCE, WALL_HEIGHT, WALL_HEIGHT_RANGE, WorldParams

#: *paper*: the scale factor s of E.
SCALE = 16.0
#: *paper*: 8 trials of 100 timesteps; fitness is the worst trial.
TRIALS = 8
STEPS = 100
#: Starts "near the wall": centre distance uniform over the annulus area between these radii.
NEAR_WALL_RADII = (14.0, 17.0)


@dataclasses.dataclass(frozen=True)
class FitnessParams:
    """The constants of E (the ``[fitness]`` table): E = the sum over a trial's timesteps of
    exp(-s (r / 18)^2), r the robot's distance from the centre."""

    s: float = SCALE
    """*paper*: the scale factor s of E (16)."""
    normalised: bool = True
    """Divide |r| by 18 first (docs/concepts/model.md, "Scoring: distances over 18"); false: raw
    arena units, which score almost nothing beyond half a unit from the centre."""

    def __post_init__(self) -> None:
        if not (is_number(self.s) and self.s > 0):
            raise ValueError(f"s must be a positive number, got {self.s!r}")
        if not isinstance(self.normalised, bool):
            raise ValueError(f"normalised must be true or false, got {self.normalised!r}")


#: The paper's E: s = 16 over distances normalised by 18.
PAPER_FITNESS = FitnessParams()
#: The world of a task that names none: the wheeled robot (``WorldParams``'s defaults).
DEFAULT_WORLD = WorldParams()


@dataclasses.dataclass(frozen=True)
class TrialParams:
    """How trials are set up (the ``[trials]`` table). A "varying" ``wall_height`` (None here)
    draws each trial's height uniformly from ``wall_range`` (the paper's generalisation
    experiments)."""

    trials: int = TRIALS
    """Trials per individual, each from a fresh start; fitness is the worst (*paper*: 8)."""
    steps: int = STEPS
    """Control timesteps per trial (*paper*: 100)."""
    wall_height: float | None = WALL_HEIGHT
    """The wall's height, arena units, in [5, 40] (*paper*: 15), or "varying": each trial's
    drawn uniformly from ``wall_range``."""
    wall_range: tuple[float, float] = WALL_HEIGHT_RANGE
    """Low and high of the heights a "varying" trial draws from, within [5, 40]."""

    def __post_init__(self) -> None:
        for name in ("trials", "steps"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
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
    """The random set-up of every trial of P individuals: poses (P, T, 3), wall heights (P, T)
    (None: the backend's own, as on a gantry whose arena cannot change), noise seeds (P, T)
    (non-negative int64, one per robot: the network's noise key derives from it too)."""

    poses: np.ndarray
    wall_heights: np.ndarray | None
    seeds: np.ndarray

    @classmethod
    def single(cls, start: np.ndarray, wall_height: float | None, seed: int) -> TrialDraws:
        """One trial (P = T = 1) from ``start`` (3,); ``wall_height`` None: the backend's own
        (a gantry's arena cannot change it)."""
        return cls(
            np.asarray(start, dtype=np.float64).reshape(1, 1, 3),
            None if wall_height is None else np.array([[float(wall_height)]]),
            np.array([[seed]], dtype=np.int64),
        )

    @property
    def shape(self) -> tuple[int, int]:
        """(P, T): individuals and trials each."""
        return self.seeds.shape

    def chunk(self, start: int, stop: int) -> TrialDraws:
        """The draws of individuals start..stop-1."""
        heights = None if self.wall_heights is None else self.wall_heights[start:stop]
        return TrialDraws(self.poses[start:stop], heights, self.seeds[start:stop])

    def network_keys(self) -> np.ndarray:
        """(P x T,) network noise keys: the second key of each trial seed's stream (the robot's
        own noise takes the first, in the sim backend), so the two never share noise."""
        return np.array([robot_keys(int(s), 2)[1] for s in np.ravel(self.seeds)], dtype=np.uint64)


def near_wall_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) random start poses near the wall, at random headings."""
    r_low, r_high = NEAR_WALL_RADII
    radius = np.sqrt(rng.uniform(r_low**2, r_high**2, n))
    angle = rng.uniform(-np.pi, np.pi, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), heading])


def check_start(start: object, what: str = "start") -> np.ndarray:
    """(3,) a start pose x, y, heading whose centre lies within 18 of the arena centre, or
    ValueError naming ``what`` and how far out it is."""
    pose = np.asarray(start, dtype=np.float64)
    if pose.shape != (3,) or not np.isfinite(pose).all():
        raise ValueError(f"{what} must be x, y, heading (three finite numbers), got {start!r}")
    distance = float(np.hypot(pose[0], pose[1]))
    if distance > MAX_CENTRE_DISTANCE:
        raise ValueError(
            f"{what} ({pose[0]:g}, {pose[1]:g}) is {distance:.2f} from the arena centre; the "
            f"robot's centre must be within {MAX_CENTRE_DISTANCE:g} of it"
        )
    return pose


@dataclasses.dataclass(frozen=True)
class Task:
    """The paper's task: the start distribution and trial set-up, the trial length, E with the
    run's constants, fitness as the worst of an individual's trials, and the world the trials
    run in (the run's ``[world]``)."""

    trials: TrialParams = TrialParams()
    fitness: FitnessParams = PAPER_FITNESS
    world: WorldParams = DEFAULT_WORLD

    @property
    def steps(self) -> int:
        """Control timesteps per trial."""
        return self.trials.steps

    def draw(self, rng: np.random.Generator, individuals: int) -> TrialDraws:
        """Draw every trial's start pose near the wall, wall height and noise seed."""
        t = self.trials.trials
        poses = near_wall_poses(rng, individuals * t).reshape(individuals, t, 3)
        if self.trials.wall_height is None:
            heights = rng.uniform(*self.trials.wall_range, (individuals, t))
        else:
            heights = np.full((individuals, t), float(self.trials.wall_height))
        seeds = rng.integers(0, 2**62, (individuals, t))
        return TrialDraws(poses, heights, seeds)

    def pose_scores(self, poses: np.ndarray) -> np.ndarray:
        """exp(-s r^2) of each pose, r its distance from the arena centre (divided by 18 when
        ``fitness.normalised``); E of a trial is the sum over its timesteps.

        Args:
          poses: (..., 3) x, y, heading (or (..., 2) x, y) in arena units; the heading is ignored.

        Returns:
          (...) the score of each pose, in (0, 1].
        """
        p = np.asarray(poses, dtype=np.float64)
        if p.ndim == 0 or p.shape[-1] not in (2, 3):
            raise ValueError(f"poses must have shape (..., 3) or (..., 2), got {p.shape}")
        r = np.hypot(p[..., 0], p[..., 1])
        if self.fitness.normalised:
            r = r / MAX_CENTRE_DISTANCE
        return np.exp(-self.fitness.s * r * r)

    @staticmethod
    def worst(scores: np.ndarray) -> np.ndarray:
        """(P,) the worst trial of each individual's (P, T) scores: the paper's fitness."""
        return np.asarray(scores).min(axis=1)


#: The paper's task with the paper's constants.
PAPER_TASK = Task()
