"""The drive: top speed, spinning on the spot, arcs."""

import numpy as np
import pytest

from hal.sim import SimBackend
from model.config import WorldConfig

QUIET = WorldConfig(motor_noise=0.0, motion_noise=0.0)


def run(motors, steps, pose=(0.0, 0.0, 0.0), config=QUIET):
    with SimBackend(1, config=config) as robot:
        robot.reset([pose])
        robot.drive([motors])
        poses = [robot.pose()[0]]
        for _ in range(steps):
            robot.step()
            poses.append(robot.pose()[0])
    return np.array(poses)


def test_full_forward_speed_matches_the_configured_top_speed():
    poses = run((1.0, 1.0), 12, pose=(-8.0, 0.0, 0.0))
    per_step = np.diff(poses[:, 0])[4:]  # after the wheels have spun up
    expected = QUIET.top_speed * QUIET.control_dt
    assert per_step.mean() == pytest.approx(expected, rel=0.02)
    assert np.abs(poses[:, 1]).max() < 1e-6 and np.abs(poses[:, 2]).max() < 1e-6


def test_full_reverse_goes_backwards_at_the_same_speed():
    poses = run((-1.0, -1.0), 12, pose=(8.0, 0.0, 0.0))
    assert np.diff(poses[:, 0])[4:].mean() == pytest.approx(-0.9, rel=0.02)


def test_equal_and_opposite_wheels_spin_on_the_spot():
    poses = run((1.0, -1.0), 20)
    assert np.hypot(poses[:, 0], poses[:, 1]).max() < 0.05
    yaw_rate = np.diff(np.unwrap(poses[:, 2]))[4:]
    expected = -2 * QUIET.top_speed / QUIET.wheel_base * QUIET.control_dt  # clockwise
    assert yaw_rate.mean() == pytest.approx(expected, rel=0.05)


def test_unequal_wheels_drive_an_arc():
    poses = run((1.0, 0.5), 25, pose=(-6.0, 0.0, 0.0))
    heading = np.unwrap(poses[:, 2])
    assert heading[-1] < -0.5, "a faster left wheel turns the robot right"
    speed = np.hypot(*np.diff(poses[:, :2], axis=0).T)[5:]
    assert speed.mean() == pytest.approx(0.75 * 0.9, rel=0.05)


def test_noise_perturbs_but_does_not_bias_straight_driving():
    noisy = WorldConfig()
    ends = np.array([run((1.0, 1.0), 10, pose=(-8.0, 0.0, 0.0), config=noisy)[-1]])
    assert 8.0 < ends[0, 0] + 8.0 < 9.5
