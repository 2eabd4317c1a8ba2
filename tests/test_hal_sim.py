"""The sim backend against the HAL conformance suite, and what only a simulation can do."""

import numpy as np
import pytest

from sagabot.hal.conformance import BackendConformance
from sagabot.hal.sim import SimBackend


class TestSimConformance(BackendConformance):
    sizes = (1, 3)

    def make_backend(self, n):
        return SimBackend(n)

    def motors_stopped(self, backend):
        return not backend.world.batch.bind("ctrl").any()


def test_wall_heights_outside_their_range_are_refused():
    with SimBackend(2) as robots, pytest.raises(ValueError, match=r"wall_heights must be <= 40"):
        robots.reset(np.zeros((2, 3)), wall_heights=[15.0, 41.0])


def test_wall_height_per_robot_changes_what_it_sees():
    with SimBackend(2) as robots:
        robots.set_eyes([0.5, 0.5], [1.5, 1.5])
        robots.reset(np.zeros((2, 3)), wall_heights=[5.0, 40.0])
        photo = robots.read().photo
    assert photo[0, 0] > photo[1, 0]


@pytest.mark.parametrize("seeds", [-1, 1.5, "x", np.zeros(3, dtype=int)])
def test_bad_seeds_are_refused(seeds):
    with SimBackend(2) as robots, pytest.raises(ValueError, match="seeds"):
        robots.reset(np.zeros((2, 3)), seeds=seeds)


def test_step_before_reset_is_an_error():
    from sagabot.hal.api import HalError

    with SimBackend(1) as robot, pytest.raises(HalError, match="reset"):
        robot.step()


def test_unknown_photo_mode_is_refused():
    with pytest.raises(ValueError, match="photo_mode"):
        SimBackend(1, photo_mode="sonar")


class TestSimCameraConformance(BackendConformance):
    """The camera-rendered photoreceptors behind the same API."""

    sizes = (2,)

    def make_backend(self, n):
        return SimBackend(n, photo_mode="camera")

    def motors_stopped(self, backend):
        return not backend.world.batch.bind("ctrl").any()


def test_camera_mode_reads_as_ray_mode_at_the_centre():
    readings = []
    for mode in ("rays", "camera"):
        with SimBackend(1, photo_mode=mode) as robot:
            robot.set_eyes([0.4], [1.0])
            robot.reset(np.zeros((1, 3)), wall_heights=15.0)
            readings.append(robot.read().photo)
    np.testing.assert_array_equal(readings[0], readings[1])


def test_a_diverging_simulation_is_a_fault_not_a_silent_reset(tmp_path, monkeypatch):
    from sagabot.hal.api import HalFault

    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the working dir
    with SimBackend(3) as robots:
        robots.reset(np.zeros((3, 3)))
        robots.world.batch.bind("qvel")[1] = 1e30  # what a numerical blow-up looks like
        robots.drive(np.zeros((3, 2)))
        with pytest.raises(HalFault, match=r"1 robot\(s\) \(1\) became unstable"):
            robots.step()
