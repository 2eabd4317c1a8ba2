"""The robot's drives, by name: the swappable part of the model that joins the robot to the
world and moves it.

A drive is called as ``drive(spec, robot, config)`` on the robot's body (``body.add_robot``)
before the whiskers are added, and adds:

- the robot's root joint or joints, which join it to the world (the wheels' free joint is
  "root");
- whatever parts it needs, as geoms of ``robot`` or bodies under it;
- the two actuators "left" and "right", first and in that order, whose controls are each
  wheel's angular speed in radians per second within +-``config.wheel_speed_max`` (any it adds
  after them are held at 0).
"""

from __future__ import annotations

from typing import Protocol

import mujoco

from sagabot.model.params import DRIVES, WorldParams
from sagabot.model.spec import planar, wheels


class Drive(Protocol):
    """Adds a drive's joints, parts and actuators to the robot's body (module docstring)."""

    def __call__(self, spec: mujoco.MjSpec, robot: mujoco.MjsBody, config: WorldParams) -> None: ...


#: Each of ``model.params.DRIVES`` (``WorldParams.drive``) by name.
BUILDERS: dict[str, Drive] = {"wheels": wheels.build, "planar": planar.build}
assert tuple(BUILDERS) == DRIVES
