"""Bumpers and whiskers read from MuJoCo contacts, on wheels and planar alike."""

import numpy as np
import pytest

from sagabot.hal.api import TACTILE_ORDER
from sagabot.hal.sim import SimBackend
from sagabot.model.params import DRIVES, WorldParams

FB, BB, FRW, BRW, BLW, FLW = range(6)


@pytest.fixture(params=DRIVES)
def drive(request):
    return request.param


def drive_log(drive, pose, motors, steps, wall_height=15.0):
    """The tactile reading after each of ``steps`` steps under constant ``motors``."""
    config = WorldParams(drive=drive, motor_noise=0.0, motion_noise=0.0)
    with SimBackend(1, config=config) as robot:
        robot.reset([pose], wall_heights=wall_height)
        robot.drive([motors])
        log = []
        for _ in range(steps):
            robot.step()
            log.append(robot.read().tactile[0].copy())
    return np.array(log)


def first_on(log, index):
    hits = np.flatnonzero(log[:, index])
    return int(hits[0]) if hits.size else None


def test_order_is_the_papers():
    assert TACTILE_ORDER == ("FB", "BB", "FRW", "BRW", "BLW", "FLW")


@pytest.mark.parametrize("wall_height", [5.0, 15.0, 40.0])
def test_driving_forward_into_the_wall_sets_front_bumper_and_front_whiskers(wall_height, drive):
    log = drive_log(drive, (10.0, 0.0, 0.0), (1.0, 1.0), 20, wall_height)
    assert log[-1].tolist() == [1, 0, 1, 0, 0, 1]


def test_whiskers_fire_before_the_bumper(drive):
    # At a third of top speed, 0.3 units a timestep: the whiskers reach 0.47 beyond the bumper.
    log = drive_log(drive, (10.0, 0.0, 0.0), (0.33, 0.33), 40)
    bumper, right, left = first_on(log, FB), first_on(log, FRW), first_on(log, FLW)
    assert None not in (bumper, right, left)
    assert right < bumper and left < bumper
    assert not log[: min(right, left)].any(), "nothing touches before the first whisker"


def test_reversing_into_the_wall_sets_back_bumper(drive):
    log = drive_log(drive, (10.0, 0.0, np.pi), (-1.0, -1.0), 20)
    assert log[-1, BB] == 1 and log[-1, FB] == 0
    assert log[-1, BRW] == 1 and log[-1, BLW] == 1


def test_spinning_at_the_centre_touches_nothing(drive):
    log = drive_log(drive, (0.0, 0.0, 0.0), (1.0, -1.0), 30)
    assert not log.any()


@pytest.mark.parametrize("wall_height", [5.0, 15.0, 40.0])
def test_wall_stops_the_robot_without_bounce_or_tunnelling(wall_height, drive):
    with SimBackend(1, config=WorldParams(drive=drive)) as robot:
        robot.reset([(10.0, 0.0, 0.0)], wall_heights=wall_height)
        robot.drive([(1.0, 1.0)])
        distances = []
        for _ in range(30):
            robot.step()
            distances.append(np.hypot(*robot.pose()[0, :2]))
    distances = np.array(distances)
    # The planar robot carries its motors' inertia into the wall with it, at 20 ms steps, where
    # the wheeled one's wheels slip: it sinks further in at the impact (model/spec/planar.py).
    reach = {"wheels": 18.1, "planar": 18.25}[drive]
    assert distances.max() < reach, "the body never passes into the wall"
    # Inelastic: once pressed against the wall it stays there.
    assert np.abs(distances[-10:] - distances[-1]).max() < 0.1
