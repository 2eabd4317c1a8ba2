"""The MuJoCo model of one robot in its arena, built from a ``WorldParams`` as an ``MjSpec``.

The robot: a vertical cylinder on two drive wheels (hinges under velocity actuators) with a
frictionless castor fore and aft, a front and a back bumper read by ``touch`` sensors over an arc
of the body, and four sprung whiskers. The arena: a white floor, a black wall of flat panels whose
inner faces are tangent to the circle of radius 20, and a white ceiling on the wall's top. The
wall panels are built ``wall_height_max`` tall; a wall height h puts their tops, and the ceiling,
at h by moving them down through the floor (``arena_geom_z``): in a batch these geom positions are
per-simulation model fields, so each robot has its own wall height.

Geom groups: 0 the floor and wall, 3 the ceiling (what the eyes see); 1 the chassis, 2 the
wheels, castors and whiskers (the robot, which the eyes never see and the top-down view shows).

The parts are built in ``sagabot.model.spec``: the arena and the world's settings
(``spec.arena``), the robot's body (``spec.body``) and its drive (``spec.drives``, by name; the
wheels of ``spec.wheels`` by default). Lengths are metres, ``config.scale`` metres per arena
unit; the physical constants are for 1 cm a unit and scaled as ``spec.numbers`` says.
"""

from __future__ import annotations

import mujoco

from sagabot.model.params import DRIVES, WorldParams
from sagabot.model.spec import arena, body, export
from sagabot.model.spec.arena import GRAVITY, arena_geom_ids, arena_geom_z, set_wall_height
from sagabot.model.spec.body import (
    CHASSIS_CLEARANCE,
    TACTILE_NAMES,
    WHISKER_ANGLES,
    WHISKER_ARMATURE,
    WHISKER_DAMPING_TIME,
    WHISKER_RANGE,
)
from sagabot.model.spec.drives import BUILDERS
from sagabot.model.spec.numbers import REFERENCE_SCALE
from sagabot.model.spec.surfaces import (
    CONTACT_WIDTH,
    EYE_GROUPS,
    GROUP_ARENA,
    GROUP_CEILING,
    GROUP_CHASSIS,
    GROUP_PARTS,
    WALL_FRICTION,
)
from sagabot.model.spec.wheels import (
    WHEEL_ARMATURE,
    WHEEL_KV,
    WHEEL_SPIN_FRICTION,
    WHEEL_TORQUE_MAX,
)

__all__ = [
    "CHASSIS_CLEARANCE",
    "CONTACT_WIDTH",
    "DRIVES",
    "EYE_GROUPS",
    "GRAVITY",
    "GROUP_ARENA",
    "GROUP_CEILING",
    "GROUP_CHASSIS",
    "GROUP_PARTS",
    "REFERENCE_SCALE",
    "TACTILE_NAMES",
    "WALL_FRICTION",
    "WHEEL_ARMATURE",
    "WHEEL_KV",
    "WHEEL_SPIN_FRICTION",
    "WHEEL_TORQUE_MAX",
    "WHISKER_ANGLES",
    "WHISKER_ARMATURE",
    "WHISKER_DAMPING_TIME",
    "WHISKER_RANGE",
    "arena_geom_ids",
    "arena_geom_z",
    "build_mjcf",
    "build_model",
    "build_spec",
    "set_wall_height",
]


def build_spec(config: WorldParams | None = None) -> mujoco.MjSpec:
    """The spec of one robot in its arena (metres; wall at its default height 15), on its
    drive (``config.drive``, one of ``DRIVES``)."""
    c = WorldParams() if config is None else config
    if not isinstance(c, WorldParams):
        raise TypeError(f"config must be a WorldParams, got {type(c).__name__}")
    spec = mujoco.MjSpec()
    arena.build(spec, c)
    robot = body.add_robot(spec, c)
    # The drive's parts come before the whiskers: bodies, joints and geoms are numbered in the
    # order they are added, and this is the order the model has always had.
    BUILDERS[c.drive](spec, robot, c)
    body.add_whiskers(robot, c)
    body.add_touch_sensors(spec)
    return spec


def build_model(config: WorldParams | None = None) -> mujoco.MjModel:
    """The compiled model of one robot in its arena (``build_spec``)."""
    return build_spec(config).compile()


def build_mjcf(config: WorldParams | None = None) -> str:
    """The MJCF text of one robot in its arena (``build_spec``): it compiles to the same model,
    field for field, as ``build_model``."""
    return export.to_xml(build_spec(config))
