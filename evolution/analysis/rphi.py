"""The rφ state space of the paper's section 6 (Figures 9-13), for a controller's own eyes.

For one photoreceptor, r is its distance from the arena centre and φ the angle from the radial
line (centre to photoreceptor) to its forward optical axis, in [0, 2π). A photoreceptor sits on
the body rim at its mounting angle, its axis pointing radially out of the body, so a point (r, φ)
of the left eye's space fixes the robot's pose (``pose_at``): the left eye at (r, 0) looking
along φ, the robot's centre a radius behind it. Poses whose centre would lie more than 18 from
the arena centre are outside the space (NaN in the maps).

- **Intensity maps**: each eye's value over its own (r, φ), read with the simulator's ray casting,
  every grid point a robot of one batch.
- **Regions**: over the left eye's (r, φ), the distinct (left, right) input pairs.
- **Predicted field**: the network with its inputs clamped at a region's pair (touch off) run to
  its steady state or cycle; its mean wheel commands (over its last timesteps and several noise
  streams), through the drive's kinematics without physics, give the move in rφ from each grid
  point. Attractors: where
  the field, followed from every grid point, ends up.
- **Empirical trajectories**: simulated trials' poses mapped into the left eye's (r, φ), and the
  agreement of each empirical step with the predicted move from where it started.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sagabot.evolution.controller.genotype import Eyes
from sagabot.evolution.controller.network import (
    N_PHOTO,
    N_TACTILE,
    Network,
    NetworkBatch,
    NetworkParams,
)
from sagabot.hal.gantry.kinematics import step_pose
from sagabot.hal.sim import SimBackend
from sagabot.model.params import ARENA_RADIUS, MAX_CENTRE_DISTANCE, ROBOT_RADIUS, WorldParams

#: The grid: r from 0 to the arena radius, φ over a full turn.
R_POINTS = 41
PHI_POINTS = 72
#: Control timesteps the network runs with clamped inputs, the last of them averaged (a cycle's
#: mean), over this many noise streams.
SETTLE_STEPS = 50
AVERAGE_STEPS = 25
NOISE_KEYS = 8
#: Steps the predicted field is followed to find its attractors, and the distance (in the
#: normalised space: r / 20, φ / 2π) within which end points are one attractor.
FOLLOW_STEPS = 150
ATTRACTOR_RADIUS = 0.05
#: Moves shorter than this (normalised) are "no move": they take no part in the agreement.
STILL = 1e-4


@dataclasses.dataclass(frozen=True)
class Grid:
    """The (r, φ) grid: ``r`` (R,) and ``phi`` (F,); maps are (R, F)."""

    r: np.ndarray
    phi: np.ndarray

    @classmethod
    def default(cls, r_points: int = R_POINTS, phi_points: int = PHI_POINTS) -> Grid:
        return cls(
            np.linspace(0.0, ARENA_RADIUS, r_points),
            np.linspace(0.0, 2 * np.pi, phi_points, endpoint=False),
        )

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """(R x F,) r and φ of every grid point, r-major."""
        r, phi = np.meshgrid(self.r, self.phi, indexing="ij")
        return r.ravel(), phi.ravel()


def pose_at(r: np.ndarray, phi: np.ndarray, mount: float, side: int = 0) -> np.ndarray:
    """(N, 3) robot poses that put the eye on ``side`` (0 left, 1 right) at (r, φ): the eye at
    (r, 0), its axis at angle φ, the robot's centre a radius behind it."""
    axis = np.asarray(phi, dtype=np.float64)
    azimuth = mount if side == 0 else -mount
    x = np.asarray(r, dtype=np.float64) - ROBOT_RADIUS * np.cos(axis)
    y = -ROBOT_RADIUS * np.sin(axis)
    return np.column_stack([x, y, axis - azimuth])


def eye_rphi(poses: np.ndarray, mount: float, side: int = 0) -> np.ndarray:
    """(N, 2) the (r, φ) of the eye on ``side`` of robots at ``poses`` (N, 3); φ in [0, 2π)."""
    azimuth = poses[:, 2] + (mount if side == 0 else -mount)
    eye = poses[:, :2] + ROBOT_RADIUS * np.column_stack([np.cos(azimuth), np.sin(azimuth)])
    r = np.hypot(eye[:, 0], eye[:, 1])
    radial = np.arctan2(eye[:, 1], eye[:, 0])
    return np.column_stack([r, np.mod(azimuth - radial, 2 * np.pi)])


def _reachable(poses: np.ndarray) -> np.ndarray:
    return np.hypot(poses[:, 0], poses[:, 1]) <= MAX_CENTRE_DISTANCE


class EyeReader:
    """Both photoreceptors' values of robots put at any poses, on simulated robots kept from
    call to call (one batch per number of poses)."""

    def __init__(self, eyes: Eyes, wall_height: float) -> None:
        self.eyes, self.wall_height = eyes, wall_height
        self._robots: dict[int, SimBackend] = {}

    def read(self, poses: np.ndarray) -> np.ndarray:
        """(N, 2) both eyes' values of robots at ``poses`` (reachable ones)."""
        n = len(poses)
        if n not in self._robots:
            self._robots[n] = SimBackend(n)
            self._robots[n].set_eyes(np.full(n, self.eyes.mount), np.full(n, self.eyes.accept))
        robots = self._robots[n]
        robots.reset(poses, wall_heights=self.wall_height)
        return robots.read().photo

    def close(self) -> None:
        for robots in self._robots.values():
            robots.close()
        self._robots.clear()

    def __enter__(self) -> EyeReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_eyes(poses: np.ndarray, eyes: Eyes, wall_height: float) -> np.ndarray:
    """(N, 2) both photoreceptors' values of robots at ``poses`` (reachable ones), one batch."""
    with EyeReader(eyes, wall_height) as reader:
        return reader.read(poses)


def intensity_map(grid: Grid, eyes: Eyes, wall_height: float, side: int = 0) -> np.ndarray:
    """(R, F) the value of the eye on ``side`` over its own (r, φ); NaN where unreachable."""
    r, phi = grid.points()
    poses = pose_at(r, phi, eyes.mount, side)
    ok = _reachable(poses)
    values = np.full(len(r), np.nan)
    values[ok] = read_eyes(poses[ok], eyes, wall_height)[:, side]
    return values.reshape(len(grid.r), len(grid.phi))


@dataclasses.dataclass(frozen=True)
class Regions:
    """The left eye's (r, φ) partitioned by the (left, right) input pair seen there."""

    labels: np.ndarray
    """(R, F) region index, -1 where unreachable."""
    pairs: np.ndarray
    """(K, 2) each region's (left, right) values."""


def regions(grid: Grid, eyes: Eyes, wall_height: float) -> Regions:
    r, phi = grid.points()
    poses = pose_at(r, phi, eyes.mount, 0)
    ok = _reachable(poses)
    seen = read_eyes(poses[ok], eyes, wall_height)
    pairs, inverse = np.unique(seen, axis=0, return_inverse=True)
    labels = np.full(len(r), -1)
    labels[ok] = inverse.ravel()
    return Regions(labels.reshape(len(grid.r), len(grid.phi)), pairs)


def clamped_motors(
    network: Network, pairs: np.ndarray, params: NetworkParams | None = None
) -> np.ndarray:
    """(K, 2) the likeliest wheel commands of ``network`` with its photoreceptors clamped at each
    of ``pairs`` (K, 2) and no touch: the commands the robot would get (the last time-slice of
    each control timestep), averaged over the last AVERAGE_STEPS of SETTLE_STEPS and over
    NOISE_KEYS noise streams, so that a loop the noise starts is started as it is in a trial."""
    k = len(pairs)
    batch = NetworkBatch(
        [network] * (k * NOISE_KEYS), np.arange(k * NOISE_KEYS, dtype=np.uint64), params
    )
    photo = np.repeat(np.asarray(pairs, dtype=np.float64).reshape(k, N_PHOTO), NOISE_KEYS, axis=0)
    touch = np.zeros((k * NOISE_KEYS, N_TACTILE))
    total = np.zeros((k * NOISE_KEYS, 2))
    for s in range(SETTLE_STEPS):
        motors = batch.step(touch, photo)
        if s >= SETTLE_STEPS - AVERAGE_STEPS:
            total += motors
    return (total / AVERAGE_STEPS).reshape(k, NOISE_KEYS, 2).mean(axis=1)


def _normalised(rphi: np.ndarray) -> np.ndarray:
    return np.column_stack([rphi[:, 0] / ARENA_RADIUS, rphi[:, 1] / (2 * np.pi)])


def _delta(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Normalised moves from (r, φ) ``a`` to ``b``, φ the short way round."""
    d = b - a
    d[:, 1] = np.mod(d[:, 1] + np.pi, 2 * np.pi) - np.pi
    return _normalised(d)


@dataclasses.dataclass(frozen=True)
class Field:
    """The predicted move from each grid point: ``moves`` (R, F, 2) in (Δr, Δφ); NaN where
    unreachable; ``attractors`` (A, 2) in (r, φ), and ``shares`` (A,) the fraction of the
    reachable grid points whose path ends at each (the dominant one first)."""

    moves: np.ndarray
    attractors: np.ndarray
    shares: np.ndarray


class Predictor:
    """The predicted next (r, φ) of the left eye from any pose: the region it sees there, the
    network's clamped response to it, the drive's kinematics."""

    def __init__(
        self,
        network: Network,
        eyes: Eyes,
        wall_height: float,
        params: NetworkParams | None = None,
        world: WorldParams | None = None,
    ) -> None:
        self.network, self.eyes, self.wall_height = network, eyes, wall_height
        self.params = params
        self.world = world or WorldParams()
        self._cache: dict[tuple[float, float], np.ndarray] = {}
        self._reader = EyeReader(eyes, wall_height)

    def close(self) -> None:
        """Release the simulated robots it reads the eyes with."""
        self._reader.close()

    def __enter__(self) -> Predictor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def motors(self, seen: np.ndarray) -> np.ndarray:
        """(N, 2) the clamped response to each (left, right) pair ``seen`` (N, 2)."""
        keys = [tuple(pair) for pair in np.asarray(seen).tolist()]
        new = sorted({key for key in keys if key not in self._cache})
        if new:
            responses = clamped_motors(self.network, np.array(new), self.params)
            self._cache.update(zip(new, responses, strict=True))
        return np.array([self._cache[key] for key in keys]).reshape(-1, 2)

    def step(self, poses: np.ndarray) -> np.ndarray:
        """(N, 3) the poses one control timestep on."""
        seen = self._reader.read(poses)
        return step_pose(poses, self.motors(seen), self.world.control_dt, self.world)


def predicted_field(grid: Grid, predictor: Predictor) -> Field:
    """The predicted move from every reachable grid point, and the attractors the field leads to
    from all of them (followed for FOLLOW_STEPS steps)."""
    r, phi = grid.points()
    poses = pose_at(r, phi, predictor.eyes.mount, 0)
    ok = _reachable(poses)
    start = eye_rphi(poses[ok], predictor.eyes.mount)
    moved = predictor.step(poses[ok])
    moves = np.full((len(r), 2), np.nan)
    moves[ok] = _delta(start, eye_rphi(moved, predictor.eyes.mount))
    current = moved
    for _ in range(FOLLOW_STEPS):
        current = predictor.step(current)
    ends = eye_rphi(current, predictor.eyes.mount)
    centres, sizes = _clusters(ends)
    return Field(moves.reshape(len(grid.r), len(grid.phi), 2), centres, sizes / len(ends))


def _clusters(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, 2) the centres of the clusters of ``points`` (N, 2) (r, φ), largest first, and (A,)
    how many points each holds."""
    normal = _normalised(points)
    left = np.ones(len(points), dtype=bool)
    centres, sizes = [], []
    while left.any():
        seed = normal[np.flatnonzero(left)[0]]
        d = normal - seed
        d[:, 1] = np.mod(d[:, 1] + 0.5, 1.0) - 0.5
        near = left & (np.hypot(d[:, 0], d[:, 1]) < ATTRACTOR_RADIUS)
        members = points[near]
        angle = np.angle(np.exp(1j * members[:, 1]).mean()) % (2 * np.pi)
        centres.append([members[:, 0].mean(), angle])
        sizes.append(near.sum())
        left &= ~near
    order = np.argsort(sizes, kind="stable")[::-1]
    return np.array(centres)[order].reshape(-1, 2), np.array(sizes)[order]


def agreement(trajectories: np.ndarray, predictor: Predictor) -> dict[str, float]:
    """How well the predicted field foretells simulated trials: over every step of
    ``trajectories`` (T + 1, N, 3) where the robot's eye moved, the mean cosine between the
    empirical and the predicted move in the normalised (r / 20, φ / 2π) space (0 where the field
    predicts none), and the fraction of those steps within 45 degrees; ``still_steps`` the steps
    left out, where the eye did not move."""
    before = trajectories[:-1].reshape(-1, 3)
    after = trajectories[1:].reshape(-1, 3)
    mount = predictor.eyes.mount
    start = eye_rphi(before, mount)
    empirical = _delta(start, eye_rphi(after, mount))
    predicted = _delta(start, eye_rphi(predictor.step(before), mount))
    a, b = np.hypot(*empirical.T), np.hypot(*predicted.T)
    moving = a > STILL
    # A step the field predicts no move for, where the robot moved, agrees not at all.
    cosine = np.zeros(int(moving.sum()))
    both = b[moving] > STILL
    e, p = empirical[moving][both], predicted[moving][both]
    cosine[both] = (e * p).sum(axis=1) / (a[moving][both] * b[moving][both])
    if not moving.any():
        return {"mean_cosine": None, "within_45_degrees": None, "steps": 0, "still_steps": 0}
    return {
        "mean_cosine": float(cosine.mean()),
        "within_45_degrees": float((cosine > np.cos(np.pi / 4)).mean()),
        "steps": int(moving.sum()),
        "still_steps": int((~moving).sum()),
    }
