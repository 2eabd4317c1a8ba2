"""The simulation backend: the HAL API over ``model.world.World``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
from mujoco.batch import SimulationError

from sagabot.hal.api import Backend, HalError, HalFault, Sensors
from sagabot.hal.checks import checked_array, checked_poses
from sagabot.model import noise
from sagabot.model.eyes import SUPERSAMPLE
from sagabot.model.params import MAX_CENTRE_DISTANCE, WALL_HEIGHT, WALL_HEIGHT_RANGE, WorldParams
from sagabot.model.world import ALL, World, WorldDiverged

if TYPE_CHECKING:
    from sagabot.model.render import TrialRecorder

PhotoMode = Literal["rays", "camera"]


class SimBackend(Backend):
    """N simulated robots, each in its own arena.

    Args:
      n: number of robots.
      config: the world's physical parameters.
      nthread: threads stepping the batch (0: all CPUs); results do not depend on it.
      photo_mode: "rays" (``Batch.ray``, the default and the fast path) or "camera" (each eye
        rendered by a headless OpenGL camera and sampled from its pixels).
    """

    pose_source = "exact"

    def __init__(
        self,
        n: int,
        *,
        config: WorldParams | None = None,
        nthread: int = 0,
        photo_mode: PhotoMode = "rays",
    ) -> None:
        super().__init__(n)
        if config is not None and not isinstance(config, WorldParams):
            raise ValueError(f"config must be a WorldParams, got {type(config).__name__}")
        if isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 0:
            raise ValueError(f"nthread must be an int >= 0 (0: all CPUs), got {nthread!r}")
        if photo_mode not in ("rays", "camera"):
            raise ValueError(f"photo_mode must be 'rays' or 'camera', got {photo_mode!r}")
        if photo_mode == "camera" and config is not None and config.supersample != SUPERSAMPLE:
            raise ValueError(
                "photo_mode 'camera' samples the paper's 4 x 4 directions, got "
                f"config.supersample = {config.supersample}"
            )
        self.world = World(self.n, config=config, nthread=nthread)
        self.control_dt = self.world.config.control_dt
        self.photo_mode = photo_mode
        self._camera = None
        if photo_mode == "camera":
            from sagabot.model.camera import CameraEyes

            self._camera = CameraEyes.from_world(self.world)
        self._motors = np.zeros((self.n, 2))
        self._was_reset = False

    def _reset(self, poses: object, wall_heights: object, seeds: object) -> None:
        poses = checked_poses("poses", poses, self.n, MAX_CENTRE_DISTANCE)
        if wall_heights is None:
            wall_heights = WALL_HEIGHT
        if np.ndim(wall_heights) == 0:
            wall_heights = [wall_heights] * self.n
        low, high = (
            WALL_HEIGHT_RANGE[0],
            min(WALL_HEIGHT_RANGE[1], self.world.config.wall_height_max),
        )
        heights = checked_array("wall_heights", wall_heights, (self.n,), low=low, high=high)
        keys = _noise_keys(seeds, self.n)
        self.world.reset(poses, heights, keys)
        self._motors = np.zeros((self.n, 2))
        self._was_reset = True

    def recorder(self, robot: int = 0) -> TrialRecorder:
        """A recorder of robot ``robot``'s full state, step by step, to render the trial later
        (``sagabot.model.render.write_trial_video``): what only a simulation can offer."""
        from sagabot.model.render import TrialRecorder

        self._check_open()
        return TrialRecorder(self.world, robot=robot)

    def part(self, start: int, stop: int) -> Backend | None:
        """Robots ``start``..``stop - 1`` over this backend's world (``Backend.part``); None
        in camera mode, whose renderer reads the whole batch."""
        self._check_open()
        if not 0 <= start < stop <= self.n:
            raise ValueError(
                f"a part must be robots start..stop-1 of 0..{self.n - 1}, got {start}..{stop - 1}"
            )
        return None if self._camera else _Part(self, slice(start, stop))

    def _set_eyes(self, mount: np.ndarray, accept: np.ndarray) -> None:
        self.world.set_eyes(mount, accept)

    def _read(self) -> Sensors:
        photo = self._camera.photo(self.world) if self._camera else self.world.photo()
        return Sensors(tactile=self.world.tactile(), photo=photo)

    def _drive(self, motors: np.ndarray) -> None:
        self._motors = motors

    def _step(self) -> None:
        self._step_rows(self._motors, ALL)

    def _step_rows(self, motors: np.ndarray, rows: slice) -> None:
        if not self._was_reset:
            raise HalError("reset() must be called before the first step()")
        try:
            self.world.step(motors, rows)
        except (WorldDiverged, SimulationError) as error:
            self.world.stop()
            raise HalFault(f"simulation failed: {error}") from error

    def _pose(self) -> np.ndarray:
        return self.world.poses()

    def _close(self) -> None:
        self._motors = np.zeros((self.n, 2))
        self.world.stop()
        if self._camera is not None:
            self._camera.close()


class _Part(Backend):
    """Some robots of a ``SimBackend``, stepped, read and posed apart from the others."""

    pose_source = "exact"

    def __init__(self, whole: SimBackend, rows: slice) -> None:
        super().__init__(rows.stop - rows.start)
        self.control_dt = whole.control_dt
        self._whole = whole
        self._rows = rows
        self._motors = np.zeros((self.n, 2))

    def _check_open(self) -> None:
        super()._check_open()
        self._whole._check_open()

    def _reset(self, poses: object, wall_heights: object, seeds: object) -> None:
        raise HalError("reset the whole backend, not a part of it")

    def _set_eyes(self, mount: np.ndarray, accept: np.ndarray) -> None:
        raise HalError("set the eyes of the whole backend, not of a part of it")

    def _read(self) -> Sensors:
        world = self._whole.world
        return Sensors(tactile=world.tactile(self._rows), photo=world.photo(self._rows))

    def _drive(self, motors: np.ndarray) -> None:
        self._motors = motors

    def _step(self) -> None:
        self._whole._step_rows(self._motors, self._rows)

    def _pose(self) -> np.ndarray:
        return self._whole.world.poses(self._rows)

    def _close(self) -> None:
        """The whole backend's to stop and release."""


def _noise_keys(seeds: object, n: int) -> np.ndarray:
    """(n,) uint64 robot noise keys from one int seed or n per-robot seeds (non-negative ints).

    One seed s: robot i takes the i-th key of s's stream. Per-robot seeds: robot i takes the
    first key of its own seed's stream, so a robot with seed s draws the same noise in any batch
    (and as robot 0 under the single seed s).
    """
    if seeds is None:
        seeds = 0
    if np.ndim(seeds) == 0:
        if isinstance(seeds, bool) or not isinstance(seeds, int | np.integer) or seeds < 0:
            raise ValueError(
                f"seeds must be a non-negative int or shape ({n},) non-negative ints, got {seeds!r}"
            )
        return noise.robot_keys(int(seeds), n)
    array = np.asarray(seeds)
    if array.shape != (n,) or array.dtype.kind not in "iu" or (array < 0).any():
        raise ValueError(
            f"seeds must be a non-negative int or shape ({n},) non-negative ints, got "
            f"shape {array.shape} dtype {array.dtype}"
        )
    return np.array([noise.robot_keys(int(seed), 1)[0] for seed in array], dtype=np.uint64)
