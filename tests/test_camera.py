"""The camera-rendered photoreceptors (model/camera.py) against the ray-cast ones (model/world.py).

These render for real: MUJOCO_GL must name a working OpenGL backend (egl when headless).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sagabot.model import eyes
from sagabot.model.camera import (
    FOV_MARGIN_PX,
    CameraEyes,
    Intrinsics,
    eye_camera_poses,
    eye_fovy,
    eye_sample_directions_camera,
    photo_from_samples,
    project,
    sample_pixels,
)
from sagabot.model.params import ACCEPT_RANGE, MOUNT_RANGE
from sagabot.model.world import World

#: Random robots of the agreement check: each gives two photoreceptor readings.
AGREEMENT_ROBOTS = 200
AGREEMENT_MIN_FRACTION = 0.95
#: Robot centres within this distance of the arena's centre, arena units.
AGREEMENT_MAX_R = 18.0
AGREEMENT_WALLS = (5.0, 40.0)
ONE_LEVEL = 1.0 / eyes.SAMPLES


def _random_world(n: int, seed: int) -> World:
    rng = np.random.default_rng(seed)
    r = AGREEMENT_MAX_R * np.sqrt(rng.uniform(0.0, 1.0, n))  # uniform over the disc
    phi = rng.uniform(-np.pi, np.pi, n)
    poses = np.column_stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-np.pi, np.pi, n)])
    world = World(n, nthread=1)
    world.reset(poses, rng.uniform(*AGREEMENT_WALLS, n), np.arange(n, dtype=np.uint64))
    world.set_eyes(rng.uniform(*MOUNT_RANGE, n), rng.uniform(*ACCEPT_RANGE, n))
    return world


@pytest.fixture(scope="module")
def world() -> World:
    return _random_world(AGREEMENT_ROBOTS, seed=1993)


@pytest.fixture(scope="module")
def camera_eyes(world: World):
    with CameraEyes.from_world(world) as cam:
        yield cam


def test_optical_axis_projects_to_image_centre() -> None:
    intr = Intrinsics.from_fovy(math.radians(60.0), width=48, height=32)
    np.testing.assert_allclose(project(np.array([0.0, 0.0, -1.0]), intr), [24.0, 16.0])
    # x right, y up, rows downward; points behind the camera do not project.
    u, v = project(np.array([[0.1, 0.0, -1.0], [0.0, 0.1, -1.0], [0.0, 0.0, 1.0]]), intr).T
    assert u[0] > 24.0 and v[1] < 16.0 and np.isnan(u[2]) and np.isnan(v[2])


@pytest.mark.parametrize("accept", [ACCEPT_RANGE[0], 0.6, ACCEPT_RANGE[1]])
def test_projected_samples_are_symmetric_and_in_frame(accept: float) -> None:
    size = 48
    intr = Intrinsics.from_fovy(float(eye_fovy(np.array([accept]), size)[0]), size, size)
    directions = eye_sample_directions_camera(np.array([accept]))[0]
    np.testing.assert_allclose(np.linalg.norm(directions, axis=-1), 1.0)
    grid = project(directions, intr).reshape(eyes.SUPERSAMPLE, eyes.SUPERSAMPLE, 2)
    centre = np.array([intr.cx, intr.cy])
    # Rows run top to bottom (elevation falls); along a row azimuth grows, to the robot's left.
    assert np.all(np.diff(grid[..., 1], axis=0) > 0) and np.all(np.diff(grid[..., 0], axis=1) < 0)
    np.testing.assert_allclose(grid[:, ::-1, 0] - centre[0], centre[0] - grid[..., 0], atol=1e-9)
    np.testing.assert_allclose(grid[:, ::-1, 1], grid[..., 1], atol=1e-9)
    np.testing.assert_allclose(grid[::-1, :, 1] - centre[1], centre[1] - grid[..., 1], atol=1e-9)
    np.testing.assert_allclose(grid[::-1, :, 0], grid[..., 0], atol=1e-9)
    # The whole square field of view, corners included, fits the frame with its margin.
    half = accept / 2
    corner = np.array([-np.cos(half) * np.sin(half), np.sin(half), -(np.cos(half) ** 2)])
    u, v = project(corner, intr)
    assert v == pytest.approx(FOV_MARGIN_PX) and FOV_MARGIN_PX < u < intr.cx


def test_sample_pixels_centre_convention() -> None:
    image = np.zeros((4, 6), dtype=np.uint8)
    image[1, 2] = 255  # the pixel covering u in [2, 3), v in [1, 2)
    pts = np.array([[2.5, 1.5], [2.01, 1.99], [1.99, 1.5], [3.0, 1.5], [2.5, 2.0]])
    np.testing.assert_allclose(sample_pixels(image, pts), [1, 1, 0, 0, 0])
    np.testing.assert_allclose(sample_pixels(image, pts, bilinear=True)[[0, 3, 4]], [1, 0.5, 0.5])
    rgb = np.repeat(image[..., None] / 255.0, 3, axis=-1)
    np.testing.assert_allclose(sample_pixels(rgb, pts), [1, 1, 0, 0, 0])
    with pytest.raises(ValueError):
        sample_pixels(image, np.array([[6.5, 1.0]]))
    values = np.linspace(0.0, 1.0, eyes.SAMPLES)
    assert photo_from_samples(values) == 8 / 16
    assert photo_from_samples(values, threshold=-1.0) == 1.0


def test_eye_cameras_match_ray_geometry(world: World, camera_eyes: CameraEyes) -> None:
    """The rendering cameras stand at the ray origins, with orthonormal right-handed axes that
    carry the camera-frame sample directions onto the world's sample rays."""
    _, rot_body = eye_camera_poses(world.mount)
    gram = rot_body.swapaxes(-1, -2) @ rot_body
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot_body), 1.0)
    origins, directions = world.eye_rays()
    dirs_cam = eye_sample_directions_camera(world.accept)
    for i in range(0, world.n, 17):
        pos, rot = camera_eyes.eye_cameras(world, i)
        np.testing.assert_allclose(pos, origins[i], atol=1e-9)
        np.testing.assert_allclose(dirs_cam[i] @ rot.swapaxes(-1, -2), directions[i], atol=1e-6)
        frames, intrinsics = camera_eyes.render(world, i)
        # What MuJoCo drew for the right eye: its camera pose and the intrinsics from_fovy gives.
        view = mujoco.mjv_averageCamera(*camera_eyes.scene.camera[:2])
        np.testing.assert_allclose(view.pos, pos[1], atol=1e-6)
        np.testing.assert_allclose(view.forward, -rot[1][:, 2], atol=1e-6)
        np.testing.assert_allclose(view.up, rot[1][:, 1], atol=1e-6)
        fovy = float(eye_fovy(world.accept[i : i + 1], camera_eyes.height)[0])
        expected = Intrinsics.from_fovy(fovy, camera_eyes.width, camera_eyes.height)
        for got in intrinsics:
            np.testing.assert_allclose(
                [got.fx, got.fy, got.cx, got.cy],
                [expected.fx, expected.fy, expected.cx, expected.cy],
                rtol=1e-5,
            )
        # Arena surfaces render pure black or pure white.
        assert set(np.unique(frames)) <= {0, 255}


@pytest.mark.parametrize(("wall_height", "expected"), [(15.0, 4 / 16), (8.0, 8 / 16)])
def test_centre_facing_wall(wall_height: float, expected: float) -> None:
    """At the arena's centre, eyes forward with a 60 degree acceptance: the wall, 18 units off,
    fills the two middle sample rows (+-7.5 degrees) and the floor the bottom row (-22.5). The
    top row (+22.5) sees the wall when it is 15 high (its top at 33.7 degrees) and the ceiling
    when it is 8 (15.5 degrees)."""
    world = World(1, nthread=1)
    world.reset(np.zeros((1, 3)), np.array([wall_height]), np.zeros(1, dtype=np.uint64))
    world.set_eyes(np.zeros(1), np.full(1, math.radians(60.0)))
    cam_pose = world.model.cam_pos.copy(), world.model.cam_quat.copy(), world.model.cam_fovy.copy()
    with CameraEyes.from_world(world) as cam:
        camera = cam.photo(world)
    with pytest.raises(RuntimeError):
        cam.photo(world)
    # The cameras were placed in a private copy of the model: the world's is untouched.
    for before, after in zip(
        cam_pose, (world.model.cam_pos, world.model.cam_quat, world.model.cam_fovy), strict=True
    ):
        np.testing.assert_array_equal(before, after)
    np.testing.assert_array_equal(world.photo(), [[expected, expected]])
    np.testing.assert_array_equal(camera, world.photo())


def test_camera_agrees_with_rays(world: World, camera_eyes: CameraEyes) -> None:
    rays = world.photo()
    camera = camera_eyes.photo(world)
    assert camera.shape == (world.n, 2)
    levels = np.round(camera * eyes.SAMPLES)
    np.testing.assert_array_equal(levels / eyes.SAMPLES, camera)  # one of the 17 levels
    diff = np.abs(camera - rays)
    assert np.mean(diff <= ONE_LEVEL + 1e-12) >= AGREEMENT_MIN_FRACTION
    # Differences come from sample rays near an edge, a pixel's width at most: rare and small.
    assert np.mean(diff == 0) >= 0.8
    assert diff.max() <= 4 * ONE_LEVEL
