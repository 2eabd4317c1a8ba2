"""The HAL conformance suite: what every backend must do. A backend's test module subclasses
``BackendConformance`` and says how to make one (``make_backend``), where a robot may safely
start (``start_poses``), and how to tell its motors are stopped (``motors_stopped``). It needs
pytest (the ``test`` extra); a conftest.py that calls
``pytest.register_assert_rewrite("sagabot.hal.conformance")`` before importing it gets failures
that show the values compared."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sagabot.hal.api import (
    ACCEPT_RANGE,
    MOUNT_RANGE,
    TACTILE_ORDER,
    Backend,
    BackendClosed,
    Sensors,
)

LEVELS = np.arange(17) / 16


class BackendConformance:
    #: Batch sizes the backend supports in these checks (hardware: 1 only).
    sizes: tuple[int, ...] = (1, 3)

    def make_backend(self, n: int) -> Backend:
        raise NotImplementedError

    def start_poses(self, n: int) -> np.ndarray:
        """(n, 3) safe start poses: near the centre, facing +x."""
        return np.column_stack([np.linspace(-3, 3, n), np.zeros(n), np.zeros(n)])

    def motors_stopped(self, backend: Backend) -> bool:
        raise NotImplementedError

    def pytest_generate_tests(self, metafunc):
        if "size" in metafunc.fixturenames:
            metafunc.parametrize("size", metafunc.cls.sizes)

    @pytest.fixture
    def robots(self, size):
        backend = self.make_backend(size)
        backend.reset(self.start_poses(backend.n))
        yield backend
        backend.close()

    def test_declares_timing_and_pose_source(self, robots):
        assert robots.control_dt > 0
        assert robots.pose_source in ("exact", "measured")

    def test_read_gives_tactile_bits_and_photo_levels(self, robots):
        sensors = robots.read()
        assert isinstance(sensors, Sensors)
        assert sensors.tactile.shape == (robots.n, len(TACTILE_ORDER))
        assert sensors.tactile.dtype == np.uint8
        assert set(np.unique(sensors.tactile)) <= {0, 1}
        assert sensors.photo.shape == (robots.n, 2)
        assert np.isin(sensors.photo, LEVELS).all()

    def test_pose_is_finite_and_where_it_was_put(self, robots):
        pose = robots.pose()
        assert pose.shape == (robots.n, 3)
        assert np.isfinite(pose).all()
        np.testing.assert_allclose(pose[:, :2], self.start_poses(robots.n)[:, :2], atol=0.2)

    def test_forward_drive_moves_along_the_heading(self, robots):
        before = robots.pose()
        robots.drive(np.ones((robots.n, 2)))
        for _ in range(3):
            robots.step()
        after = robots.pose()
        heading = before[:, 2]
        advance = (after[:, 0] - before[:, 0]) * np.cos(heading) + (
            after[:, 1] - before[:, 1]
        ) * np.sin(heading)
        assert (advance > 0.5).all()

    def test_zero_motors_hold_still(self, robots):
        before = robots.pose()
        robots.drive(np.zeros((robots.n, 2)))
        for _ in range(3):
            robots.step()
        np.testing.assert_allclose(robots.pose()[:, :2], before[:, :2], atol=0.3)

    @pytest.mark.parametrize(
        ("motors", "words"),
        [
            (lambda n: np.zeros(n), ["motors", "shape", "got ("]),
            (lambda n: np.zeros((n, 3)), ["motors", "shape"]),
            (lambda n: np.full((n, 2), np.nan), ["motors", "finite", "nan"]),
            (lambda n: np.full((n, 2), 1.5), ["motors", "<= 1", "1.5"]),
            (lambda n: np.full((n, 2), -2.0), ["motors", ">= -1", "-2"]),
            (lambda n: [["fast", "slow"]] * n, ["motors", "numbers"]),
        ],
    )
    def test_bad_motors_are_refused_with_a_clear_error(self, robots, motors, words):
        with pytest.raises(ValueError) as error:
            robots.drive(motors(robots.n))
        for word in words:
            assert word in str(error.value)

    @pytest.mark.parametrize(
        ("mount", "accept", "word"),
        [
            (MOUNT_RANGE[1] + 0.1, 0.5, "mount"),
            (-0.1, 0.5, "mount"),
            (0.5, ACCEPT_RANGE[0] / 2, "accept"),
            (0.5, ACCEPT_RANGE[1] + 0.1, "accept"),
            (math.nan, 0.5, "mount"),
        ],
    )
    def test_eye_angles_outside_their_range_are_refused(self, robots, mount, accept, word):
        with pytest.raises(ValueError, match=word):
            robots.set_eyes(np.full(robots.n, mount), np.full(robots.n, accept))

    def test_eye_angles_of_the_wrong_shape_are_refused(self, robots):
        with pytest.raises(ValueError, match=r"mount must have shape"):
            robots.set_eyes(np.full(robots.n + 1, 0.5), np.full(robots.n + 1, 0.5))

    def test_every_eye_setting_in_range_is_accepted(self, robots):
        n = robots.n
        robots.set_eyes(np.full(n, MOUNT_RANGE[0]), np.full(n, ACCEPT_RANGE[0]))
        robots.set_eyes(np.full(n, MOUNT_RANGE[1]), np.full(n, ACCEPT_RANGE[1]))
        assert np.isin(robots.read().photo, LEVELS).all()

    def test_poses_outside_the_arena_are_refused(self, robots):
        poses = self.start_poses(robots.n)
        poses[-1, :2] = (15.0, 12.0)
        with pytest.raises(ValueError, match=r"poses\[\d+\].*arena centre"):
            robots.reset(poses)

    def test_poses_of_the_wrong_shape_are_refused(self, robots):
        with pytest.raises(ValueError, match=r"poses must have shape"):
            robots.reset(np.zeros((robots.n, 2)))

    def test_close_stops_the_motors_and_is_idempotent(self, robots):
        robots.drive(np.ones((robots.n, 2)))
        robots.step()
        robots.close()
        assert self.motors_stopped(robots)
        robots.close()
        assert robots.closed

    def test_a_closed_backend_refuses_everything(self, robots):
        robots.close()
        for call in (
            robots.read,
            robots.step,
            robots.pose,
            lambda: robots.drive(np.zeros((robots.n, 2))),
            lambda: robots.reset(self.start_poses(robots.n)),
            lambda: robots.set_eyes(np.full(robots.n, 0.5), np.full(robots.n, 0.5)),
        ):
            with pytest.raises(BackendClosed):
                call()

    def test_context_manager_closes_and_stops_on_an_exception(self):
        backend = self.make_backend(self.sizes[0])
        with pytest.raises(KeyError), backend:
            backend.reset(self.start_poses(backend.n))
            backend.drive(np.ones((backend.n, 2)))
            backend.step()
            raise KeyError("controller crashed")
        assert backend.closed
        assert self.motors_stopped(backend)
