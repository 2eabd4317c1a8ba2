"""The gantry head's camera (hal/gantry/calibration.py): the calibration file, where each
photoreceptor sample falls in the frame, the arena geometry of the parallax correction, and the
whole emulated camera path against the simulator's ray-cast photoreceptors.

The camera-path tests render for real: MUJOCO_GL must name a working OpenGL backend (egl when
headless).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from sagabot.hal.gantry.calibration import (
    Calibration,
    CalibrationError,
    HeadCamera,
    head_arena_points,
    photo_from_frame,
    view_rotation,
)
from sagabot.hal.sim import SimBackend
from sagabot.model import eyes
from sagabot.model.camera import Intrinsics
from sagabot.model.params import (
    ACCEPT_RANGE,
    ARENA_RADIUS,
    EYE_HEIGHT,
    MAX_CENTRE_DISTANCE,
    MOUNT_RANGE,
)

ONE_LEVEL = 1.0 / eyes.SAMPLES
#: Random head poses of the camera-path check; each gives two photoreceptor readings.
AGREEMENT_POSES = 100
AGREEMENT_WALL = 15.0
AGREEMENT_SEED = 1993
#: Measured at AGREEMENT_SEED (200 readings): 98.0% within one level and 86.5% exact with the
#: parallax correction, 88.0% within one and 64.0% exact without it. Over twelve other seeds the
#: corrected path gave 97.5-100% within one level, the uncorrected one 85.5-92.5%.
AGREEMENT_MIN_WITHIN_ONE = 0.95
#: Without the correction, at least this much less agreement (measured at AGREEMENT_SEED: 10
#: points within one level, 22.5 points exact; over the other seeds at least 6 and 15 points).
PARALLAX_MIN_GAIN_WITHIN_ONE = 0.03
PARALLAX_MIN_GAIN_EXACT = 0.1

#: A one-view calibration written out by hand: a forward-looking camera on the pan axis.
FRONT_ONLY = """\
width = 96
height = 96
threshold = 0.5

[[views]]
name = "front"
fx = 40.0
fy = 40.0
cx = 48.0
cy = 48.0
crop = [0, 0, 96, 96]
position = [0.0, 0.0, 3.0]
rotation = [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
"""


def _write(tmp_path, text: str):
    path = tmp_path / "camera.toml"
    path.write_text(text)
    return path


def _assert_same_calibration(got: Calibration, expected: Calibration) -> None:
    assert (got.width, got.height, got.threshold) == (
        expected.width,
        expected.height,
        expected.threshold,
    )
    assert len(got.views) == len(expected.views)
    for a, b in zip(got.views, expected.views, strict=True):
        assert (a.name, a.intrinsics, a.crop) == (b.name, b.intrinsics, b.crop)
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.rotation, b.rotation)


def _front_only() -> Calibration:
    return Calibration(width=96, height=96, views=(Calibration.emulated().views[0],))


# --- the calibration file ---------------------------------------------------------------------


def test_emulated_calibration_survives_a_save_and_load(tmp_path):
    calibration = Calibration.emulated()
    path = calibration.save(tmp_path / "camera.toml")
    _assert_same_calibration(Calibration.load(path), calibration)


def test_a_non_default_threshold_and_odd_views_survive_a_save_and_load(tmp_path):
    views = Calibration.emulated(tile=64, fov=math.radians(110.0)).views
    pitch = np.array([[1.0, 0.0, 0.0], [0.0, 0.8, -0.6], [0.0, 0.6, 0.8]])
    tilted = dataclasses.replace(
        views[1],
        name="tilted",
        intrinsics=Intrinsics(31.25, 30.5, 99.75, 30.125, 64, 64),
        position=np.array([0.25, -0.5, 2.75]),
        rotation=view_rotation(0.7) @ pitch,
    )
    calibration = Calibration(128, 128, (views[0], tilted), threshold=0.375)
    _assert_same_calibration(Calibration.load(calibration.save(tmp_path / "c.toml")), calibration)


def test_a_hand_written_calibration_loads(tmp_path):
    calibration = Calibration.load(_write(tmp_path, FRONT_ONLY))
    (view,) = calibration.views
    assert (calibration.width, calibration.height, calibration.threshold) == (96, 96, 0.5)
    assert view.name == "front" and view.crop == (0, 0, 96, 96)
    assert view.intrinsics == Intrinsics(40.0, 40.0, 48.0, 48.0, 96, 96)
    np.testing.assert_array_equal(view.rotation, view_rotation(0.0))


ROT = r"must be a 3 x 3 rotation matrix"
FRAME = r"must lie inside the 96 x 96 frame"


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("threshold = 0.5\n", "threshold = 0.5\ncolour = 1\n", r"colour: unknown key, expected"),
        ('name = "front"', 'name = "front"\nskew = 0.0', r"views\[0\]\.skew: unknown key"),
        ("height = 96\n", "", r"height: missing, expected an integer"),
        ("fx = 40.0\n", "", r"views\[0\]\.fx: missing, expected a finite number"),
        ("width = 96", "width = 0", r"width: must be a positive integer of pixels, got 0"),
        ("width = 96", "width = 96.0", r"width: expected an integer, got 96\.0"),
        ("crop = [0, 0, 96, 96]", "crop = [10, 0, 96, 96]", rf"views\[0\]\.crop: {FRAME}"),
        ("crop = [0, 0, 96, 96]", "crop = [0, 0, 96, 97]", rf"views\[0\]\.crop: {FRAME}"),
        ("crop = [0, 0, 96, 96]", "crop = [-1, 0, 96, 96]", rf"views\[0\]\.crop: {FRAME}"),
        ("crop = [0, 0, 96, 96]", "crop = [0, 0, 96]", r"views\[0\]\.crop: expected an array of 4"),
        ("crop = [0, 0, 96, 96]", "crop = [0.0, 0, 96, 96]", r"views\[0\]\.crop: expected an arr"),
        ("[0.0, 0.0, -1.0], [-1.0", "[0.0, 0.0, -2.0], [-1.0", rf"views\[0\]\.rotation: {ROT}"),
        ("[0.0, 0.0, -1.0], [-1.0", "[0.0, 0.0, 1.0], [-1.0", rf"views\[0\]\.rotation: {ROT}"),
        ("[0.0, 0.0, -1.0], [-1.0", "[0.0, 0.1, -1.0], [-1.0", rf"views\[0\]\.rotation: {ROT}"),
        (", [0.0, 1.0, 0.0]]", "]", r"views\[0\]\.rotation: expected an array of 3 arrays of 3"),
        ("threshold = 0.5", "threshold = 0.0", r"threshold: must be in \(0, 1\), got 0\.0"),
        ("threshold = 0.5", "threshold = 1.0", r"threshold: must be in \(0, 1\)"),
        ("threshold = 0.5", "threshold = -0.25", r"threshold: must be in \(0, 1\)"),
        ("threshold = 0.5", "threshold = 1.5", r"threshold: must be in \(0, 1\)"),
        ("threshold = 0.5", 'threshold = "half"', r"threshold: expected a finite number, got 'h"),
        ("fx = 40.0", "fx = -40.0", r"views\[0\]\.fx: must be > 0, got -40\.0 \(view 'front'\)"),
        ("fy = 40.0", "fy = nan", r"views\[0\]\.fy: expected a finite number, got nan"),
        ("position = [0.0, 0.0, 3.0]", "position = [0.0, 3.0]", r"views\[0\]\.position: expected"),
    ],
)
def test_a_bad_calibration_is_refused_naming_the_key(tmp_path, old, new, message):
    assert old in FRONT_ONLY
    path = _write(tmp_path, FRONT_ONLY.replace(old, new, 1))
    with pytest.raises(CalibrationError, match=rf"^{re.escape(str(path))}: {message}"):
        Calibration.load(path)


def test_a_calibration_without_views_is_refused(tmp_path):
    path = _write(tmp_path, FRONT_ONLY.split("[[views]]")[0])
    with pytest.raises(CalibrationError, match=r"views: missing, expected an array of tables"):
        Calibration.load(path)
    with pytest.raises(CalibrationError, match=r"^calibration: views: must hold at least one"):
        Calibration.from_dict({"width": 96, "height": 96, "views": []})
    with pytest.raises(CalibrationError, match=r"^calibration: views: expected an array of tables"):
        Calibration.from_dict({"width": 96, "height": 96, "views": 3})


def test_a_view_without_a_name_is_named_by_its_place(tmp_path):
    path = _write(tmp_path, FRONT_ONLY.replace('name = "front"\n', ""))
    assert [view.name for view in Calibration.load(path).views] == ["view0"]


def test_a_file_that_is_not_toml_is_refused(tmp_path):
    path = _write(tmp_path, "width = = 96\n")
    with pytest.raises(CalibrationError, match=r"camera\.toml: not valid TOML"):
        Calibration.load(path)


def test_a_missing_calibration_file_is_refused(tmp_path):
    with pytest.raises(CalibrationError, match=r"nowhere\.toml: cannot read the calibration file"):
        Calibration.load(tmp_path / "nowhere.toml")


# --- where the samples fall -------------------------------------------------------------------


def _assert_in_some_view(calibration: Calibration, pixels: np.ndarray) -> None:
    assert pixels.shape == (2, eyes.SAMPLES, 2) and np.isfinite(pixels).all()
    u, v = pixels[..., 0], pixels[..., 1]
    assert (u >= 0).all() and (u <= calibration.width).all()
    assert (v >= 0).all() and (v <= calibration.height).all()
    assert np.any([view.contains(pixels) for view in calibration.views], axis=0).all()


def test_the_emulated_camera_sees_every_eye_setting_from_afar():
    calibration = Calibration.emulated()
    for mount in np.linspace(*MOUNT_RANGE, 31):
        for accept in np.linspace(*ACCEPT_RANGE, 15):
            _assert_in_some_view(calibration, calibration.eye_pixels(mount, accept))


def test_the_emulated_camera_sees_every_eye_setting_from_any_pose():
    calibration = Calibration.emulated()
    rng = np.random.default_rng(7)
    r = MAX_CENTRE_DISTANCE * np.sqrt(rng.uniform(0.0, 1.0, 300))
    r[:100] = MAX_CENTRE_DISTANCE  # against the wall, where the parallax is largest
    phi = rng.uniform(-np.pi, np.pi, r.size)
    poses = np.column_stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-np.pi, np.pi, r.size)])
    mounts = rng.uniform(*MOUNT_RANGE, r.size)
    accepts = rng.uniform(*ACCEPT_RANGE, r.size)
    accepts[::3] = ACCEPT_RANGE[1]
    for k, (pose, mount, accept) in enumerate(zip(poses, mounts, accepts, strict=True)):
        wall = (5.0, 40.0)[k % 2]
        pixels = calibration.eye_pixels(mount, accept, pose=pose, wall_height=wall)
        _assert_in_some_view(calibration, pixels)


@pytest.mark.parametrize(
    ("mount", "left_centre", "right_centre"),
    [
        (0.0, (48.0, 48.0), (48.0, 48.0)),  # both in the front view
        (0.5 * math.pi, (144.0, 48.0), (144.0, 144.0)),  # the left and the right view
        (math.pi, (48.0, 144.0), (48.0, 144.0)),  # both in the back view
    ],
)
def test_optical_axes_fall_on_the_centre_of_the_view_they_face(mount, left_centre, right_centre):
    calibration = Calibration.emulated()
    accept = ACCEPT_RANGE[0]
    pixels = calibration.eye_pixels(mount, accept)
    f = calibration.views[0].intrinsics.fx
    reach = f * math.tan(0.5 * accept) * math.sqrt(2) + 1e-6  # the square's corner
    for side, centre in enumerate((left_centre, right_centre)):
        offset = pixels[side] - np.array(centre)
        assert np.abs(offset).max() <= reach
        np.testing.assert_allclose(offset.mean(axis=0), 0.0, atol=1e-9)
        grid = pixels[side].reshape(eyes.SUPERSAMPLE, eyes.SUPERSAMPLE, 2)
        # Azimuth (to the left) grows along a row: u falls; elevation falls down the rows: v grows.
        assert (np.diff(grid[..., 0], axis=1) < 0).all() and (
            np.diff(grid[..., 1], axis=0) > 0
        ).all()


@pytest.mark.parametrize(
    ("degrees", "left_view", "right_view"), [(40.0, "front", "front"), (50.0, "left", "right")]
)
def test_a_sample_seen_by_two_views_is_read_from_the_one_facing_it(degrees, left_view, right_view):
    calibration = Calibration.emulated()  # 100 degree views 90 degrees apart: they overlap
    views = {view.name: view for view in calibration.views}
    pixels = calibration.eye_pixels(math.radians(degrees), ACCEPT_RANGE[0])
    for side, name in enumerate((left_view, right_view)):
        assert views[name].contains(pixels[side]).all()


def test_a_front_camera_refuses_a_rear_facing_eye_naming_the_photoreceptor():
    calibration = _front_only()
    _assert_in_some_view(calibration, calibration.eye_pixels(0.2, 0.3))
    with pytest.raises(CalibrationError, match=r"left photoreceptor's sample \d+ at mount 3\.09"):
        calibration.eye_pixels(math.pi - 0.05, 0.3)
    with pytest.raises(CalibrationError, match=r"photoreceptor's sample \d+"):
        calibration.eye_pixels(math.pi - 0.05, 0.3, pose=np.array([3.0, -2.0, 1.0]))


# --- the arena seen from the head -------------------------------------------------------------


def _hit(origin, direction, pose, wall_height=15.0) -> np.ndarray:
    direction = np.asarray(direction, dtype=np.float64)
    return head_arena_points(
        np.array([origin], dtype=np.float64),
        np.array([direction / np.linalg.norm(direction)]),
        np.asarray(pose, dtype=np.float64),
        wall_height,
    )[0]


@pytest.mark.parametrize(
    ("origin", "direction", "pose", "wall_height", "expected"),
    [
        # Level rays from the centre meet the wall at its radius, whatever the heading.
        ((0, 0, 3), (1, 0, 0), (0, 0, 0), 15.0, (ARENA_RADIUS, 0, 3)),
        ((0, 0, 3), (0, -1, 0), (0, 0, 2.0), 15.0, (0, -ARENA_RADIUS, 3)),
        # From the body rim, as a photoreceptor sees it.
        ((2, 0, 3), (1, 0, 0), (0, 0, 0), 15.0, (ARENA_RADIUS, 0, 3)),
        # 45 degrees down from height 3: the floor 3 units out.
        ((0, 0, 3), (1, 0, -1), (0, 0, 0), 15.0, (3, 0, 0)),
        ((0, 0, 3), (0, 1, -1), (4, 5, 0.3), 15.0, (0, 3, 0)),
        # Straight up: the ceiling at the wall's height; 45 degrees up: the ceiling 12 out.
        ((0, 0, 3), (0, 0, 1), (0, 0, 0), 15.0, (0, 0, 15)),
        ((0, 0, 3), (1, 0, 1), (0, 0, 0), 15.0, (12, 0, 15)),
        ((0, 0, 3), (1, 0, 1), (0, 0, 0), 5.0, (2, 0, 5)),
        # A shallow rise meets the wall below the ceiling: 20 out, 2 up.
        ((0, 0, 3), (10, 0, 1), (0, 0, 0), 15.0, (ARENA_RADIUS, 0, 5)),
        # Off centre and turned: head frame in, head frame out. The head at (5, 0) facing +y.
        ((0, 0, 3), (1, 0, 0), (5, 0, 0.5 * math.pi), 15.0, (math.sqrt(375.0), 0, 3)),
        ((0, 0, 3), (0, 1, 0), (5, 0, 0.5 * math.pi), 15.0, (0, 25, 3)),
        ((0, 0, 3), (0, -1, 0), (5, 0, 0.5 * math.pi), 15.0, (0, -15, 3)),
        # Facing the centre from (-10, 0): the far wall 30 ahead.
        ((0, 0, 3), (1, 0, 0), (-10, 0, 0), 15.0, (30, 0, 3)),
        ((0, 0, 3), (-1, 0, 0), (-10, 0, math.pi), 15.0, (-30, 0, 3)),
        ((0, 0, 3), (1, 0, 0), (-10, 0, math.pi), 15.0, (10, 0, 3)),
    ],
)  # fmt: skip
def test_head_rays_meet_the_arena_where_geometry_says(
    origin, direction, pose, wall_height, expected
):
    np.testing.assert_allclose(_hit(origin, direction, pose, wall_height), expected, atol=1e-9)


def test_head_arena_points_keeps_the_shape_of_its_rays():
    origins, directions = eyes.eye_rays_body(np.array([0.7]), np.array([0.1]))
    origins = np.broadcast_to(origins[0][:, None, :], directions[0].shape)
    points = head_arena_points(origins, directions[0], np.array([1.0, 2.0, 0.3]), 15.0)
    assert points.shape == (2, eyes.SAMPLES, 3)
    # Every sample ray is level within a few degrees: it meets the wall, not the floor or ceiling.
    c, s = math.cos(0.3), math.sin(0.3)
    world_xy = points[..., :2] @ np.array([[c, s], [-s, c]]) + [1.0, 2.0]
    np.testing.assert_allclose(np.hypot(*world_xy.T), ARENA_RADIUS, rtol=1e-9)
    assert (points[..., 2] > 0).all() and (points[..., 2] < 15.0).all()
    # And each lies on its ray from the photoreceptor.
    along = points - origins
    cos = (along * directions[0]).sum(-1) / np.linalg.norm(along, axis=-1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)
    assert np.allclose(origins[..., 2], EYE_HEIGHT)


# --- the whole camera path --------------------------------------------------------------------


@pytest.fixture(scope="module")
def readings():
    """(ray-cast, camera with the parallax correction, camera without it) photo levels, each
    (AGREEMENT_POSES, 2), at random head poses and eye settings."""
    rng = np.random.default_rng(AGREEMENT_SEED)
    n = AGREEMENT_POSES
    r = MAX_CENTRE_DISTANCE * np.sqrt(rng.uniform(0.0, 1.0, n))
    phi = rng.uniform(-np.pi, np.pi, n)
    poses = np.column_stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-np.pi, np.pi, n)])
    mounts = rng.uniform(*MOUNT_RANGE, n)
    accepts = rng.uniform(*ACCEPT_RANGE, n)
    calibration = Calibration.emulated()
    ray, corrected, uncorrected = [], [], []
    sim = SimBackend(1, nthread=1)
    try:
        with HeadCamera(calibration, wall_height=AGREEMENT_WALL) as camera:
            for pose, mount, accept in zip(poses, mounts, accepts, strict=True):
                frame = camera.render(pose)
                assert frame.shape == (calibration.height, calibration.width, 3)
                near = calibration.eye_pixels(mount, accept, pose=pose, wall_height=AGREEMENT_WALL)
                far = calibration.eye_pixels(mount, accept)
                corrected.append(photo_from_frame(frame, near, calibration.threshold))
                uncorrected.append(photo_from_frame(frame, far, calibration.threshold))
                sim.set_eyes(np.array([mount]), np.array([accept]))
                sim.reset(pose[None], wall_heights=AGREEMENT_WALL)
                ray.append(sim.read().photo[0])
    finally:
        sim.close()
    return np.array(ray), np.array(corrected), np.array(uncorrected)


def _agreement(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Fractions of readings within one level, and exactly equal."""
    levels = np.abs(a - b) / ONE_LEVEL
    return float((levels <= 1 + 1e-9).mean()), float((levels < 1e-9).mean())


def test_the_camera_path_matches_the_ray_cast_photoreceptors(readings):
    ray, corrected, _ = readings
    # Both give levels k/16, so agreement is a count of whole levels.
    for photo in (ray, corrected):
        np.testing.assert_allclose(photo * eyes.SAMPLES, np.round(photo * eyes.SAMPLES), atol=1e-9)
    within_one, _ = _agreement(corrected, ray)
    assert within_one >= AGREEMENT_MIN_WITHIN_ONE


def test_the_parallax_correction_matters(readings):
    ray, corrected, uncorrected = readings
    with_pose = _agreement(corrected, ray)
    without_pose = _agreement(uncorrected, ray)
    assert without_pose[0] <= with_pose[0] - PARALLAX_MIN_GAIN_WITHIN_ONE
    assert without_pose[1] <= with_pose[1] - PARALLAX_MIN_GAIN_EXACT


def test_the_head_camera_shows_the_arena_black_and_white():
    calibration = Calibration.emulated()
    with HeadCamera(calibration, wall_height=AGREEMENT_WALL) as camera:
        frame = camera.render(np.array([0.0, 0.0, 0.0]))
        again = camera.render(np.array([0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(frame, again)
    grey = frame.mean(axis=-1) / 255.0
    # Not a blank frame: both black and white are seen.
    assert (grey < calibration.threshold).any() and (grey > calibration.threshold).any()
    with pytest.raises(RuntimeError, match="closed"):
        camera.render(np.zeros(3))


@pytest.mark.parametrize(
    "change",
    [
        {"fy": 41.0},  # non-square pixels
        {"cx": 50.0},  # principal point off the crop's centre
        {"cy": 47.0},
    ],
)
def test_the_head_camera_refuses_a_calibration_it_cannot_render(change):
    calibration = Calibration.emulated()
    front = calibration.views[0]
    bent = dataclasses.replace(front, intrinsics=dataclasses.replace(front.intrinsics, **change))
    bad = dataclasses.replace(calibration, views=(bent, *calibration.views[1:]))
    with pytest.raises(CalibrationError, match=r"'front' cannot be rendered"):
        HeadCamera(bad)


def test_the_head_camera_refuses_views_of_different_sizes():
    small = Calibration.emulated(tile=48).views[0]
    calibration = Calibration.emulated()
    mixed = dataclasses.replace(calibration, views=(small, *calibration.views[1:]))
    with pytest.raises(CalibrationError, match=r"one crop size"):
        HeadCamera(mixed)
