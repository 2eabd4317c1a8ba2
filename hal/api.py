"""The sensor/motor API every backend speaks, batch-shaped: N robots (N = 1 for hardware).

A controller's loop, the same in simulation and on the gantry:

    with make_backend(...) as robots:
        robots.set_eyes(mount, accept)
        robots.reset(poses)
        for t in range(100):
            sensors = robots.read()
            robots.drive(controller(sensors))
            robots.step()
            poses = robots.pose()

Units: arena units (robot radius 2, arena radius 20, the centre at the origin) and radians.
``drive`` sets the wheel commands, held until the next ``drive``; ``step`` advances one control
timestep (a simulation runs its physics; hardware waits for the wall-clock tick). ``pose`` is
known exactly in simulation and measured on hardware (``pose_source``). ``close`` always stops
the motors and may be called any number of times; a closed backend refuses everything else.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Literal

import numpy as np

from sagabot.hal.checks import checked_array
from sagabot.model.mjcf import TACTILE_NAMES
from sagabot.model.params import ACCEPT_RANGE, MOUNT_RANGE

#: Sensor order of ``Sensors.tactile``: the paper's FB, BB, FRW, BRW, BLW, FLW.
TACTILE_ORDER = TACTILE_NAMES
#: Order of ``Sensors.photo`` and of the motor columns.
SIDES = ("left", "right")

__all__ = [
    "ACCEPT_RANGE",
    "MOUNT_RANGE",
    "SIDES",
    "TACTILE_ORDER",
    "Backend",
    "BackendClosed",
    "HalError",
    "HalFault",
    "HalTimeout",
    "Sensors",
]


class HalError(RuntimeError):
    """A backend could not do what it was asked; the motors have been stopped."""


class HalTimeout(HalError):
    """A device did not answer in time."""


class HalFault(HalError):
    """A device reported an error or an alarm, or its link broke."""


class BackendClosed(HalError):
    """The backend was closed; make a new one."""


@dataclasses.dataclass(frozen=True)
class Sensors:
    """One reading of every robot's sensors.

    Attributes:
      tactile: (N, 6) uint8, 1 where a bumper or whisker touches, in ``TACTILE_ORDER``.
      photo: (N, 2) float64 left and right photoreceptor values, each one of the 17 levels k/16.
    """

    tactile: np.ndarray
    photo: np.ndarray


class Backend(abc.ABC):
    """N robots behind one sensor/motor API. Subclasses check nothing twice: the public methods
    here validate their arguments and call the ``_``-prefixed ones."""

    #: Seconds per control timestep.
    control_dt: float
    #: "exact" where the backend knows the pose (simulation), "measured" where it observes it.
    pose_source: Literal["exact", "measured"]

    def __init__(self, n: int) -> None:
        if isinstance(n, bool) or not (isinstance(n, int | np.integer) and n >= 1):
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self._closed = False

    # Public API: checks, then the backend's own work.
    def reset(
        self,
        poses: np.ndarray,
        *,
        wall_heights: np.ndarray | float | None = None,
        seeds: np.ndarray | int | None = None,
    ) -> None:
        """Put the robots at rest at ``poses`` (N, 3): x, y, heading.

        Args:
          poses: (N, 3) start poses; each centre within 18 of the arena centre.
          wall_heights: (N,) or one height for all, where the backend can set it (simulation).
          seeds: noise seeds where there is noise: one int for the batch, or (N,) one per robot
            (then a robot with seed s draws the same noise in any batch).
        """
        self._check_open()
        self._reset(poses, wall_heights, seeds)

    def set_eyes(self, mount: np.ndarray, accept: np.ndarray) -> None:
        """Set each robot's photoreceptor mounting angle and acceptance angle, (N,) radians.

        ``mount`` in ``MOUNT_RANGE`` (left eye at +mount, right at -mount from the midline),
        ``accept`` in ``ACCEPT_RANGE``.
        """
        self._check_open()
        mount = checked_array("mount", mount, (self.n,), low=MOUNT_RANGE[0], high=MOUNT_RANGE[1])
        accept = checked_array(
            "accept", accept, (self.n,), low=ACCEPT_RANGE[0], high=ACCEPT_RANGE[1]
        )
        self._set_eyes(mount, accept)

    def read(self) -> Sensors:
        """Every robot's sensors now."""
        self._check_open()
        return self._read()

    def drive(self, motors: np.ndarray) -> None:
        """Set the wheel commands, (N, 2) left and right in [-1, 1], held until changed."""
        self._check_open()
        self._drive(checked_array("motors", motors, (self.n, 2), low=-1.0, high=1.0))

    def step(self) -> None:
        """Advance one control timestep under the current wheel commands."""
        self._check_open()
        self._step()

    def pose(self) -> np.ndarray:
        """(N, 3) x, y, heading now: exact or measured, as ``pose_source`` says."""
        self._check_open()
        return self._pose()

    def part(self, start: int, stop: int) -> Backend | None:
        """Robots ``start``..``stop - 1`` as a backend of their own, or None where the robots
        cannot be run apart (hardware: one robot).

        A part reads, drives, steps and poses its own robots, as the whole would; resetting
        and the eyes stay with the whole. Parts of one backend may be used from two threads at
        once: one part stepping while others are read, driven and posed (the trial loop's
        groups, ``sagabot.evolution.trial.run_trial``).
        """
        self._check_open()
        return None

    def close(self) -> None:
        """Stop the motors and release the backend. Safe to call again; if stopping fails, the
        error propagates and the backend stays open, so that a retry tries to stop again."""
        if self._closed:
            return
        self._close()
        self._closed = True

    @property
    def closed(self) -> bool:
        """Whether close() has stopped the motors and released the backend."""
        return self._closed

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise BackendClosed(f"{type(self).__name__} is closed")

    # What a backend implements.
    @abc.abstractmethod
    def _reset(self, poses: object, wall_heights: object, seeds: object) -> None: ...

    @abc.abstractmethod
    def _set_eyes(self, mount: np.ndarray, accept: np.ndarray) -> None: ...

    @abc.abstractmethod
    def _read(self) -> Sensors: ...

    @abc.abstractmethod
    def _drive(self, motors: np.ndarray) -> None: ...

    @abc.abstractmethod
    def _step(self) -> None: ...

    @abc.abstractmethod
    def _pose(self) -> np.ndarray: ...

    @abc.abstractmethod
    def _close(self) -> None: ...
