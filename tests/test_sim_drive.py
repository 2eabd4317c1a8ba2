"""The drive, on wheels and planar alike: top speed, spinning on the spot, arcs."""

import numpy as np
import pytest

from sagabot.hal.sim import SimBackend
from sagabot.model.params import DRIVES, WorldParams

QUIET = WorldParams(motor_noise=0.0, motion_noise=0.0)


@pytest.fixture(params=DRIVES)
def drive(request):
    return request.param


def quiet(drive):
    """The world without noise, on ``drive``."""
    return WorldParams(drive=drive, motor_noise=0.0, motion_noise=0.0)


def run(motors, steps, pose=(0.0, 0.0, 0.0), config=QUIET):
    with SimBackend(1, config=config) as robot:
        robot.reset([pose])
        robot.drive([motors])
        poses = [robot.pose()[0]]
        for _ in range(steps):
            robot.step()
            poses.append(robot.pose()[0])
    return np.array(poses)


def test_full_forward_speed_matches_the_configured_top_speed(drive):
    poses = run((1.0, 1.0), 12, pose=(-8.0, 0.0, 0.0), config=quiet(drive))
    per_step = np.diff(poses[:, 0])[4:]  # after the wheels have spun up
    expected = QUIET.top_speed * QUIET.control_dt
    assert per_step.mean() == pytest.approx(expected, rel=0.02)
    assert np.abs(poses[:, 1]).max() < 1e-6 and np.abs(poses[:, 2]).max() < 1e-6


def test_full_reverse_goes_backwards_at_the_same_speed(drive):
    poses = run((-1.0, -1.0), 12, pose=(8.0, 0.0, 0.0), config=quiet(drive))
    assert np.diff(poses[:, 0])[4:].mean() == pytest.approx(-0.9, rel=0.02)


def test_equal_and_opposite_wheels_spin_on_the_spot(drive):
    poses = run((1.0, -1.0), 20, config=quiet(drive))
    assert np.hypot(poses[:, 0], poses[:, 1]).max() < 0.05
    yaw_rate = np.diff(np.unwrap(poses[:, 2]))[4:]
    expected = -2 * QUIET.top_speed / QUIET.wheel_base * QUIET.control_dt  # clockwise
    assert yaw_rate.mean() == pytest.approx(expected, rel=0.05)


def test_unequal_wheels_drive_an_arc(drive):
    poses = run((1.0, 0.5), 25, pose=(-6.0, 0.0, 0.0), config=quiet(drive))
    heading = np.unwrap(poses[:, 2])
    assert heading[-1] < -0.5, "a faster left wheel turns the robot right"
    speed = np.hypot(*np.diff(poses[:, :2], axis=0).T)[5:]
    assert speed.mean() == pytest.approx(0.75 * 0.9, rel=0.05)


def test_wall_to_centre_at_full_speed_takes_15_to_20_timesteps(drive):
    poses = run((1.0, 1.0), 25, pose=(-16.0, 0.0, 0.0), config=WorldParams(drive=drive))
    arrived = int(np.argmax(poses[:, 0] >= 0.0))
    assert 15 <= arrived <= 20


def test_noise_scatters_robots_driving_the_same_commands(drive):
    with SimBackend(32, config=WorldParams(drive=drive)) as robots:
        robots.reset(np.tile([-8.0, 0.0, 0.0], (32, 1)), seeds=np.arange(32))
        robots.drive(np.ones((32, 2)))
        for _ in range(10):
            robots.step()
        end = robots.pose()
    assert end[:, 1].std() > 0.01 and end[:, 2].std() > 0.005
    assert abs(end[:, 1].mean()) < 3 * end[:, 1].std() / np.sqrt(32), "zero-mean: no drift"


@pytest.mark.parametrize("scale", [0.002, 0.05, 1.0])
def test_the_robot_moves_the_same_in_arena_units_at_any_scale(scale, drive):
    reference = run((1.0, 0.6), 30, pose=(-6.0, 2.0, 0.5), config=quiet(drive))
    scaled = run(
        (1.0, 0.6),
        30,
        pose=(-6.0, 2.0, 0.5),
        config=WorldParams(drive=drive, scale=scale, motor_noise=0.0, motion_noise=0.0),
    )
    np.testing.assert_allclose(scaled, reference, atol=1e-3)
