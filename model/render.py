"""Pictures of trials: a top-down video of one robot (the figures are sagabot.evolution.figures).

A ``TrialRecorder`` keeps what it takes to re-render one robot of a ``World`` at every
control timestep (its MuJoCo positions, pose and photoreceptor values); ``write_trial_video``
renders each recorded timestep with MuJoCo's "top" camera and draws on it with OpenCV the trail
so far, the robot as an arrow (shaft = the robot's diameter, centred on its centre, pointing along
its heading) and an inset of the two photoreceptor values.

Rendering needs an OpenGL context. MuJoCo picks its OpenGL backend when ``mujoco`` is first
imported: the ``sagabot`` package sets ``MUJOCO_GL=egl`` (headless) if it is unset, before any of
its modules imports ``mujoco``.

Coordinates: arena units (robot radius 2, arena radius 20, centre at the origin), headings in
radians anticlockwise from +x. Image pixels: (u, v) = (column, row), row 0 at the top (+y).
Every file is written atomically: to a temporary file beside the target, then ``os.replace``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import mujoco
import numpy as np

from sagabot import GL_CHOSEN_BEFORE_IMPORT
from sagabot.files.atomic import atomic_path
from sagabot.model import eyes
from sagabot.model.mjcf import GROUP_CEILING, set_wall_height
from sagabot.model.params import ROBOT_RADIUS

if TYPE_CHECKING:
    from sagabot.model.world import World

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_VIDEO_SIZE",
    "VIDEO_CODECS",
    "TopView",
    "TrialRecorder",
    "TrialRenderer",
    "write_trial_frame",
    "write_trial_video",
]

#: Frames per second of a trial video: one frame per control timestep (0.1 s) plays in real time.
DEFAULT_FPS = 10.0
#: Side of a trial video's square frames, pixels.
DEFAULT_VIDEO_SIZE = 480
#: Frame sides must be even (the codecs' 4:2:0 chroma silently crops odd sizes) and at least this.
MIN_VIDEO_SIZE = 64
#: The top-down camera's name in the MJCF.
TOP_CAMERA = "top"
#: Video suffix -> OpenCV fourcc of its codec.
VIDEO_CODECS = {".webm": "VP80", ".mp4": "mp4v"}
#: Still-image suffixes of ``write_trial_frame``.
FRAME_SUFFIXES = (".png",)

# Overlay colours, OpenCV BGR: neither appears on the robot (red body, blue parts, yellow nose).
TRAIL_BGR = (200, 40, 200)
ARROW_BGR = (0, 170, 0)
INSET_TEXT_BGR = (0, 0, 0)
INSET_PANEL_BGR = (150, 150, 150)
#: Overlay line widths as fractions of the frame side, so videos of any size look alike.
TRAIL_WIDTH = 1 / 240
ARROW_WIDTH = 1 / 120
#: Arrowhead length as a fraction of the arrow's length.
ARROW_HEAD = 0.35
#: Inset geometry, fractions of the frame side. Each eye's square sits in its own top corner
#: (left eye top-left, right eye top-right), which the arena circle leaves free: a corner square
#: of side below 0.155 of the view stays clear of the wall's outer edge.
INSET_MARGIN = 0.008
INSET_SQUARE = 0.06
INSET_PANEL = 0.13
#: OpenCV font scale per pixel of frame side (0.4 at 480 pixels).
INSET_FONT = 0.4 / 480
#: Fractional bits of OpenCV's sub-pixel drawing coordinates.
_SHIFT = 4


def check_positive(name: str, value: object) -> float:
    number = isinstance(value, int | float | np.integer | np.floating)
    number = number and not isinstance(value, bool)
    if not (number and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def check_poses(name: str, poses: object) -> np.ndarray:
    """A (T, 3) float copy of ``poses``, T >= 1, all finite, or a ValueError naming ``name``."""
    try:
        array = np.array(poses, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name} must be a numeric array of shape (T, 3), got {type(poses).__name__}"
        ) from exc
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < 1:
        raise ValueError(f"{name} must have shape (T, 3) with T >= 1, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got non-finite values")
    return array


def check_suffix(path: Path, accepted: Sequence[str], what: str) -> str:
    suffix = path.suffix.lower()
    if suffix not in accepted:
        raise ValueError(
            f"{what} path {str(path)!r} must end in one of {', '.join(accepted)}; "
            f"got suffix {path.suffix or '(none)'!r}"
        )
    return suffix


def _check_size(size: object) -> int:
    if isinstance(size, bool) or not isinstance(size, int | np.integer):
        raise ValueError(f"size must be an even integer >= {MIN_VIDEO_SIZE}, got {size!r}")
    if size < MIN_VIDEO_SIZE or size % 2:
        raise ValueError(f"size must be an even integer >= {MIN_VIDEO_SIZE}, got {size!r}")
    return int(size)


@dataclasses.dataclass(frozen=True)
class TopView:
    """The map from arena units to the pixels of a ``size`` x ``size`` "top" camera image.

    Derived from the model's orthographic camera: its ``fovy`` is the view's full height in
    metres, so one arena unit is ``size * scale / fovy`` pixels, and the view is centred on the
    camera's (x, y).
    """

    size: int
    """Image side, pixels."""
    pixels_per_unit: float
    centre: tuple[float, float]
    """The arena point at the image's centre, arena units."""

    @classmethod
    def from_model(cls, model: mujoco.MjModel, scale: float, size: int) -> TopView:
        """The view of ``model``'s "top" camera; ``scale`` is metres per arena unit."""
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, TOP_CAMERA)
        if cam < 0:
            raise ValueError(f"the model has no camera named {TOP_CAMERA!r}")
        # The map below holds for an orthographic camera in the world body looking straight down
        # with its image x along world x: refuse anything else rather than misplace overlays.
        if not (
            int(model.cam_projection[cam]) == int(mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC)
            and int(model.cam_bodyid[cam]) == 0
            and np.allclose(model.cam_quat[cam], (1.0, 0.0, 0.0, 0.0))
        ):
            raise ValueError(
                f"camera {TOP_CAMERA!r} must be orthographic, fixed in the world and look "
                "straight down with no roll"
            )
        # For an orthographic camera MuJoCo's fovy is a length (metres), not an angle.
        view_units = float(model.cam_fovy[cam]) / scale
        x, y = (float(v) / scale for v in model.cam_pos[cam][:2])
        return cls(size=size, pixels_per_unit=size / view_units, centre=(x, y))

    def pixels(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) float (u, v) pixel coordinates of (..., 2) arena points.

        Integer (u, v) is the centre of pixel [v, u] (OpenCV's convention), so the image's
        centre is at ((size - 1) / 2, (size - 1) / 2).
        """
        xy = np.asarray(xy, dtype=np.float64)
        half = (self.size - 1) / 2
        u = half + (xy[..., 0] - self.centre[0]) * self.pixels_per_unit
        v = half - (xy[..., 1] - self.centre[1]) * self.pixels_per_unit
        return np.stack([u, v], axis=-1)


class TrialRecorder:
    """Records one robot of a ``World`` at each control timestep, to render it afterwards.

    Call ``record`` after ``World.reset`` and after each ``World.step``. Each record
    keeps the robot's simulation positions (qpos), its arena's wall height, its pose and its
    photoreceptor values.

    Args:
      world: the batch of robots.
      robot: the index of the robot to record, in [0, world.n).
    """

    def __init__(self, world: World, robot: int = 0) -> None:
        if isinstance(robot, bool) or not isinstance(robot, int | np.integer):
            raise ValueError(f"robot must be an integer index, got {robot!r}")
        if not 0 <= robot < world.n:
            raise ValueError(f"robot must be in [0, {world.n}), got {robot}")
        self.world = world
        self.robot = int(robot)
        # A private copy: rendering sets its wall height, and the world's model stays as it is.
        self.model: mujoco.MjModel = copy.copy(world.model)
        self.config = world.config
        self.scale = float(world.config.scale)
        self.control_dt = float(world.config.control_dt)
        # Live views into the batch's state: a record copies one row, whatever N is.
        self._qpos = world.batch.bind("qpos")
        self._records: dict[str, list[np.ndarray]] = {
            "qpos": [],
            "wall_height": [],
            "poses": [],
            "photo": [],
            "steps": [],
        }

    def __len__(self) -> int:
        return len(self._records["steps"])

    def clear(self) -> None:
        """Forget every record, to record another trial of the same robot."""
        for rows in self._records.values():
            rows.clear()

    def record(self, photo: np.ndarray | None = None) -> None:
        """Append the robot's current state.

        Args:
          photo: the photoreceptor values already read this timestep, (2,) for this robot or
            (N, 2) for the whole batch; None reads them with ``world.photo()`` (which casts the
            rays of all N robots again).
        """
        if photo is None:
            values = np.asarray(self.world.photo(), dtype=np.float64)[self.robot]
        else:
            values = np.asarray(photo, dtype=np.float64)
            if values.shape == (self.world.n, 2):
                values = values[self.robot]
            elif values.shape != (2,):
                raise ValueError(
                    f"photo must have shape (2,) or (N, 2) = ({self.world.n}, 2), "
                    f"got {values.shape}"
                )
        r = self._records
        r["qpos"].append(np.array(self._qpos[self.robot]))
        r["wall_height"].append(np.asarray(self.world.wall_heights[self.robot]))
        r["poses"].append(np.array(self.world.poses()[self.robot], dtype=np.float64))
        r["photo"].append(values.copy())
        r["steps"].append(np.asarray(self.world.steps))

    def _stack(self, key: str, shape: tuple[int, ...]) -> np.ndarray:
        rows = self._records[key]
        return np.stack(rows) if rows else np.zeros((0, *shape))

    @property
    def poses(self) -> np.ndarray:
        """(T, 3) x, y (arena units) and heading (radians) at each record."""
        return self._stack("poses", (3,))

    @property
    def photo(self) -> np.ndarray:
        """(T, 2) left and right photoreceptor values in [0, 1] at each record."""
        return self._stack("photo", (2,))

    @property
    def qpos(self) -> np.ndarray:
        """(T, nq) the robot's generalised positions, MuJoCo units (metres)."""
        return self._stack("qpos", (self.model.nq,))

    @property
    def wall_heights(self) -> np.ndarray:
        """(T,) the arena's wall height at each record, arena units."""
        return self._stack("wall_height", ())

    @property
    def times(self) -> np.ndarray:
        """(T,) seconds since the last reset at each record."""
        return self._stack("steps", ()).astype(np.float64) * self.control_dt

    def load_into(
        self, index: int, data: mujoco.MjData, model: mujoco.MjModel | None = None
    ) -> None:
        """Put record ``index``'s positions into ``data`` and compute what rendering needs.

        ``model`` defaults to the recorder's own copy of the world's model; another copy (say
        with a bigger offscreen buffer) works as well. Its wall is moved to the record's height.
        """
        r = self._records
        model = self.model if model is None else model
        set_wall_height(model, float(r["wall_height"][index]), self.config)
        data.qpos[:] = r["qpos"][index]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)


class TrialRenderer:
    """Renders the frames of a recorded trial; a context manager that owns an OpenGL renderer.

    It renders the records the recorder holds when it is made, and those made later once
    ``refresh`` is called (to show a trial as it runs).

    Args:
      recorder: the recorded trial.
      size: frame side, pixels (even, >= MIN_VIDEO_SIZE).
      inset: draw the photoreceptor values in the top corners.
    """

    def __init__(
        self, recorder: TrialRecorder, *, size: int = DEFAULT_VIDEO_SIZE, inset: bool = True
    ) -> None:
        if not isinstance(recorder, TrialRecorder):
            raise ValueError(f"recorder must be a TrialRecorder, got {type(recorder).__name__}")
        self.size = _check_size(size)
        self.recorder = recorder
        self.inset = bool(inset)
        model = recorder.model
        if size > model.vis.global_.offwidth or size > model.vis.global_.offheight:
            # A copy with a bigger offscreen buffer: the recorder's model stays as it is.
            model = copy.copy(model)
            model.vis.global_.offwidth = max(size, model.vis.global_.offwidth)
            model.vis.global_.offheight = max(size, model.vis.global_.offheight)
        self._model = model
        self.view = TopView.from_model(model, recorder.scale, self.size)
        self._data = mujoco.MjData(model)
        self._option = mujoco.MjvOption()
        # The ceiling covers the whole arena from above.
        self._option.geomgroup[GROUP_CEILING] = 0
        self.refresh()
        try:
            self._renderer = mujoco.Renderer(model, self.size, self.size)
        except Exception as exc:
            backend = (
                f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}"
                if GL_CHOSEN_BEFORE_IMPORT
                else "MUJOCO_GL unset when mujoco was imported (so not headless EGL); set it "
                "before importing mujoco or sagabot"
            )
            raise RuntimeError(f"cannot create a MuJoCo renderer ({backend}): {exc}") from exc
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0

    def refresh(self) -> None:
        """Take in the records the recorder has made since this renderer was made or last
        refreshed (and forget those it has cleared)."""
        self._poses = self.recorder.poses
        self._photo = self.recorder.photo
        self._times = self.recorder.times

    def __enter__(self) -> TrialRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Free the OpenGL context; safe to call twice."""
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
            self._renderer = None

    def __len__(self) -> int:
        return len(self._poses)

    def frame(self, index: int) -> np.ndarray:
        """(size, size, 3) uint8 BGR image of record ``index`` with its overlays."""
        if self._renderer is None:
            raise RuntimeError("TrialRenderer.frame called after close")
        if not -len(self) <= index < len(self):
            raise IndexError(f"index must be in [{-len(self)}, {len(self)}), got {index}")
        index = range(len(self))[index]
        self.recorder.load_into(index, self._data, self._model)
        self._renderer.update_scene(self._data, camera=TOP_CAMERA, scene_option=self._option)
        # MuJoCo gives RGB; OpenCV draws and encodes BGR.
        image = np.ascontiguousarray(self._renderer.render()[:, :, ::-1])
        self._draw_trail(image, index)
        self._draw_arrow(image, self._poses[index])
        if self.inset:
            self._draw_inset(image, index)
        return image

    def _fixed(self, xy: np.ndarray) -> np.ndarray:
        """OpenCV's fixed-point pixel coordinates (``_SHIFT`` fractional bits) of arena points."""
        return np.round(self.view.pixels(xy) * (1 << _SHIFT)).astype(np.int32)

    def _width(self, fraction: float) -> int:
        return max(1, round(fraction * self.size))

    def _draw_trail(self, image: np.ndarray, index: int) -> None:
        if index < 1:
            return
        points = self._fixed(self._poses[: index + 1, :2]).reshape(-1, 1, 2)
        cv2.polylines(
            image, [points], False, TRAIL_BGR, self._width(TRAIL_WIDTH), cv2.LINE_AA, _SHIFT
        )

    def _draw_arrow(self, image: np.ndarray, pose: np.ndarray) -> None:
        # As the paper's Figure 1: the shaft is the body's diameter, its midpoint the centre.
        ahead = ROBOT_RADIUS * np.array([math.cos(pose[2]), math.sin(pose[2])])
        tail, tip = self._fixed(np.stack([pose[:2] - ahead, pose[:2] + ahead]))
        cv2.arrowedLine(
            image,
            tuple(int(v) for v in tail),
            tuple(int(v) for v in tip),
            ARROW_BGR,
            self._width(ARROW_WIDTH),
            cv2.LINE_AA,
            _SHIFT,
            ARROW_HEAD,
        )

    def _draw_inset(self, image: np.ndarray, index: int) -> None:
        font_scale = INSET_FONT * self.size
        thickness = self._width(1 / 480)
        for (x0, y0, x1, y1), (sx0, sy0, sx1, sy1), side, value in zip(
            _inset_panels(self.size), _eye_squares(self.size), "LR", self._photo[index], strict=True
        ):
            cv2.rectangle(image, (x0, y0), (x1, y1), INSET_PANEL_BGR, cv2.FILLED)
            grey = round(255 * float(np.clip(value, 0.0, 1.0)))
            cv2.rectangle(image, (sx0, sy0), (sx1, sy1), (grey, grey, grey), cv2.FILLED)
            level = round(float(value) * eyes.SAMPLES)
            text = f"{side} {level}/{eyes.SAMPLES}"
            (_, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, font_scale, thickness)
            cv2.putText(
                image,
                text,
                (x0 + (sx0 - x0) // 2, y1 - max(1, th // 3)),
                cv2.FONT_HERSHEY_SIMPLEX,
                font_scale,
                INSET_TEXT_BGR,
                thickness,
                cv2.LINE_AA,
            )
        # The time goes in the bottom-left corner, which the arena circle also leaves free.
        text = f"t={self._times[index]:.1f}s"
        margin = round(INSET_MARGIN * self.size)
        cv2.putText(
            image,
            text,
            (margin, self.size - 1 - margin),
            cv2.FONT_HERSHEY_SIMPLEX,
            font_scale,
            INSET_TEXT_BGR,
            thickness,
            cv2.LINE_AA,
        )


def _inset_panels(size: int) -> tuple[tuple[int, int, int, int], tuple[int, int, int, int]]:
    """(x0, y0, x1, y1) inclusive pixel boxes of the left and right eyes' inset panels."""
    margin = round(INSET_MARGIN * size)
    side = round(INSET_PANEL * size)
    left = (margin, margin, margin + side - 1, margin + side - 1)
    right = (size - margin - side, margin, size - 1 - margin, margin + side - 1)
    return left, right


def _eye_squares(size: int) -> tuple[tuple[int, int, int, int], tuple[int, int, int, int]]:
    """(x0, y0, x1, y1) inclusive pixel boxes of the left and right eyes' grey squares."""
    square = round(INSET_SQUARE * size)
    boxes = []
    for x0, y0, x1, _ in _inset_panels(size):
        sx0 = x0 + (x1 - x0 + 1 - square) // 2
        sy0 = y0 + round(INSET_MARGIN * size)
        boxes.append((sx0, sy0, sx0 + square - 1, sy0 + square - 1))
    return boxes[0], boxes[1]


def write_trial_video(
    path: str | os.PathLike[str],
    recorder: TrialRecorder,
    *,
    fps: float = DEFAULT_FPS,
    size: int = DEFAULT_VIDEO_SIZE,
    inset: bool = True,
) -> Path:
    """Write a top-down video of a recorded trial, one frame per record.

    Args:
      path: the video file; ``.webm`` (VP8) or ``.mp4`` (MPEG-4 part 2).
      recorder: the recorded trial (at least one record).
      fps: frames per second; the default plays control timesteps of 0.1 s in real time.
      size: frame side, pixels (even, >= MIN_VIDEO_SIZE).
      inset: draw the two photoreceptor values (grey squares, intensity = value, and k/16).

    Returns:
      ``path`` as a Path.

    Raises:
      ValueError: a bad suffix, fps, size or an empty recorder.
      RuntimeError: OpenCV cannot open a writer or wrote nothing; rendering is unavailable.
    """
    path = Path(path)
    fourcc = VIDEO_CODECS[check_suffix(path, tuple(VIDEO_CODECS), "video")]
    fps = check_positive("fps", fps)
    size = _check_size(size)
    if not isinstance(recorder, TrialRecorder):
        raise ValueError(f"recorder must be a TrialRecorder, got {type(recorder).__name__}")
    if len(recorder) == 0:
        raise ValueError("recorder has no records: call record() during the trial")
    with TrialRenderer(recorder, size=size, inset=inset) as frames, atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*fourcc), fps, (size, size))
        try:
            if not writer.isOpened():
                raise RuntimeError(
                    f"OpenCV cannot open a {fourcc} video writer for {str(path)!r} "
                    f"(temporary file {str(tmp)!r}); is its FFmpeg built with that codec?"
                )
            for index in range(len(frames)):
                writer.write(frames.frame(index))
        finally:
            writer.release()
        if not tmp.is_file() or tmp.stat().st_size == 0:
            raise RuntimeError(f"OpenCV wrote no video data for {str(path)!r}")
    return path


def write_trial_frame(
    path: str | os.PathLike[str],
    recorder: TrialRecorder,
    index: int = -1,
    *,
    size: int = DEFAULT_VIDEO_SIZE,
    inset: bool = True,
) -> Path:
    """Write one frame of a recorded trial (default: the last) as a PNG; returns ``path``."""
    path = Path(path)
    check_suffix(path, FRAME_SUFFIXES, "frame")
    if not isinstance(recorder, TrialRecorder):
        raise ValueError(f"recorder must be a TrialRecorder, got {type(recorder).__name__}")
    if not -len(recorder) <= index < len(recorder):
        raise ValueError(f"index must be in [{-len(recorder)}, {len(recorder)}), got {index}")
    with TrialRenderer(recorder, size=size, inset=inset) as frames:
        image = frames.frame(index)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise RuntimeError(f"OpenCV could not write {str(path)!r}")
    return path
