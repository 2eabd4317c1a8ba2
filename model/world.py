"""N robots, each alone in its own arena with its own wall height, stepped as one MuJoCo batch.

This is the fast path under the HAL: methods take and give (N, ...) arrays in arena units and
radians and check nothing (the HAL checks). A control timestep is ``config.physics_substeps``
physics substeps run by one ``Batch.step`` call on the batch's C thread pool; the photoreceptors
read what ``Batch.ray`` gives for all N x 32 sample rays, decided from the arena's geometry
(``sagabot.model.sight``) and cast only where that is too close to call. Results are
bit-identical for any thread count, and robot k of a batch behaves exactly as the same robot
(same pose, wall height, eyes and noise key) alone.
"""

from __future__ import annotations

import threading

import mujoco
import numpy as np
from mujoco.batch import Batch

from sagabot.model import eyes, noise
from sagabot.model.mjcf import EYE_GROUPS, TACTILE_NAMES, arena_geom_ids, arena_geom_z, build_model
from sagabot.model.params import ARENA_RADIUS, WALL_HEIGHT, WorldParams
from sagabot.model.sight import Sight
from sagabot.model.spec.planar import ROOT_JOINTS

_NOISE_CHANNELS = 5  # left wheel, right wheel, push x, push y, push yaw
# MuJoCo resets a simulation whose state turns non-finite and only counts a warning: a robot
# would jump back to the arena's centre, so these counters are checked after every step.
_DIVERGENCE_WARNINGS = [
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADCTRL),
]
#: How many control timesteps at top speed a robot skipping collision detection keeps from the
#: wall: it steps one, and the margin covers pushes and rebounds.
_FREE_MARGIN = 2.0
_NO_CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
#: Every robot of the batch, as the ``rows`` of a method.
ALL = slice(None)
#: Eye settings of a new world, until set_eyes: radians.
DEFAULT_MOUNT = np.pi / 4
DEFAULT_ACCEPT = np.pi / 4


class WorldDiverged(RuntimeError):
    """Some robots' simulations became numerically unstable; the world must be reset."""

    def __init__(self, robots: np.ndarray, step: int) -> None:
        self.robots = robots
        shown = ", ".join(str(i) for i in robots[:8]) + (", ..." if len(robots) > 8 else "")
        super().__init__(
            f"the physics of {len(robots)} robot(s) ({shown}) became unstable at control "
            f"timestep {step}; reset the world"
        )


def quat_to_yaw(quat: np.ndarray) -> np.ndarray:
    """(N,) heading about z of (N, 4) unit quaternions (w, x, y, z)."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of (N, 4) unit quaternions (w, x, y, z)."""
    return np.stack([np.stack(row, -1) for row in _rotation(quat)], -2)


def _rotation(quat: np.ndarray) -> list[list[np.ndarray]]:
    """The rotation matrices of (N, 4) unit quaternions as rows of (N,) entries."""
    w, x, y, z = (quat[..., i] for i in range(4))
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]


def _reach(model: mujoco.MjModel, robot: int) -> float:
    """Metres: how far from the robot's origin any geom of it can reach in the plane, whatever
    its joints (each geom's body's offset from its parent, up to the robot, plus the geom's
    offset and bounding radius)."""
    reach = 0.0
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if int(model.body_rootid[body]) != robot:
            continue
        extent = float(np.linalg.norm(model.geom_pos[g][:2])) + float(model.geom_rbound[g])
        while body != robot:
            extent += float(np.linalg.norm(model.body_pos[body][:2]))
            body = int(model.body_parentid[body])
        reach = max(reach, extent)
    return reach


def _yaw_quat(heading: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) of headings about z."""
    half = np.asarray(heading) / 2
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=-1)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles in (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2 * np.pi)


class World:
    """A batch of N robots in N arenas.

    Stepping, sensing and poses take the robots ``rows`` (a slice; default ``ALL``): one
    thread may step some robots while another reads the sensors and poses of others, and each
    robot's results do not depend on how its batch is cut into rows.

    Args:
      n: number of robots.
      config: the physical parameters; defaults to ``WorldParams``.
      nthread: threads of the batch's pool (0: all CPUs). Results do not depend on it.
    """

    def __init__(self, n: int, *, config: WorldParams | None = None, nthread: int = 0) -> None:
        self.config = WorldParams() if config is None else config
        self.n = n
        self.model = build_model(self.config)
        m = self.model
        self.batch = Batch(m, n, nthread=nthread)
        # One Batch call at a time: each reports its failures through the batch's status.
        self._calls = threading.Lock()
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._xfrc = self.batch.bind("xfrc_applied")
        # Wall heights are per-simulation model fields: the panels' and ceiling's z, and the
        # arena body's bounding volumes (which follow its geoms, all moved by the same amount).
        self._walls, self._ceiling = arena_geom_ids(m)
        self._geom_pos = self.batch.expand("geom_pos")
        arena = m.body("arena").id
        self._arena_bvh = slice(
            int(m.body_bvhadr[arena]), int(m.body_bvhadr[arena] + m.body_bvhnum[arena])
        )
        self._bvh = self.batch.expand("bvh_aabb")
        self._compiled_wall_z = float(m.geom_pos[self._walls[0], 2])
        if not (
            np.allclose(m.body_ipos[arena], 0) and np.allclose(m.body_iquat[arena], [1, 0, 0, 0])
        ):
            raise RuntimeError(
                "the arena body's inertial frame must be its own (see model/mjcf.py)"
            )
        self._sensordata = self.batch.bind("sensordata")
        self._robot = m.body("robot").id
        # The root: a free joint (x, y, z, quaternion) on wheels, or the planar drive's slides
        # and hinge (x, y, heading), consecutive in qpos.
        self._planar = self.config.drive == "planar"
        self._root_q = int(m.joint(ROOT_JOINTS[0] if self._planar else "root").qposadr[0])
        self._tactile_adr = np.array([int(m.sensor(name).adr[0]) for name in TACTILE_NAMES])
        # Which geoms are white, from the model's own materials: rays and pixels agree by design.
        rgba = np.where(m.geom_matid[:, None] >= 0, m.mat_rgba[m.geom_matid], m.geom_rgba)
        self._white = np.append(rgba[:, :3].mean(axis=1) > 0.5, False)  # index -1: a miss
        self._geomgroup = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self._geomgroup[list(EYE_GROUPS)] = 1
        #: What the eyes see, decided from the arena's geometry where that is certain.
        self.sight = Sight(
            m, self._walls, self._ceiling, m.geom("floor").id, self._geomgroup, self._white[:-1]
        )
        self.sight.set_heights(
            self._geom_pos[:, self._walls, 2], self._geom_pos[:, self._ceiling, 2]
        )
        self._initial_qpos = m.qpos0.copy()
        c = self.config
        mass = float(m.body_subtreemass[self._robot])
        yaw_inertia = float(m.body_inertia[self._robot][2])
        accel = c.top_speed * c.scale / c.control_dt
        spin = 2 * c.top_speed / c.wheel_base / c.control_dt
        self._push_scale = c.motion_noise * np.array(
            [mass * accel, mass * accel, yaw_inertia * spin]
        )
        # The planar robot touches nothing but the wall: a robot that cannot reach it within a
        # control timestep skips collision detection, which finds nothing there anyway.
        self._flags = self.batch.expand("opt.disableflags") if self._planar else None
        self._base_flags = int(m.opt.disableflags)
        margin = _FREE_MARGIN * c.top_speed * c.control_dt
        self._free_radius = (ARENA_RADIUS - margin) * c.scale - _reach(m, self._robot)
        self.wall_heights = np.full(n, WALL_HEIGHT)
        self.set_eyes(np.full(n, DEFAULT_MOUNT), np.full(n, DEFAULT_ACCEPT))
        self.keys = noise.robot_keys(0, n)
        self._clock = np.zeros(n, dtype=np.uint64)  # control timesteps each robot has taken

    def reset(self, poses: np.ndarray, wall_heights: np.ndarray, keys: np.ndarray) -> None:
        """Put robot i at rest at poses[i] = (x, y, heading) in an arena of wall_heights[i]."""
        s = self.config.scale
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        q = np.broadcast_to(self._initial_qpos, self._qpos.shape).copy()
        q[:, self._root_q] = poses[:, 0] * s
        q[:, self._root_q + 1] = poses[:, 1] * s
        if self._planar:
            q[:, self._root_q + 2] = poses[:, 2]
        else:
            q[:, self._root_q + 2] = 0.0
            q[:, self._root_q + 3 : self._root_q + 7] = _yaw_quat(poses[:, 2])
        self._qpos[:] = q
        self._qvel[:] = 0.0
        self.stop()
        self.wall_heights = np.asarray(wall_heights, dtype=np.float64).copy()
        wall_z, ceiling_z = arena_geom_z(self.wall_heights, self.config)
        self._geom_pos[:, self._walls, 2] = wall_z[:, None]
        self._geom_pos[:, self._ceiling, 2] = ceiling_z
        shift = wall_z - self._compiled_wall_z
        self._bvh[:, self._arena_bvh, 2] = self.model.bvh_aabb[self._arena_bvh, 2] + shift[:, None]
        self.sight.set_heights(
            self._geom_pos[:, self._walls, 2], self._geom_pos[:, self._ceiling, 2]
        )
        self.keys = np.asarray(keys, dtype=np.uint64).copy()
        self._clock[:] = 0
        self.batch.forward()

    @property
    def samples(self) -> int:
        """Sample directions per photoreceptor (``config.supersample`` squared; the paper's 16)."""
        return self.config.supersample**2

    @property
    def steps(self) -> int:
        """Control timesteps taken since the reset (by the robots furthest on)."""
        return int(self._clock.max()) if self.n else 0

    def set_eyes(self, mount: np.ndarray, accept: np.ndarray) -> None:
        """Set each robot's mounting and acceptance angle, (N,) radians each."""
        self.mount = np.asarray(mount, dtype=np.float64).copy()
        self.accept = np.asarray(accept, dtype=np.float64).copy()
        origins, directions = eyes.eye_rays_body(self.mount, self.accept, self.config.supersample)
        self._eye_origins = origins * self.config.scale
        self._eye_dirs = directions.reshape(self.n, 2 * self.samples, 3)
        # The same, one array per axis shaped eye, sample, robot, for the sight's fast path.
        self._eye_origin_axes = tuple(self._eye_origins[..., i].T.copy() for i in range(3))
        self._eye_dir_axes = tuple(directions[..., i].transpose(1, 2, 0).copy() for i in range(3))

    def step(self, motors: np.ndarray, rows: slice = ALL) -> None:
        """Advance the robots ``rows`` one control timestep with their (R, 2) wheel commands in
        [-1, 1] (left, right)."""
        c = self.config
        u = noise.uniform(self.keys[rows], self._clock[rows], _NOISE_CHANNELS)
        command = np.clip(motors + c.motor_noise * u[:, :2], -1.0, 1.0)
        self._ctrl[rows, :2] = command * c.wheel_speed_max
        push = u[:, 2:] * self._push_scale
        self._xfrc[rows, self._robot, 0] = push[:, 0]
        self._xfrc[rows, self._robot, 1] = push[:, 1]
        self._xfrc[rows, self._robot, 5] = push[:, 2]
        start, stop, _ = rows.indices(self.n)
        ids = None if (start, stop) == (0, self.n) else np.arange(start, stop, dtype=np.int32)
        if self._flags is not None:
            q = self._qpos[rows, self._root_q : self._root_q + 2]
            free = np.hypot(q[:, 0], q[:, 1]) < self._free_radius
            base = self._base_flags
            self._flags[rows] = np.where(free, base | _NO_CONTACT, base)
        with self._calls:
            self.batch.step(ids, nstep=c.physics_substeps)
        self._clock[rows] += 1
        diverged = (self.batch.warning[rows, _DIVERGENCE_WARNINGS, 1] > 0).any(axis=1)
        if diverged.any():
            raise WorldDiverged(np.flatnonzero(diverged) + start, int(self._clock[rows].max()))

    def stop(self) -> None:
        """Zero every wheel command and push at once."""
        self._ctrl[:] = 0.0
        self._xfrc[:] = 0.0

    def poses(self, rows: slice = ALL) -> np.ndarray:
        """(R, 3) x, y (arena units, centre at the origin) and heading (radians, in (-pi, pi])
        of the robots ``rows``."""
        if self._planar:
            q = self._qpos[rows, self._root_q : self._root_q + 3]
            return np.column_stack([q[:, :2] / self.config.scale, _wrap(q[:, 2])])
        q = self._qpos[rows, self._root_q : self._root_q + 7]
        return np.column_stack([q[:, :2] / self.config.scale, quat_to_yaw(q[:, 3:7])])

    def _root(self, rows: slice | np.ndarray = ALL) -> tuple[np.ndarray, np.ndarray]:
        """(R, 3) positions, metres, and (R, 4) orientations (w, x, y, z) of the robots' bodies."""
        if self._planar:
            q = self._qpos[rows, self._root_q : self._root_q + 3]
            return np.column_stack([q[:, :2], np.zeros(len(q))]), _yaw_quat(q[:, 2])
        q = self._qpos[rows, self._root_q : self._root_q + 7]
        return q[:, :3], q[:, 3:7]

    def tactile(self, rows: slice = ALL) -> np.ndarray:
        """(R, 6) uint8 of the robots ``rows``: 1 where a touch sensor feels contact (FB, BB,
        FRW, BRW, BLW, FLW)."""
        return (self._sensordata[rows, self._tactile_adr] > 0).astype(np.uint8)

    def eye_rays(self, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World-frame sample rays, metres: origins (R, 2, 3) and directions (R, 2, 16, 3) of
        the robots ``rows`` (default: all N), each robot's exactly as in the whole batch."""
        position, quat = self._root(ALL if rows is None else rows)
        eye_origins, eye_dirs = self._eye_origins, self._eye_dirs
        if rows is not None:
            eye_origins, eye_dirs = eye_origins[rows], eye_dirs[rows]
        rot_t = quat_to_mat(quat).transpose(0, 2, 1)
        origins = eye_origins @ rot_t + position[:, None, :]
        directions = (eye_dirs @ rot_t).reshape(len(quat), 2, self.samples, 3)
        return origins, directions

    def photo(self, rows: slice = ALL) -> np.ndarray:
        """(R, 2) left and right photoreceptor values of the robots ``rows``, each one of the 17
        levels k/16 (k/s² of s x s samples, ``config.supersample``).

        Exactly what ``Batch.ray`` gives for the eye rays (``eye_rays``): the arena's geometry
        decides every sample it can (``sagabot.model.sight``), and the rays of the robots with
        a sample too close to call are cast."""
        position, quat = self._root(rows)
        rot = _rotation(quat)
        eo = [axis[:, rows] for axis in self._eye_origin_axes]
        ed = [axis[:, :, rows] for axis in self._eye_dir_axes]
        origins = tuple(
            r[0] * eo[0] + r[1] * eo[1] + r[2] * eo[2] + position[:, i] for i, r in enumerate(rot)
        )
        directions = tuple(r[0] * ed[0] + r[1] * ed[1] + r[2] * ed[2] for r in rot)
        white, unsure = self.sight.see(origins, directions, rows)
        if unsure.any():
            cast = np.flatnonzero(unsure)
            white[:, :, cast] = self.cast_sight(cast + rows.indices(self.n)[0]).transpose(1, 2, 0)
        return np.ascontiguousarray(white.sum(axis=1).T) / self.samples

    def cast_sight(self, rows: np.ndarray | None = None) -> np.ndarray:
        """(R, 2, 16) whether each sample of the robots ``rows`` (default: all) sees white, by
        casting its ray (``Batch.ray``): the reference that ``photo`` reproduces."""
        origins, directions = self.eye_rays(rows)
        n = len(origins)
        with self._calls:
            _, geomid = self.batch.ray(
                np.repeat(origins, self.samples, axis=1),
                directions.reshape(n, 2 * self.samples, 3),
                geomgroup=self._geomgroup,
                ids=rows,
            )
        return self._white[geomid].reshape(n, 2, self.samples)


__all__ = ["ALL", "World", "WorldDiverged", "quat_to_mat", "quat_to_yaw"]
