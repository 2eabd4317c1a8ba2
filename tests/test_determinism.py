"""Same seed, same trajectories: whatever the thread count, whatever the batch, on either
drive."""

import numpy as np
import pytest

from sagabot.hal.sim import SimBackend
from sagabot.model.params import DRIVES, WorldParams


@pytest.fixture(params=DRIVES)
def drive(request):
    return request.param


def trajectories(n, nthread, seeds, poses, heights, motors, eyes=None, drive="wheels"):
    with SimBackend(n, nthread=nthread, config=WorldParams(drive=drive)) as robots:
        robots.set_eyes(*(eyes if eyes is not None else (np.full(n, 0.5), np.full(n, 0.8))))
        robots.reset(poses, wall_heights=heights, seeds=seeds)
        out = []
        for command in motors:
            robots.drive(command)
            robots.step()
            sensors = robots.read()
            out.append(np.concatenate([robots.pose(), sensors.photo, sensors.tactile], axis=1))
    return np.stack(out)


def scenario(n, seed=5, steps=40):
    rng = np.random.default_rng(seed)
    radius = np.sqrt(rng.uniform(0, 17**2, n))
    angle = rng.uniform(-np.pi, np.pi, n)
    poses = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), angle])
    motors = np.repeat(rng.uniform(-1, 1, (steps // 5, n, 2)), 5, axis=0)
    return rng.integers(0, 2**32, n), poses, rng.uniform(5, 40, n), motors


def test_identical_for_any_thread_count(drive):
    seeds, poses, heights, motors = scenario(64)
    one = trajectories(64, 1, seeds, poses, heights, motors, drive=drive)
    two = trajectories(64, 2, seeds, poses, heights, motors, drive=drive)
    np.testing.assert_array_equal(one, two)


def test_robots_stepped_in_parts_move_as_they_do_stepped_together(drive):
    seeds, poses, heights, motors = scenario(64)
    together = trajectories(64, 2, seeds, poses, heights, motors, drive=drive)
    with SimBackend(64, nthread=2, config=WorldParams(drive=drive)) as robots:
        robots.set_eyes(np.full(64, 0.5), np.full(64, 0.8))
        robots.reset(poses, wall_heights=heights, seeds=seeds)
        parts = [(robots.part(a, b), slice(a, b)) for a, b in ((0, 20), (20, 21), (21, 64))]
        out = []
        for command in motors:
            for part, rows in parts:
                part.drive(command[rows])
                part.step()
            sensors = robots.read()
            out.append(np.concatenate([robots.pose(), sensors.photo, sensors.tactile], axis=1))
    np.testing.assert_array_equal(np.stack(out), together)


def test_robot_of_a_batch_moves_as_it_does_alone(drive):
    seeds, poses, heights, motors = scenario(64)
    rng = np.random.default_rng(9)
    eyes = rng.uniform(0, np.pi, 64), rng.uniform(0.1, 1.5, 64)
    batch = trajectories(64, 0, seeds, poses, heights, motors, eyes, drive=drive)
    for k in (0, 17, 63):
        one = slice(k, k + 1)
        own_eyes = (eyes[0][one], eyes[1][one])
        alone = trajectories(
            1, 1, seeds[one], poses[one], heights[one], motors[:, one], own_eyes, drive=drive
        )
        np.testing.assert_array_equal(batch[:, k : k + 1], alone)


def test_different_seeds_give_different_noise():
    _, poses, heights, motors = scenario(2)
    poses[1] = poses[0]
    heights[1] = heights[0]
    motors[:, 1] = motors[:, 0]
    out = trajectories(2, 1, np.array([1, 2]), poses, heights, motors)
    assert not np.array_equal(out[:, 0, :3], out[:, 1, :3])
    same = trajectories(2, 1, np.array([1, 1]), poses, heights, motors)
    np.testing.assert_array_equal(same[:, 0], same[:, 1])


def test_one_seed_for_the_batch_gives_robot_0_its_own_seed():
    _, poses, heights, motors = scenario(3)
    batch = trajectories(3, 1, 7, poses, heights, motors)
    alone = trajectories(1, 1, [7], poses[:1], heights[:1], motors[:, :1])
    np.testing.assert_array_equal(batch[:, :1], alone)
