"""Which photoreceptor samples see white, decided from the arena's geometry where that is certain.

Seen from inside its arena, a robot's eye sees three surfaces: the white floor (a plane at z = 0),
the black wall (the inner faces of the K panels: a convex K-gon around the centre, which lies
between its inscribed circle of radius ``d`` and the circle through its corners, ``R``) and the
white ceiling (from the wall's top up). A sample ray therefore sees black exactly when it leaves
the K-gon above the floor and below the wall's top. From an eye inside the inscribed circle it
leaves the K-gon between its exits from the two circles, at a height between theirs, ``z_in``
and ``z_out``; where both lie on the same side of the floor and of the wall's top by more than
``MARGIN``, the sample's colour is certain, and so is what MuJoCo's ``mj_ray`` returns for
it (its rounding errors are some 1e-16 m). The few samples left (and those of an eye beyond the
inscribed circle) are met with the K-gon itself, face by face. A sample still within
``MARGIN`` of an edge, or of an eye in a panel or out of the arena's heights, leaves its
robot *unsure*: the world casts that robot's rays with ``Batch.ray``. So every value is the one
MuJoCo's rays give, bit for bit, at a fraction of their cost (tests/test_sight.py compares the
two, on samples aimed at the edges too).

Everything is taken from the compiled model, and checked there: the panels' planes and extents,
the floor's and the ceiling's, and that nothing else is visible to the eyes.
"""

from __future__ import annotations

import mujoco
import numpy as np

#: Metres: a sample whose wall hit lies closer than this to the floor or to the wall's top, or an
#: eye closer than this to the inscribed circle, the floor or the wall's top, is left unsure.
MARGIN = 1e-9
#: A sample leaving the K-gon at a grazing angle (the cosine to its face's normal, of the
#: horizontal direction, below this) is left unsure: its hit height is ill-conditioned.
GRAZING = 1e-6
# The seams of the compiled model lie within rounding of where they are meant to be.
_ROUNDING = 1e-12


class Sight:
    """What the eyes of N robots see in the arena of ``model``: see the module's docstring.

    Args:
      model: the compiled world (``sagabot.model.mjcf``): floor, wall panels, ceiling, robot.
      walls: the wall panels' geom ids; ceiling, floor: those geoms' ids.
      geomgroup: (mjNGROUP,) the geom groups the eyes' rays see.
      white: (ngeom,) whether each geom looks white.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        walls: np.ndarray,
        ceiling: int,
        floor: int,
        geomgroup: np.ndarray,
        white: np.ndarray,
    ) -> None:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        _check_visible(model, {*walls.tolist(), ceiling, floor}, geomgroup)
        if white[walls].any() or not (white[floor] and white[ceiling]):
            raise RuntimeError("the eyes expect a white floor and ceiling and a black wall")
        frames = data.geom_xmat[walls].reshape(-1, 3, 3)
        if not np.allclose(frames[:, 2], [0, 0, 1], rtol=0, atol=_ROUNDING):
            raise RuntimeError("every wall panel must stand upright")
        normal = frames[:, :2, 0]  # each panel's local x: its outward normal
        size = model.geom_size[walls]
        plane = (normal * data.geom_xpos[walls, :2]).sum(axis=1) - size[:, 0]
        order = np.argsort(np.arctan2(normal[:, 1], normal[:, 0]))
        corners = _corners(normal[order], plane[order])
        if not (normal @ corners.T <= plane[:, None] + _ROUNDING).all():
            raise RuntimeError("the wall panels' inner faces must make a convex polygon")
        # Each face must reach past both of its corners (the panels overlap there).
        centre = normal[order] * plane[order, None]
        along = np.column_stack([-normal[order, 1], normal[order, 0]])
        reach = np.maximum(
            np.abs(((corners - centre) * along).sum(axis=1)),
            np.abs(((np.roll(corners, 1, axis=0) - centre) * along).sum(axis=1)),
        )
        if not (reach < size[order, 1] - MARGIN).all():
            raise RuntimeError("the wall panels must meet at the polygon's corners")
        self._inner = float(plane.min())
        outer = float(np.hypot(corners[:, 0], corners[:, 1]).max()) + MARGIN
        self._outer = outer
        self._normal = normal
        self._plane = plane
        floor_frame = data.geom_xmat[floor].reshape(3, 3)
        floor_size = model.geom_size[floor]
        if (
            model.geom_type[floor] != mujoco.mjtGeom.mjGEOM_PLANE
            or not np.allclose(floor_frame, np.eye(3), rtol=0, atol=_ROUNDING)
            or not all(
                s <= 0 or s - np.abs(data.geom_xpos[floor, i]) >= outer
                for i, s in enumerate(floor_size[:2])
            )
        ):
            raise RuntimeError("the floor must be a level plane under the whole arena")
        self._floor = float(data.geom_xpos[floor, 2])
        ceiling_frame = data.geom_xmat[ceiling].reshape(3, 3)
        if (
            model.geom_type[ceiling] != mujoco.mjtGeom.mjGEOM_CYLINDER
            or not np.allclose(ceiling_frame, np.eye(3), rtol=0, atol=_ROUNDING)
            or model.geom_size[ceiling, 0] - np.hypot(*data.geom_xpos[ceiling, :2]) < outer
        ):
            raise RuntimeError("the ceiling must be a level disc over the whole arena")
        self._ceiling_half = float(model.geom_size[ceiling, 1])
        self._wall_half = float(size[0, 2])
        if not np.allclose(size[:, 2], self._wall_half, rtol=0, atol=0):
            raise RuntimeError("every wall panel must have the same height")

    def set_heights(self, wall_z: np.ndarray, ceiling_z: np.ndarray) -> None:
        """Each robot's wall panels' centres' z, (N, K), and its ceiling centre's z, (N,):
        metres. Call it whenever they move."""
        bottom = wall_z.max(axis=1) - self._wall_half
        low = np.minimum(wall_z.min(axis=1) + self._wall_half, ceiling_z - self._ceiling_half)
        high = np.maximum(wall_z.max(axis=1) + self._wall_half, ceiling_z - self._ceiling_half)
        if (bottom > self._floor + _ROUNDING).any() or (high - low > _ROUNDING).any():
            raise RuntimeError("the wall must stand on the floor and reach the ceiling")
        self._top_low = low
        self._top_high = high

    def see(
        self,
        origins: tuple[np.ndarray, ...],
        directions: tuple[np.ndarray, ...],
        rows: slice = slice(None),
    ) -> tuple[np.ndarray, np.ndarray]:
        """Whether each sample of the robots ``rows`` sees white, and which robots are unsure.

        Arrays are shaped eye, sample, robot (the robots last, for numpy's inner loops).

        Args:
          origins: x, y, z of each eye, (2, R) each, metres in the world frame.
          directions: x, y, z of each sample's direction, (2, S, R) each.
          rows: the robots (of the N of ``set_heights``) whose eyes these are.

        Returns:
          white (2, S, R) bool, valid for the robots not unsure; unsure (R,) bool: robots with a
          sample too close to call, whose rays must be cast.
        """
        ex, ey, ez = origins
        ox, oy, oz = ex[:, None], ey[:, None], ez[:, None]
        vx, vy, vz = directions
        floor, top_low, top_high = self._floor, self._top_low[rows], self._top_high[rows]
        radius2 = ex * ex + ey * ey
        with np.errstate(divide="ignore", invalid="ignore"):  # unsure where NaN
            a = vx * vx + vy * vy
            b = ox * vx + oy * vy
            b2 = b * b
            t_in = (np.sqrt(b2 - a * (radius2 - self._inner**2)[:, None]) - b) / a
            t_out = (np.sqrt(b2 - a * (radius2 - self._outer**2)[:, None]) - b) / a
            z_in = oz + t_in * vz
            z_out = oz + t_out * vz
        low = np.minimum(z_in, z_out)
        high = np.maximum(z_in, z_out)
        black = (low > floor + MARGIN) & (high < top_low - MARGIN)
        white = (high < floor - MARGIN) | (low > top_high + MARGIN)
        # The circles bound nothing for an eye at or beyond the inscribed one: its samples are
        # met with the K-gon, unless it is in a panel (or at the floor or the wall's top).
        beyond = radius2 >= (self._inner - MARGIN) ** 2
        outside = (ez <= floor + MARGIN) | (ez >= top_low - MARGIN)
        if beyond.any():
            j, i = np.nonzero(beyond)
            slack = self._plane - (
                ex[j, i, None] * self._normal[:, 0] + ey[j, i, None] * self._normal[:, 1]
            )
            outside[j, i] |= slack.min(axis=1) < MARGIN
        unsure = outside.any(axis=0)
        left = (~(black | white) | beyond[:, None]) & ~unsure
        if left.any():
            j, k, i = np.nonzero(left)
            hit = self._polygon_heights(
                ex[j, i], ey[j, i], ez[j, i], vx[j, k, i], vy[j, k, i], vz[j, k, i]
            )
            seen = (hit < floor - MARGIN) | (hit > top_high[i] + MARGIN)
            sure = seen | ((hit > floor + MARGIN) & (hit < top_low[i] - MARGIN))
            white[j, k, i] = seen
            unsure[i[~sure]] = True
        return white, unsure

    def _polygon_heights(
        self,
        ox: np.ndarray,
        oy: np.ndarray,
        oz: np.ndarray,
        vx: np.ndarray,
        vy: np.ndarray,
        vz: np.ndarray,
    ) -> np.ndarray:
        """(M,) the height at which each of M rays leaves the wall's K-gon (NaN where it leaves
        at a grazing angle or never)."""
        nx, ny = self._normal[:, 0], self._normal[:, 1]
        slack = self._plane - (ox[:, None] * nx + oy[:, None] * ny)
        towards = vx[:, None] * nx + vy[:, None] * ny
        reach = np.where(towards > 0, slack / np.where(towards > 0, towards, 1.0), np.inf)
        face = reach.argmin(axis=1)
        steep = np.take_along_axis(towards, face[:, None], axis=1)[:, 0]
        t = reach[np.arange(len(face)), face]
        grazing = steep < GRAZING * np.sqrt(vx * vx + vy * vy)
        return np.where(grazing | ~np.isfinite(t), np.nan, oz + t * vz)


def _corners(normal: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(K, 2) the corner of each face with the next, faces in order of angle."""
    n2, p2 = np.roll(normal, -1, axis=0), np.roll(plane, -1)
    det = normal[:, 0] * n2[:, 1] - normal[:, 1] * n2[:, 0]
    x = (plane * n2[:, 1] - p2 * normal[:, 1]) / det
    y = (normal[:, 0] * p2 - n2[:, 0] * plane) / det
    return np.column_stack([x, y])


def _check_visible(model: mujoco.MjModel, arena: set[int], geomgroup: np.ndarray) -> None:
    """Raise unless the arena's geoms are all that ``mj_ray`` considers with ``geomgroup``."""
    for g in range(model.ngeom):
        matid = model.geom_matid[g]
        alpha = model.mat_rgba[matid, 3] if matid >= 0 else model.geom_rgba[g, 3]
        plane = model.geom_type[g] in (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD)
        group = min(mujoco.mjNGROUP - 1, max(0, int(model.geom_group[g])))
        visible = alpha != 0 and (plane or geomgroup[group])
        if visible != (g in arena):
            raise RuntimeError(
                f"geom {g} ({model.geom(g).name!r}) is {'' if visible else 'in'}visible to the "
                "eyes, and the sight model expects exactly the floor, the wall and the ceiling"
            )


__all__ = ["GRAZING", "MARGIN", "Sight"]
