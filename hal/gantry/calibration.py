"""The gantry head's camera: its calibration, where each photoreceptor sample falls in its frame,
and (for the emulator) a MuJoCo rendering of that frame from a head pose.

A real head carries one camera, or several whose images a capture device tiles into one frame;
either way the frame is cut into pinhole *views*, each with its own intrinsics and
camera-to-head transform, described by a calibration file (TOML):

    width = 192                  # frame size, pixels
    height = 192
    threshold = 0.5              # grey level above which a pixel counts as white

    [[views]]
    name = "front"
    fx = 40.3                    # focal lengths and principal point, frame pixels
    fy = 40.3
    cx = 48.0
    cy = 48.0
    crop = [0, 0, 96, 96]        # x0, y0, width, height: the part of the frame this view fills
    position = [0.0, 0.0, 3.0]   # the camera's centre in the head frame, arena units
    rotation = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    # head-from-camera rotation, by rows: its columns are the camera's x, y, z axes in the head
    # frame (the camera looks along -z, x right, y up; model/camera.py has the conventions)

The head frame is the robot's body frame: x forward, y to the left, z up, origin on the floor
under the head's pan axis. A photoreceptor's 16 sample directions (model/eyes.py, the same as the
simulator's) are turned into each view's camera frame and projected through its intrinsics
(model.camera.project); each sample is read from the view that sees it most squarely. The
projection treats the directions as seen from the camera's centre: a camera on the pan axis sees
the arena from the robot's centre, not from the photoreceptor's place on the body rim (a parallax
of at most the robot's radius, which shrinks with the distance to what is seen).
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import mujoco
import numpy as np

from sagabot.files.config import (
    ConfigError,
    from_table,
    hook,
    is_int,
    load_file,
    save_file,
    to_table,
    toml_text,
)
from sagabot.model import eyes
from sagabot.model.camera import (
    EYE_CAMERAS,
    WHITE_THRESHOLD,
    Intrinsics,
    eye_renderer,
    photo_from_samples,
    project,
    sample_pixels,
)
from sagabot.model.mjcf import build_model, set_wall_height
from sagabot.model.params import ARENA_RADIUS, EYE_HEIGHT, WALL_HEIGHT, WorldParams

#: Pixels a sample must keep from the edge of its view's crop.
EDGE_MARGIN_PX = 1.0
#: The emulated head: four views, front, left, back and right, each this field of view.
RIG_FOV = math.radians(100.0)
RIG_TILE = 96
_SCENE = mujoco.mjtCatBit.mjCAT_STATIC | mujoco.mjtCatBit.mjCAT_DYNAMIC
_ROTATION_TOLERANCE = 1e-6
#: The first line of a calibration file written by ``Calibration.save``.
FILE_HEADER = "# sagabot camera calibration (format: hal/gantry/calibration.py)\n"
#: Where errors in a calibration that comes from no file say it came from.
SOURCE = "calibration"

__all__ = [
    "Calibration",
    "CalibrationError",
    "HeadCamera",
    "View",
    "head_arena_points",
    "photo_from_frame",
    "view_rotation",
]


class CalibrationError(ConfigError):
    """A calibration file or value is not what the camera needs; the message says which key."""


def view_rotation(yaw: float) -> np.ndarray:
    """(3, 3) head-from-camera rotation of a horizontal camera looking at azimuth ``yaw`` (radians
    from the head's forward axis, positive to the left)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[s, 0.0, -c], [-c, 0.0, -s], [0.0, 1.0, 0.0]])


@dataclasses.dataclass(frozen=True)
class View:
    """One pinhole view of the head's frame."""

    name: str
    intrinsics: Intrinsics
    """fx, fy, cx, cy in frame pixels; width and height those of the crop."""
    crop: tuple[int, int, int, int]
    """x0, y0, width, height: the region of the frame the view fills, pixels."""
    position: np.ndarray
    """(3,) the camera's centre in the head frame, arena units."""
    rotation: np.ndarray
    """(3, 3) head-from-camera rotation; columns the camera's x, y, z axes."""

    def contains(self, pixels: np.ndarray, margin: float = EDGE_MARGIN_PX) -> np.ndarray:
        """(...) whether (..., 2) pixel coordinates lie in the crop, ``margin`` from its edge."""
        x0, y0, w, h = self.crop
        u, v = pixels[..., 0], pixels[..., 1]
        with np.errstate(invalid="ignore"):
            return (
                (u >= x0 + margin)
                & (u <= x0 + w - margin)
                & (v >= y0 + margin)
                & (v <= y0 + h - margin)
            )


_Row = tuple[float, float, float]


@dataclasses.dataclass(frozen=True, kw_only=True)
class _ViewTable:
    """One ``[[views]]`` table of a calibration file: a ``View`` as the file holds it."""

    name: str = ""
    """Left out: ``view{k}``, k its place among the views."""
    fx: float
    fy: float
    cx: float
    cy: float
    crop: tuple[int, int, int, int]
    position: _Row
    rotation: tuple[_Row, _Row, _Row]

    def view(self, k: int) -> View:
        return View(
            name=self.name or f"view{k}",
            intrinsics=Intrinsics(self.fx, self.fy, self.cx, self.cy, self.crop[2], self.crop[3]),
            crop=self.crop,
            position=np.array(self.position),
            rotation=np.array(self.rotation),
        )

    @classmethod
    def of(cls, view: View) -> _ViewTable:
        i = view.intrinsics
        return cls(
            name=str(view.name),
            fx=float(i.fx),
            fy=float(i.fy),
            cx=float(i.cx),
            cy=float(i.cy),
            crop=tuple(int(v) for v in view.crop),
            position=tuple(float(v) for v in view.position),
            rotation=tuple(tuple(float(v) for v in row) for row in view.rotation),
        )


def _views_from_tables(tables: tuple[_ViewTable, ...]) -> tuple[View, ...]:
    return tuple(table.view(k) for k, table in enumerate(tables))


def _views_to_tables(views: tuple[View, ...]) -> tuple[_ViewTable, ...]:
    return tuple(_ViewTable.of(view) for view in views)


@dataclasses.dataclass(frozen=True)
class Calibration:
    """The head camera's calibration: the frame's size, its views and the white threshold."""

    width: int
    height: int
    views: tuple[View, ...] = dataclasses.field(
        metadata=hook(
            file_type=tuple[_ViewTable, ...], read=_views_from_tables, write=_views_to_tables
        )
    )
    threshold: float = WHITE_THRESHOLD

    def __post_init__(self) -> None:
        for key, value in (("width", self.width), ("height", self.height)):
            if not is_int(value) or value < 1:
                raise CalibrationError(
                    f"must be a positive integer of pixels, got {value!r}", where=key
                )
        if not self.views:
            raise CalibrationError(
                "must hold at least one view ([[views]]), got none", where="views"
            )
        if not 0.0 < self.threshold < 1.0:
            raise CalibrationError(f"must be in (0, 1), got {self.threshold!r}", where="threshold")
        for k, view in enumerate(self.views):
            where = f"views[{k}]"
            x0, y0, w, h = view.crop
            if x0 < 0 or y0 < 0 or w < 2 or h < 2 or x0 + w > self.width or y0 + h > self.height:
                raise CalibrationError(
                    f"must lie inside the {self.width} x {self.height} frame and be at least 2 x 2 "
                    f"pixels, got {list(view.crop)} (view {view.name!r})",
                    where=f"{where}.crop",
                )
            i = view.intrinsics
            for key, value, good in (
                ("fx", i.fx, i.fx > 0),
                ("fy", i.fy, i.fy > 0),
                ("cx", i.cx, math.isfinite(i.cx)),
                ("cy", i.cy, math.isfinite(i.cy)),
            ):
                if not good:
                    problem = "must be > 0" if key in ("fx", "fy") else "must be finite"
                    raise CalibrationError(
                        f"{problem}, got {value!r} (view {view.name!r})", where=f"{where}.{key}"
                    )
            r = view.rotation
            if r.shape != (3, 3) or not (
                np.allclose(r.T @ r, np.eye(3), atol=_ROTATION_TOLERANCE) and np.linalg.det(r) > 0
            ):
                raise CalibrationError(
                    f"must be a 3 x 3 rotation matrix (orthonormal, det +1), got {r.tolist()} "
                    f"(view {view.name!r})",
                    where=f"{where}.rotation",
                )

    @classmethod
    def emulated(cls, tile: int = RIG_TILE, fov: float = RIG_FOV) -> Calibration:
        """The emulated head: four square views of ``fov`` (front, left, back, right) from the
        pan axis at eye height, tiled 2 x 2 into a frame of 2 ``tile`` pixels a side. Together
        they see every direction any photoreceptor setting samples."""
        f = 0.5 * tile / math.tan(0.5 * fov)
        views = []
        for k, (name, yaw) in enumerate(
            (("front", 0.0), ("left", 0.5 * math.pi), ("back", math.pi), ("right", -0.5 * math.pi))
        ):
            x0, y0 = (k % 2) * tile, (k // 2) * tile
            views.append(
                View(
                    name=name,
                    intrinsics=Intrinsics(f, f, x0 + 0.5 * tile, y0 + 0.5 * tile, tile, tile),
                    crop=(x0, y0, tile, tile),
                    position=np.array([0.0, 0.0, EYE_HEIGHT]),
                    rotation=view_rotation(yaw),
                )
            )
        return cls(width=2 * tile, height=2 * tile, views=tuple(views))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Calibration:
        """Read a calibration file (format in the module docstring)."""
        return load_file(cls, path, error=CalibrationError, what="calibration file")

    @classmethod
    def from_dict(cls, data: dict, *, source: str = SOURCE) -> Calibration:
        """Check and build a calibration from parsed TOML (errors name ``source``)."""
        return from_table(cls, data, source=source, error=CalibrationError)

    def to_dict(self) -> dict:
        """Plain data of the file, every key written out; ``from_dict`` reads it back."""
        return to_table(self)

    def to_toml(self) -> str:
        """The calibration file's text."""
        return toml_text(self, header=FILE_HEADER)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the calibration file atomically."""
        return save_file(self, path, header=FILE_HEADER)

    def eye_pixels(
        self,
        mount: float,
        accept: float,
        *,
        pose: np.ndarray | None = None,
        wall_height: float = WALL_HEIGHT,
    ) -> np.ndarray:
        """(2, 16, 2) frame pixels (u, v) of the left and right photoreceptors' 16 samples.

        Without ``pose`` the samples are directions seen from the camera's centre (what is seen
        far away). With the head's ``pose`` (x, y, heading) each sample's ray is cast from the
        photoreceptor's place on the body to the arena (floor, wall of radius ARENA_RADIUS,
        ceiling at ``wall_height``), and the pixel is where the camera sees that point: no
        parallax between the photoreceptor and the camera. Each sample is read from the view in
        which it lies farthest in front of the camera.

        Raises:
          CalibrationError: a sample falls in no view (the camera cannot see it).
        """
        origins, directions = eyes.eye_rays_body(np.array([mount]), np.array([accept]))
        directions = directions[0]  # (2, 16, 3), head frame
        points = None
        if pose is not None:
            origins = np.broadcast_to(origins[0][:, None, :], directions.shape)
            points = head_arena_points(origins, directions, pose, wall_height)
        pixels = np.full(directions.shape[:-1] + (2,), np.nan)
        best_depth = np.full(directions.shape[:-1], -np.inf)
        for view in self.views:
            seen = directions if points is None else points - view.position
            cam = seen @ view.rotation  # rows: (R^T v)^T
            depth = -cam[..., 2] / np.linalg.norm(cam, axis=-1)
            uv = project(cam, view.intrinsics)
            better = view.contains(uv) & (depth > best_depth)
            pixels[better] = uv[better]
            best_depth[better] = depth[better]
        missing = np.isnan(pixels[..., 0])
        if missing.any():
            side, sample = (int(v) for v in np.argwhere(missing)[0])
            raise CalibrationError(
                f"the camera does not see the {('left', 'right')[side]} photoreceptor's sample "
                f"{sample} at mount {mount:.4f} rad, accept {accept:.4f} rad: its direction falls "
                f"in none of the views {[v.name for v in self.views]}"
            )
        return pixels


def head_arena_points(
    origins: np.ndarray, directions: np.ndarray, pose: np.ndarray, wall_height: float
) -> np.ndarray:
    """(..., 3) head-frame points where head-frame rays (..., 3) from ``origins`` along unit
    ``directions`` first meet the arena seen from head ``pose`` (x, y, heading): the floor
    (z = 0), the wall (radius ARENA_RADIUS, a circle for the 36-panel polygon) or the ceiling
    (z = ``wall_height``)."""
    x, y, heading = (float(v) for v in pose)
    c, s = math.cos(heading), math.sin(heading)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # world from head
    o = origins @ rotation.T + np.array([x, y, 0.0])
    d = directions @ rotation.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(d[..., 2] < 0, -o[..., 2] / d[..., 2], np.inf)
        t_ceiling = np.where(d[..., 2] > 0, (wall_height - o[..., 2]) / d[..., 2], np.inf)
        a = d[..., 0] ** 2 + d[..., 1] ** 2
        b = 2 * (o[..., 0] * d[..., 0] + o[..., 1] * d[..., 1])
        k = o[..., 0] ** 2 + o[..., 1] ** 2 - ARENA_RADIUS**2
        root = np.sqrt(np.maximum(b * b - 4 * a * k, 0.0))
        t_wall = np.where(a > 1e-12, (-b + root) / (2 * a), np.inf)
    t = np.minimum(np.minimum(t_floor, t_ceiling), np.maximum(t_wall, 0.0))
    hit = o + t[..., None] * d
    return (hit - np.array([x, y, 0.0])) @ rotation


def photo_from_frame(
    frame: np.ndarray, pixels: np.ndarray, threshold: float = WHITE_THRESHOLD
) -> np.ndarray:
    """(2,) left and right photoreceptor levels k/16 read from ``frame`` at (2, 16, 2) ``pixels``
    (``Calibration.eye_pixels``): the code path the simulator's camera mode shares."""
    return photo_from_samples(sample_pixels(frame, pixels), threshold)


class HeadCamera:
    """Renders the head camera's frame in the MJCF arena from a head pose (the emulator's
    camera). MuJoCo renders square pixels about the crop's centre, so every view must have
    fx == fy and its principal point at its crop's centre, as ``Calibration.emulated`` has.

    The GL context belongs to the thread that made the HeadCamera: render from that thread only.

    Args:
      calibration: the frame's views.
      config: the world (its scale); defaults to ``WorldParams``.
      wall_height: the arena's wall height, arena units.
    """

    def __init__(
        self,
        calibration: Calibration,
        config: WorldParams | None = None,
        *,
        wall_height: float = WALL_HEIGHT,
    ) -> None:
        self.calibration = calibration
        self.config = WorldParams() if config is None else config
        tiles = {view.crop[2:] for view in calibration.views}
        if len(tiles) != 1:
            raise CalibrationError(f"every view must have one crop size to render, got {tiles}")
        for view in calibration.views:
            i, (x0, y0, w, h) = view.intrinsics, view.crop
            centred = math.isclose(i.cx, x0 + w / 2) and math.isclose(i.cy, y0 + h / 2)
            if not (math.isclose(i.fx, i.fy) and centred):
                raise CalibrationError(
                    f"view {view.name!r} cannot be rendered: MuJoCo needs fx == fy and the "
                    "principal point at the crop's centre"
                )
        self._tile_w, self._tile_h = tiles.pop()
        self.model = build_model(self.config)
        m = self.model
        set_wall_height(m, wall_height, self.config)
        self._cam = m.camera(EYE_CAMERAS[0]).id
        self._root = int(m.joint("root").qposadr[0])
        self._data = mujoco.MjData(m)
        self._option, self._renderer = eye_renderer(m, self._tile_w, self._tile_h)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = self._cam
        self._tile = np.empty((self._tile_h, self._tile_w, 3), dtype=np.uint8)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> HeadCamera:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def render(self, pose: np.ndarray) -> np.ndarray:
        """(height, width, 3) uint8 RGB frame seen from head pose (x, y, heading), arena units."""
        if self._renderer is None:
            raise RuntimeError("HeadCamera is closed")
        m, d, s = self.model, self._data, self.config.scale
        x, y, heading = (float(v) for v in pose)
        d.qpos[self._root : self._root + 3] = (x * s, y * s, 0.0)
        d.qpos[self._root + 3 : self._root + 7] = (
            math.cos(heading / 2),
            0.0,
            0.0,
            math.sin(heading / 2),
        )
        frame = np.zeros((self.calibration.height, self.calibration.width, 3), dtype=np.uint8)
        quat = np.empty(4)
        scene = self._renderer.scene
        for view in self.calibration.views:
            m.cam_pos[self._cam] = view.position * s
            mujoco.mju_mat2Quat(quat, view.rotation.ravel())
            m.cam_quat[self._cam] = quat
            m.cam_fovy[self._cam] = math.degrees(
                2.0 * math.atan(0.5 * self._tile_h / view.intrinsics.fy)
            )
            mujoco.mj_kinematics(m, d)
            mujoco.mj_camlight(m, d)
            mujoco.mjv_updateScene(m, d, self._option, None, self._camera, _SCENE, scene)
            self._renderer.render(out=self._tile)
            x0, y0, w, h = view.crop
            frame[y0 : y0 + h, x0 : x0 + w] = self._tile
        return frame
