"""Kinematics and touch without physics (for the gantry), against the arena and the simulator."""

import numpy as np
import pytest

from sagabot.hal.gantry.kinematics import step_pose, touch
from sagabot.hal.sim import SimBackend
from sagabot.model.params import MAX_CENTRE_DISTANCE, WorldParams

CONFIG = WorldParams()
DT = CONFIG.control_dt


def test_full_forward_covers_the_top_speed():
    pose = step_pose(np.array([[0.0, 0.0, 0.5]]), np.array([[1.0, 1.0]]), DT, CONFIG)[0]
    step = CONFIG.top_speed * DT
    np.testing.assert_allclose(pose, [step * np.cos(0.5), step * np.sin(0.5), 0.5])


def test_opposite_wheels_spin_on_the_spot():
    pose = step_pose(np.array([[3.0, 4.0, 0.0]]), np.array([[1.0, -1.0]]), DT, CONFIG)[0]
    expected = -2 * CONFIG.top_speed / CONFIG.wheel_base * DT
    np.testing.assert_allclose(pose, [3.0, 4.0, expected])


def test_arcs_are_integrated_exactly():
    start = np.array([[-5.0, 1.0, 0.3]])
    motors = np.array([[0.9, 0.4]])
    one = step_pose(start, motors, 1.0, CONFIG)
    many = start
    for _ in range(100):
        many = step_pose(many, motors, 0.01, CONFIG)
    np.testing.assert_allclose(many, one, atol=1e-9)


def test_no_motor_sequence_leaves_the_arena():
    rng = np.random.default_rng(0)
    poses = np.zeros((2000, 3))
    for _ in range(300):
        poses = step_pose(poses, rng.uniform(-1, 1, (2000, 2)) * 5, DT, CONFIG)
        assert np.hypot(poses[:, 0], poses[:, 1]).max() <= MAX_CENTRE_DISTANCE + 1e-12


@pytest.mark.parametrize(
    ("pose", "expected"),
    [
        ((18.0, 0.0, 0.0), [1, 0, 1, 0, 0, 1]),  # against the wall, facing it
        ((18.0, 0.0, np.pi), [0, 1, 0, 1, 1, 0]),  # backed against it
        ((0.0, 0.0, 1.0), [0, 0, 0, 0, 0, 0]),  # in the middle
        ((0.0, 18.0, 0.0), [0, 0, 0, 0, 1, 1]),  # the wall on its left: its left whiskers
    ],
)
def test_touch_from_the_pose_and_the_arena(pose, expected):
    assert touch(np.array([pose]), CONFIG)[0].tolist() == expected


def test_touch_agrees_with_the_simulated_whiskers_and_bumpers():
    # Pressed against the wall forwards and backwards, alongside it, and free in the middle.
    poses = np.array([[14.0, 0.0, 0.0], [14.0, 0.0, np.pi], [0.0, 0.0, 0.0], [0.0, 14.0, 0.0]])
    motors = np.array([[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [0.0, 0.0]])
    with SimBackend(4, config=WorldParams(motor_noise=0.0, motion_noise=0.0)) as robots:
        robots.reset(poses)
        robots.drive(motors)
        for _ in range(10):
            robots.step()
        simulated = robots.read().tactile
        settled = robots.pose()
    np.testing.assert_array_equal(touch(settled, CONFIG), simulated)
