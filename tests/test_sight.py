"""Photoreceptor readings against values computed by hand from the arena's geometry."""

import math

import numpy as np
import pytest

from sagabot.hal.sim import SimBackend
from sagabot.model.eyes import SAMPLE_OFFSETS
from sagabot.model.params import ARENA_RADIUS, EYE_HEIGHT, ROBOT_RADIUS, WorldParams

# The wall is 36 flat panels tangent to the circle of radius 20: a sample whose wall hit lies
# closer than this to the wall's bottom or top edge is too close to call against a true circle.
POLYGON_MARGIN = 0.25


def hand_value(pose, mount, accept, wall_height, *, eye="left"):
    """Fraction of an eye's 16 samples that see white, from the geometry of a circular arena."""
    x, y, heading = pose
    side = 1 if eye == "left" else -1
    axis = heading + side * mount
    ex, ey = x + ROBOT_RADIUS * math.cos(axis), y + ROBOT_RADIUS * math.sin(axis)
    white = 0
    for du, dv in SAMPLE_OFFSETS:
        az, el = axis + du * accept, dv * accept
        dx, dy = math.cos(az), math.sin(az)
        b = ex * dx + ey * dy
        reach = -b + math.sqrt(b * b - (ex * ex + ey * ey) + ARENA_RADIUS**2)
        z = EYE_HEIGHT + reach * math.tan(el)
        assert min(abs(z), abs(z - wall_height)) > POLYGON_MARGIN, "sample too close to an edge"
        white += not 0 < z < wall_height
    return white / 16


def read_photo(pose, mount, accept, wall_height):
    config = WorldParams(motor_noise=0.0, motion_noise=0.0)
    with SimBackend(1, config=config) as robot:
        robot.set_eyes([mount], [accept])
        robot.reset([pose], wall_heights=wall_height)
        return robot.read().photo[0]


@pytest.mark.parametrize(
    ("pose", "mount", "accept", "wall_height"),
    [
        ((0.0, 0.0, 0.0), math.pi / 4, math.pi / 4, 15.0),  # at the centre
        ((0.0, 0.0, 1.0), math.pi / 3, 1.5, 15.0),
        ((0.0, 0.0, 0.0), math.pi / 6, math.pi / 3, 5.0),
        ((0.0, 0.0, -2.0), 0.4, 1.2, 40.0),
        ((18.0, 0.0, math.pi), math.pi / 4, math.pi / 2.5, 15.0),  # at the wall, facing away
        ((-9.0, 5.0, 0.3), 2.0, 0.7, 10.0),
    ],
)
def test_reading_matches_hand_computed_fraction(pose, mount, accept, wall_height):
    photo = read_photo(pose, mount, accept, wall_height)
    expected = [hand_value(pose, mount, accept, wall_height, eye=e) for e in ("left", "right")]
    assert photo.tolist() == expected


def test_centre_facing_wall_sees_floor_below_wall_for_known_cone():
    # Eye 18 from the wall at height 3; wall top 15 at elevation atan(12/18) = 33.7 deg, bottom
    # at -atan(3/18) = -9.5 deg. A 60-degree square view samples rows at +-22.5 and +-7.5 deg:
    # only the -22.5 deg row sees the floor, so 4 of 16 samples are white.
    photo = read_photo((0.0, 0.0, 0.0), 1e-6, math.pi / 3, 15.0)
    assert photo.tolist() == [0.25, 0.25]


@pytest.mark.parametrize("x", [17.5, 18.0])
def test_against_the_wall_facing_it_is_black(x):
    photo = read_photo((x, 0.0, 0.0), 0.0, math.pi / 4, 15.0)
    assert photo.tolist() == [0.0, 0.0]


def test_every_ray_hits_the_arena_and_walls_are_what_looks_black():
    rng = np.random.default_rng(11)
    n = 256
    radius = np.sqrt(rng.uniform(0, 18**2, n))
    angle = rng.uniform(-np.pi, np.pi, n)
    with SimBackend(n) as robots:
        robots.set_eyes(rng.uniform(0, np.pi, n), rng.uniform(0.1, 1.5, n))
        robots.reset(
            np.column_stack([radius * np.cos(angle), radius * np.sin(angle), angle]),
            wall_heights=rng.uniform(5, 40, n),
        )
        world = robots.world
        origins, directions = world.eye_rays()
        _, geomid = world.batch.ray(
            np.repeat(origins, 16, axis=1),
            directions.reshape(n, 32, 3),
            geomgroup=[1, 0, 0, 1, 0, 0],
        )
        photo = robots.read().photo
    assert (geomid >= 0).all(), "a closed arena: no ray escapes"
    names = np.array([world.model.geom(i).name for i in range(world.model.ngeom)])
    black = np.char.startswith(names[geomid], "wall").reshape(n, 2, 16)
    np.testing.assert_array_equal(photo, 1 - black.mean(axis=-1))


def test_lower_walls_make_the_centre_brighter():
    values = [read_photo((0.0, 0.0, 0.0), math.pi / 4, math.pi / 2, h)[0] for h in (40, 15, 5)]
    assert values[0] < values[1] < values[2]


def test_every_reading_is_one_of_17_levels():
    rng = np.random.default_rng(3)
    n = 32
    radius = np.sqrt(rng.uniform(0, 18**2, n))
    angle = rng.uniform(-np.pi, np.pi, n)
    poses = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), angle])
    with SimBackend(n) as robots:
        robots.set_eyes(rng.uniform(0, np.pi, n), rng.uniform(0.1, 1.5, n))
        robots.reset(poses, wall_heights=rng.uniform(5, 40, n))
        photo = robots.read().photo
    assert photo.shape == (n, 2)
    np.testing.assert_array_equal(photo * 16, np.round(photo * 16))
    assert ((photo >= 0) & (photo <= 1)).all()


def test_left_eye_sees_the_wall_on_the_robots_left():
    # At (0, 15) facing +x the wall is close on the left (+y) and far on the right.
    left, right = read_photo((0.0, 15.0, 0.0), math.pi / 3, math.pi / 2.5, 15.0)
    assert left < right
    mirrored = read_photo((0.0, -15.0, 0.0), math.pi / 3, math.pi / 2.5, 15.0)
    assert mirrored.tolist() == [right, left]


def test_photo_is_exactly_what_casting_every_ray_gives():
    """The arena's geometry decides almost every sample; where it does, it decides as mj_ray
    does, and the rest are cast: the readings are MuJoCo's, bit for bit."""
    rng = np.random.default_rng(5)
    n = 240
    with SimBackend(n) as robots:
        world = robots.world
        unsure = 0
        for round_ in range(4):
            # Half the robots against the wall (eyes beyond the wall's inscribed circle, some in
            # a panel), walls from the lowest to the highest.
            radius = np.where(np.arange(n) % 2, 18.0, 18.0 * np.sqrt(rng.uniform(0, 1, n)))
            angle = rng.uniform(-np.pi, np.pi, n)
            poses = np.column_stack(
                [radius * np.cos(angle), radius * np.sin(angle), rng.uniform(-np.pi, np.pi, n)]
            )
            heights = [rng.uniform(5, 40, n), np.full(n, 5.0), np.full(n, 40.0)][round_ % 3]
            robots.set_eyes(rng.uniform(0, np.pi, n), rng.uniform(np.pi / 36, np.pi / 2, n))
            robots.reset(poses, wall_heights=heights, seeds=round_)
            for _ in range(8):
                robots.drive(rng.uniform(-1, 1, (n, 2)))
                robots.step()
                np.testing.assert_array_equal(world.photo(), world.cast_sight().mean(axis=-1))
                unsure += world.sight.see(*_axes(*world.eye_rays()))[1].sum()
        assert unsure < 0.05 * 4 * 8 * n, "the geometry decides almost every robot's samples"


def _axes(origins, directions):
    """Rays (R, 2, 3) and (R, 2, S, 3) as Sight.see takes them: one array per axis, shaped
    eye, sample, robot."""
    return (
        tuple(origins[..., i].T for i in range(3)),
        tuple(directions[..., i].transpose(1, 2, 0) for i in range(3)),
    )


def _seam_rays(rng, n, heights, offsets):
    """n eyes inside the arena, each with one sample aimed at a point of the wall (a corner of
    its panels for one in five) a random one of ``offsets`` (m) above the wall's foot or top;
    and each sample's offset."""
    s = WorldParams().scale
    radius = 19.9 * np.sqrt(rng.uniform(0, 1, n))
    angle = rng.uniform(-np.pi, np.pi, n)
    eye_z = rng.uniform(0.5, heights - 0.5)
    origins = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), eye_z]) * s
    phi = 2 * np.pi * rng.integers(0, 36, n) / 36
    half_face = ARENA_RADIUS * np.tan(np.pi / 36)
    along = np.where(rng.uniform(size=n) < 0.2, half_face, rng.uniform(-1, 1, n) * half_face)
    x = ARENA_RADIUS * np.cos(phi) - along * np.sin(phi)
    y = ARENA_RADIUS * np.sin(phi) + along * np.cos(phi)
    seam = np.where(rng.uniform(size=n) < 0.5, 0.0, heights)
    offset = rng.choice(offsets, n)
    directions = np.column_stack([x * s, y * s, seam * s + offset]) - origins
    return origins, directions / np.linalg.norm(directions, axis=1, keepdims=True), offset


def test_sight_decides_samples_at_the_walls_edges_as_the_rays_do():
    offsets = np.array([0, 1e-12, 5e-10, 1e-9, 2e-9, 1e-8, 1e-7, 1e-5])
    offsets = np.concatenate([offsets, -offsets])
    rng = np.random.default_rng(8)
    n = 256
    with SimBackend(n) as robots:
        world = robots.world
        names = np.array([world.model.geom(i).name for i in range(world.model.ngeom)])
        for round_ in range(12):
            heights = [rng.uniform(5, 40, n), np.full(n, 5.0), np.full(n, 40.0)][round_ % 3]
            robots.reset(np.zeros((n, 3)), wall_heights=heights, seeds=round_)
            origins, directions, offset = _seam_rays(rng, 2 * n, np.repeat(heights, 2), offsets)
            origins, directions = origins.reshape(n, 2, 3), directions.reshape(n, 2, 1, 3)
            _, geomid = world.batch.ray(
                origins, directions.reshape(n, 2, 3), geomgroup=[1, 0, 0, 1, 0, 0]
            )
            cast = ~np.char.startswith(names[geomid], "wall")
            white, unsure = world.sight.see(*_axes(origins, directions))
            np.testing.assert_array_equal(white[:, 0].T[~unsure], cast[~unsure])
            clear = (np.abs(offset.reshape(n, 2)) >= 1e-8).all(axis=1)
            assert clear.any() and not unsure[clear].any(), "10 nm off an edge is decided"


def test_an_eye_in_a_panel_is_left_to_the_rays_and_one_at_a_corner_is_not():
    s = WorldParams().scale
    corner = ARENA_RADIUS / np.cos(np.pi / 36)  # the circle through the panels' corners
    in_panel = [corner - 0.01, 0.0, 3.0]  # beyond the middle of panel 0's face
    at_corner = [corner - 0.01, 0.0, 3.0]
    at_corner[:2] = (corner - 0.01) * np.cos(np.pi / 36), (corner - 0.01) * np.sin(np.pi / 36)
    origins = np.array([[in_panel] * 2, [at_corner] * 2]) * s
    directions = np.broadcast_to([-1.0, 0.0, 0.0], (2, 2, 1, 3))
    with SimBackend(2) as robots:
        robots.reset(np.zeros((2, 3)))
        white, unsure = robots.world.sight.see(*_axes(origins, directions))
    assert unsure.tolist() == [True, False]
    assert not white[..., 1].any(), "looking level across the arena: the far wall"


def test_a_robots_rays_are_the_same_cast_with_the_batch_or_on_their_own():
    rng = np.random.default_rng(2)
    n = 64
    with SimBackend(n) as robots:
        robots.set_eyes(rng.uniform(0, np.pi, n), rng.uniform(0.1, 1.5, n))
        robots.reset(np.column_stack([rng.uniform(-12, 12, (n, 2)), rng.uniform(-3, 3, n)]))
        robots.drive(rng.uniform(-1, 1, (n, 2)))
        robots.step()
        world = robots.world
        rows = np.flatnonzero(rng.uniform(size=n) < 0.3)
        for whole, some in zip(world.eye_rays(), world.eye_rays(rows), strict=True):
            np.testing.assert_array_equal(whole[rows], some)
        np.testing.assert_array_equal(world.cast_sight()[rows], world.cast_sight(rows))
