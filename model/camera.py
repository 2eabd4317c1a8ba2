"""Photoreceptors sampled from rendered camera frames instead of cast rays.

Two parts. The projection part is generic and pure numpy, so that a calibrated camera on the real
gantry can reuse it: ``Intrinsics``, ``project``, ``sample_pixels``,
``photo_from_samples`` and ``eye_sample_directions_camera``. The rendering part,
``CameraEyes``, places a MuJoCo camera at each photoreceptor, renders a small frame of what
it sees and reads the photoreceptor's 16 sample directions (model/eyes.py) off the frame's pixels.

Conventions (MuJoCo's camera frame and the usual image indexing):

* Camera frame: the camera looks along -z; x points right and y up in the image.
* Pixel coordinates (u, v), float: u grows rightward along an image row, v grows downward along a
  column; pixel ``image[row, col]`` covers u in [col, col + 1) and v in [row, row + 1), so its
  centre is (col + 0.5, row + 0.5) and the image centre is (width / 2, height / 2).
* A photoreceptor's camera frame has its -z on the optical axis, x horizontal (to the right of the
  line of sight, seen from behind the eye) and y in the vertical plane of the optical axis, so a
  sample's elevation maps to camera y and its azimuth (positive to the robot's left) to -x.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from sagabot.model import eyes
from sagabot.model.mjcf import EYE_GROUPS, build_model, set_wall_height
from sagabot.model.params import EYE_HEIGHT, ROBOT_RADIUS, WorldParams

if TYPE_CHECKING:
    from sagabot.model.world import World

#: Grey level, in [0, 1], above which a pixel counts as white.
WHITE_THRESHOLD = 0.5
#: Default frame size of one photoreceptor's camera, pixels.
DEFAULT_WIDTH = 96
DEFAULT_HEIGHT = 96
#: Pixels of frame left around the field of view's corners, so that sampling never reads the
#: outermost pixel row or column.
FOV_MARGIN_PX = 1.0
#: Names of the MJCF's eye cameras, left then right (model/mjcf.py).
EYE_CAMERAS = ("eye_left", "eye_right")
_MAX_UINT8 = 255.0
#: Scene categories to draw: geoms only, no decorations.
_CATEGORIES = mujoco.mjtCatBit.mjCAT_STATIC | mujoco.mjtCatBit.mjCAT_DYNAMIC

__all__ = [
    "DEFAULT_HEIGHT",
    "DEFAULT_WIDTH",
    "EYE_CAMERAS",
    "FOV_MARGIN_PX",
    "WHITE_THRESHOLD",
    "CameraEyes",
    "Intrinsics",
    "eye_camera_poses",
    "eye_fovy",
    "eye_renderer",
    "eye_sample_directions_camera",
    "photo_from_samples",
    "project",
    "sample_pixels",
]


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera's intrinsics, pixels (conventions in the module docstring).

    A camera-frame direction (x, y, z) with z < 0 lands at u = cx + fx * x / -z and
    v = cy - fy * y / -z.
    """

    fx: float
    """Focal length along image rows, pixels."""
    fy: float
    """Focal length along image columns, pixels."""
    cx: float
    """u of the principal point, pixels (width / 2 for a centred optical axis)."""
    cy: float
    """v of the principal point, pixels (height / 2 for a centred optical axis)."""
    width: int
    """Frame width, pixels."""
    height: int
    """Frame height, pixels."""

    @classmethod
    def from_fovy(cls, fovy: float, width: int, height: int) -> Intrinsics:
        """Intrinsics of MuJoCo's perspective camera of vertical field of view ``fovy`` radians.

        MuJoCo widens the horizontal field to the frame's aspect ratio, so pixels are square.
        """
        f = 0.5 * height / math.tan(0.5 * fovy)
        return cls(fx=f, fy=f, cx=0.5 * width, cy=0.5 * height, width=width, height=height)


def project(directions_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(..., 2) pixel coordinates (u, v) of (..., 3) camera-frame directions.

    Directions need not be unit length. Those that do not point in front of the camera (z >= 0)
    project to NaN.
    """
    d = np.asarray(directions_cam, dtype=np.float64)
    depth = -d[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(depth > 0, 1.0 / depth, np.nan)
    u = intrinsics.cx + intrinsics.fx * d[..., 0] * inv
    v = intrinsics.cy - intrinsics.fy * d[..., 1] * inv
    return np.stack([u, v], axis=-1)


def _grey(image: np.ndarray) -> np.ndarray:
    """(H, W) grey level in [0, 1] of an (H, W) or (H, W, C) image, uint8 or float in [0, 1]."""
    image = np.asarray(image)
    grey = image.astype(np.float64)
    if grey.ndim == 3:
        grey = grey.mean(axis=-1)
    if image.dtype == np.uint8:
        grey /= _MAX_UINT8
    return grey


def sample_pixels(image: np.ndarray, pixels: np.ndarray, *, bilinear: bool = False) -> np.ndarray:
    """(...) grey levels in [0, 1] of ``image`` at (..., 2) pixel coordinates (u, v).

    Args:
      image: (H, W) or (H, W, C) image, uint8 (0 to 255) or float (0 to 1); a colour image's grey
        level is the mean of its channels.
      pixels: (..., 2) float pixel coordinates, conventions in the module docstring.
      bilinear: interpolate between the four nearest pixel centres instead of reading the pixel
        that contains the point.

    Raises:
      ValueError: a coordinate is NaN or outside the frame.
    """
    grey = _grey(image)
    h, w = grey.shape
    p = np.asarray(pixels, dtype=np.float64)
    u, v = p[..., 0], p[..., 1]
    if not (np.all(u >= 0) and np.all(u <= w) and np.all(v >= 0) and np.all(v <= h)):
        raise ValueError(f"pixel coordinates outside the {w} x {h} frame (or NaN)")
    if not bilinear:
        col = np.minimum(np.floor(u).astype(np.intp), w - 1)
        row = np.minimum(np.floor(v).astype(np.intp), h - 1)
        return grey[row, col]
    # Pixel centres sit at half-integers: shift to centre coordinates and clamp at the borders.
    x = np.clip(u - 0.5, 0.0, w - 1.0)
    y = np.clip(v - 0.5, 0.0, h - 1.0)
    c0 = np.minimum(np.floor(x).astype(np.intp), max(w - 2, 0))
    r0 = np.minimum(np.floor(y).astype(np.intp), max(h - 2, 0))
    c1 = np.minimum(c0 + 1, w - 1)
    r1 = np.minimum(r0 + 1, h - 1)
    tx, ty = x - c0, y - r0
    top = grey[r0, c0] * (1 - tx) + grey[r0, c1] * tx
    bottom = grey[r1, c0] * (1 - tx) + grey[r1, c1] * tx
    return top * (1 - ty) + bottom * ty


def photo_from_samples(values: np.ndarray, threshold: float = WHITE_THRESHOLD) -> np.ndarray:
    """(...) photoreceptor values: the fraction of the (..., 16) sample grey levels above
    ``threshold``, one of the 17 levels k/16."""
    values = np.asarray(values)
    if values.shape[-1] != eyes.SAMPLES:
        raise ValueError(f"expected {eyes.SAMPLES} samples on the last axis, got {values.shape}")
    return (values > threshold).sum(axis=-1) / eyes.SAMPLES


def eye_sample_directions_camera(accept: np.ndarray) -> np.ndarray:
    """(N, 16, 3) unit sample directions of photoreceptors of (N,) acceptance angles (radians),
    in the photoreceptor's camera frame (module docstring); samples in model/eyes.py's order."""
    angles = eyes.sample_angles(np.atleast_1d(accept))
    az, el = angles[..., 0], angles[..., 1]
    # Azimuth grows to the robot's left, which is -x for a camera looking along the axis.
    return np.stack([-np.cos(el) * np.sin(az), np.sin(el), -np.cos(el) * np.cos(az)], axis=-1)


def eye_fovy(accept: np.ndarray, height: int, margin_px: float = FOV_MARGIN_PX) -> np.ndarray:
    """(N,) vertical field of view, radians, of a ``height``-pixel square frame that holds the
    whole square field of view of (N,) acceptance angles ``accept`` plus ``margin_px`` pixels.

    The field's corners (azimuth and elevation +-a/2) project farthest from the centre: to
    |y / z| = tan(a/2) / cos(a/2), beyond |x / z| = tan(a/2) of the side edges.
    """
    half = 0.5 * np.asarray(accept, dtype=np.float64)
    reach = np.tan(half) / np.cos(half)
    return 2.0 * np.arctan(reach * (0.5 * height) / (0.5 * height - margin_px))


def eye_camera_poses(mount: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The photoreceptors' camera poses in the robot's body frame.

    Args:
      mount: (N,) mounting angles, radians.

    Returns:
      positions (N, 2, 3): arena units, left eye then right, those of model/eyes.py.
      rotations (N, 2, 3, 3): body-from-camera rotation matrices, columns the camera's x, y, z.
    """
    axes = eyes.eye_axes(mount)
    c, s = np.cos(axes), np.sin(axes)
    zero, one = np.zeros_like(c), np.ones_like(c)
    positions = np.stack([ROBOT_RADIUS * c, ROBOT_RADIUS * s, np.full_like(c, EYE_HEIGHT)], -1)
    x = np.stack([s, -c, zero], axis=-1)  # right of the line of sight, horizontal
    y = np.stack([zero, zero, one], axis=-1)
    z = np.stack([-c, -s, zero], axis=-1)  # the camera looks along -z: radially outward
    return positions, np.stack([x, y, z], axis=-1)


def _scene_intrinsics(camera: mujoco.MjvGLCamera, width: int, height: int) -> Intrinsics:
    """The intrinsics MuJoCo renders a ``width`` x ``height`` viewport of ``camera`` with.

    mjr_render widens the frustum's horizontal extent to the viewport's aspect ratio about
    ``frustum_center``, so pixels are square.
    """
    near = camera.frustum_near
    span = camera.frustum_top - camera.frustum_bottom
    f = height * near / span
    return Intrinsics(
        fx=f,
        fy=f,
        cx=0.5 * width - f * camera.frustum_center / near,
        cy=height * camera.frustum_top / span,
        width=width,
        height=height,
    )


def eye_renderer(
    model: mujoco.MjModel, width: int, height: int
) -> tuple[mujoco.MjvOption, mujoco.Renderer]:
    """Set ``model`` up to render what the photoreceptors see and make a renderer for it.

    Returns the scene options (only the geom groups the eyes see, no decorations) and a
    ``width`` x ``height`` renderer without shadows, reflections, skybox, fog or haze. The
    model is modified: no multisampling (a pixel is then white iff the surface at its centre is,
    a point sample like a cast ray), an offscreen buffer at least the frame's size, and stereo
    eye distance 0 (mono rendering views from the midpoint of the scene's two stereo cameras).
    """
    m = model
    m.vis.quality.offsamples = 0
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
    m.vis.global_.offheight = max(m.vis.global_.offheight, height)
    m.vis.global_.ipd = 0.0
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[list(EYE_GROUPS)] = 1
    option.sitegroup[:] = 0
    # No decorations (frames, lights, contact points...); the floor is a static geom.
    option.flags[:] = 0
    option.flags[mujoco.mjtVisFlag.mjVIS_STATIC] = 1
    renderer = mujoco.Renderer(m, height=height, width=width)
    flags = renderer.scene.flags
    for flag in (
        mujoco.mjtRndFlag.mjRND_SHADOW,
        mujoco.mjtRndFlag.mjRND_REFLECTION,
        mujoco.mjtRndFlag.mjRND_SKYBOX,
        mujoco.mjtRndFlag.mjRND_FOG,
        mujoco.mjtRndFlag.mjRND_HAZE,
    ):
        flags[flag] = 0
    return option, renderer


class CameraEyes:
    """Photoreceptor values of a ``model.world.World``'s robots from rendered frames.

    For every robot and eye it renders a ``width`` x ``height`` frame from a camera at the
    photoreceptor looking along its optical axis, with only the geom groups the eyes see, and
    thresholds the pixels under the 16 projected sample directions. The frame holds the whole
    square field of view (``eye_fovy``). Close it, or use it as a context manager, to free the
    GL context; MUJOCO_GL must name a working backend (egl when headless).

    Args:
      model: the world's MjModel (``world.model``), or None to build one from ``config``. A
        private copy is rendered, so the world's model is never modified.
      config: the world's configuration; defaults to ``WorldParams``.
      width: frame width, pixels.
      height: frame height, pixels.
      bilinear: interpolate pixel grey levels at the sample points (``sample_pixels``).
    """

    def __init__(
        self,
        model: mujoco.MjModel | None = None,
        config: WorldParams | None = None,
        *,
        width: int = DEFAULT_WIDTH,
        height: int = DEFAULT_HEIGHT,
        bilinear: bool = False,
    ) -> None:
        self.config = WorldParams() if config is None else config
        if model is None:
            model = build_model(self.config)
        self.model = copy.deepcopy(model)
        self.width, self.height, self.bilinear = width, height, bilinear
        m = self.model
        self._cam_ids = [m.camera(name).id for name in EYE_CAMERAS]
        self._data = mujoco.MjData(m)
        self._option, self._renderer = eye_renderer(m, width, height)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED

    @classmethod
    def from_world(cls, world: World, **kwargs: object) -> CameraEyes:
        """A CameraEyes for ``world``'s model and config; ``kwargs`` as for the constructor."""
        return cls(world.model, world.config, **kwargs)

    def close(self) -> None:
        """Free the renderer's GL context; rendering afterwards raises RuntimeError."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> CameraEyes:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def scene(self) -> mujoco.MjvScene:
        """The renderer's scene as last drawn: robot i's right eye after ``render(world, i)``."""
        if self._renderer is None:
            raise RuntimeError("CameraEyes is closed")
        return self._renderer.scene

    def eye_cameras(self, world: World, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Place the eye cameras for robot i's state and eyes; return their world-frame poses.

        Returns:
          positions (2, 3): metres, left eye then right.
          rotations (2, 3, 3): world-from-camera rotation matrices, columns the camera's x, y, z.
        """
        m, d = self.model, self._data
        positions, rotations = eye_camera_poses(world.mount[i : i + 1])
        fovy = math.degrees(float(eye_fovy(world.accept[i : i + 1], self.height)[0]))
        quat = np.empty(4)
        for e, cam in enumerate(self._cam_ids):
            m.cam_pos[cam] = positions[0, e] * self.config.scale
            mujoco.mju_mat2Quat(quat, rotations[0, e].ravel())
            m.cam_quat[cam] = quat
            m.cam_fovy[cam] = fovy
        # The state holds the robot's pose; its arena's wall height is a per-simulation field.
        set_wall_height(m, float(world.wall_heights[i]), self.config)
        world.batch.get_data(i, d)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        return d.cam_xpos[self._cam_ids].copy(), d.cam_xmat[self._cam_ids].reshape(2, 3, 3).copy()

    def render(self, world: World, i: int) -> tuple[np.ndarray, tuple[Intrinsics, Intrinsics]]:
        """Robot i's two frames in its current state, with the eyes ``world.set_eyes`` gave it.

        Returns:
          frames (2, height, width, 3): uint8 RGB, left eye then right, row 0 at the top.
          intrinsics: of the left and right frame.
        """
        if self._renderer is None:
            raise RuntimeError("CameraEyes is closed")
        m, d = self.model, self._data
        self.eye_cameras(world, i)
        frames = np.empty((2, self.height, self.width, 3), dtype=np.uint8)
        intrinsics = []
        scene = self._renderer.scene
        for e, cam in enumerate(self._cam_ids):
            self._camera.fixedcamid = cam
            mujoco.mjv_updateScene(m, d, self._option, None, self._camera, _CATEGORIES, scene)
            self._renderer.render(out=frames[e])
            view = mujoco.mjv_averageCamera(scene.camera[0], scene.camera[1])
            intrinsics.append(_scene_intrinsics(view, self.width, self.height))
        return frames, (intrinsics[0], intrinsics[1])

    def photo(self, world: World) -> np.ndarray:
        """(N, 2) left and right photoreceptor values, levels k/16, as ``world.photo()``."""
        directions = eye_sample_directions_camera(world.accept)
        values = np.empty((world.n, 2))
        for i in range(world.n):
            frames, intrinsics = self.render(world, i)
            for e in range(2):
                pixels = project(directions[i], intrinsics[e])
                grey = sample_pixels(frames[e], pixels, bilinear=self.bilinear)
                values[i, e] = photo_from_samples(grey)
        return values
