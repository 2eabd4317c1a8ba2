"""The HAL's contract itself, beyond any one backend: checks, copies, and close()."""

import numpy as np
import pytest

from sagabot.hal.api import Backend, Sensors
from sagabot.hal.sim import SimBackend


class FlakyStop(Backend):
    """A backend whose first attempt to stop its motors fails, as a serial write might."""

    control_dt = 0.1
    pose_source = "measured"

    def __init__(self):
        super().__init__(1)
        self.stop_attempts = 0
        self.motors = np.zeros((1, 2))

    def _reset(self, poses, wall_heights, seeds):
        pass

    def _set_eyes(self, mount, accept):
        pass

    def _read(self):
        return Sensors(np.zeros((1, 6), np.uint8), np.zeros((1, 2)))

    def _drive(self, motors):
        self.motors = motors

    def _step(self):
        pass

    def _pose(self):
        return np.zeros((1, 3))

    def _close(self):
        self.stop_attempts += 1
        if self.stop_attempts == 1:
            raise OSError("write failed")
        self.motors = np.zeros((1, 2))


def test_a_failed_close_can_be_retried_until_the_motors_stop():
    robot = FlakyStop()
    robot.drive([[1.0, 1.0]])
    with pytest.raises(OSError):
        robot.close()
    assert not robot.closed
    robot.close()
    assert robot.closed and not robot.motors.any() and robot.stop_attempts == 2


def test_drive_keeps_its_own_copy_of_the_command():
    with SimBackend(1) as robot:
        robot.reset(np.zeros((1, 3)))
        command = np.ones((1, 2))
        robot.drive(command)
        command[:] = np.nan  # the caller reuses its buffer
        robot.step()
        assert np.isfinite(robot.pose()).all() and robot.pose()[0, 0] > 0.1


@pytest.mark.parametrize("n", [0, -1, True, 2.5, "3"])
def test_bad_batch_sizes_are_refused(n):
    with pytest.raises(ValueError, match="n must be an integer"):
        SimBackend(n)


@pytest.mark.parametrize(
    ("kwargs", "word"), [({"nthread": -1}, "nthread"), ({"config": {}}, "config")]
)
def test_bad_backend_options_are_refused(kwargs, word):
    with pytest.raises(ValueError, match=word):
        SimBackend(1, **kwargs)


def test_complex_motors_are_refused():
    with SimBackend(1) as robot, pytest.raises(ValueError, match="real numbers"):
        robot.drive([[1 + 1j, 0]])
