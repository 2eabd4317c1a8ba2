"""The robot's body: a vertical cylinder with a front and a back bumper, two eye cameras and four
sprung whiskers, and the six touch sensors that read them.

The bumpers are read by ``touch`` sensors over an arc of the body; each whisker is a capsule on a
sprung hinge, read by a touch sensor around it. The body carries the chassis's mass; how it stands
on the floor and moves is its drive's (``sagabot.model.spec.drives``).
"""

from __future__ import annotations

import math

import mujoco

from sagabot.model.params import EYE_HEIGHT, ROBOT_HEIGHT, ROBOT_RADIUS, WorldParams
from sagabot.model.spec.numbers import rounded, similar, vector
from sagabot.model.spec.surfaces import (
    GROUP_CHASSIS,
    GROUP_PARTS,
    GROUP_TOUCH,
    WALL_BIT,
    WALL_FRICTION,
)

#: Touch sensors in the paper's order: front bumper, back bumper, front-right whisker,
#: back-right whisker, back-left whisker, front-left whisker.
TACTILE_NAMES = ("FB", "BB", "FRW", "BRW", "BLW", "FLW")
#: Whisker mounting angles from the forward midline (left is +).
WHISKER_ANGLES = {
    "FRW": -math.pi / 4,
    "BRW": -3 * math.pi / 4,
    "BLW": 3 * math.pi / 4,
    "FLW": math.pi / 4,
}
#: Height of the chassis's underside above the floor, arena units.
CHASSIS_CLEARANCE = 0.4
#: Whisker damping as a fraction of its stiffness, seconds.
WHISKER_DAMPING_TIME = 0.05
#: Whisker hinge's added inertia, kg m^2: keeps the light sprung whisker stable at 10 ms steps.
WHISKER_ARMATURE = 1e-7
#: Whisker hinge travel either way, radians.
WHISKER_RANGE = 1.2
_WHISKER_RADIUS = 0.08
_WHISKER_HEIGHT = 2.0
_WHISKER_MASS = 0.001
#: How far beyond the body surface a bumper's touch volume reaches.
_TOUCH_MARGIN = 0.5


def add_robot(spec: mujoco.MjSpec, config: WorldParams) -> mujoco.MjsBody:
    """Add the robot's body at the world's origin: the chassis, the nose, the bumpers' touch
    volumes and the eye cameras. Returns the body, for its drive and its whiskers."""
    s = config.scale
    robot = spec.worldbody.add_body(name="robot", pos=[0, 0, 0])
    zc = CHASSIS_CLEARANCE + ROBOT_HEIGHT / 2
    robot.explicitinertial = True
    robot.ipos = vector(0, 0, zc * s)
    robot.mass = rounded(config.body_mass)
    robot.inertia = vector(*_cylinder_inertia(config.body_mass, ROBOT_RADIUS * s, ROBOT_HEIGHT * s))
    chassis = robot.add_geom(
        name="chassis",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=vector(ROBOT_RADIUS * s, ROBOT_HEIGHT / 2 * s, 0),
        pos=vector(0, 0, zc * s),
        material="body",
        group=GROUP_CHASSIS,
        contype=WALL_BIT,
        conaffinity=0,
        mass=0,
        condim=3,
    )
    chassis.friction[0] = WALL_FRICTION
    # A nose so the heading shows in the top-down view; it never collides.
    robot.add_geom(
        name="nose",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=vector(0.6 * s, 0.25 * s, 0.05 * s),
        pos=vector((ROBOT_RADIUS - 0.7) * s, 0, (CHASSIS_CLEARANCE + ROBOT_HEIGHT + 0.05) * s),
        rgba=[1, 0.9, 0.2, 1],
        group=GROUP_PARTS,
        contype=0,
        conaffinity=0,
        mass=0,
    )
    for name, a0 in (("FB", 0.0), ("BB", math.pi)):
        # A box over the body's arc |angle - a0| < half_arc: the chord at R cos(half_arc) out to
        # a little beyond the surface, where contact points with the wall lie.
        reach = ROBOT_RADIUS * (1 - math.cos(config.bumper_half_arc)) + _TOUCH_MARGIN
        xc = (ROBOT_RADIUS + _TOUCH_MARGIN - reach / 2) * math.cos(a0)
        robot.add_site(
            name=f"{name.lower()}_touch",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=vector(reach / 2 * s, (ROBOT_RADIUS + _TOUCH_MARGIN) * s, ROBOT_HEIGHT / 2 * s),
            pos=vector(xc * s, 0, zc * s),
            group=GROUP_TOUCH,
        )
    # Eye cameras for the camera-rendered mode; their poses are set per robot at render time.
    for name in ("eye_left", "eye_right"):
        robot.add_camera(name=name, pos=vector(ROBOT_RADIUS * s, 0, EYE_HEIGHT * s))
    return robot


def add_whiskers(robot: mujoco.MjsBody, config: WorldParams) -> None:
    """Add the four whiskers to the robot's body, each on its sprung hinge with its touch
    volume."""
    s = config.scale
    for name, phi in WHISKER_ANGLES.items():
        root_xy = (ROBOT_RADIUS * math.cos(phi) * s, ROBOT_RADIUS * math.sin(phi) * s)
        whisker = robot.add_body(name=name.lower(), pos=vector(*root_xy, _WHISKER_HEIGHT * s))
        whisker.alt.type = mujoco.mjtOrientation.mjORIENTATION_EULER
        whisker.alt.euler = vector(0, 0, phi)
        hinge = whisker.add_joint(
            name=name.lower(),
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            range=vector(-WHISKER_RANGE, WHISKER_RANGE),
            armature=similar(WHISKER_ARMATURE, config, 2),
        )
        hinge.stiffness[0] = similar(config.whisker_stiffness, config, 2)
        hinge.damping[0] = similar(config.whisker_stiffness * WHISKER_DAMPING_TIME, config, 2)
        tip = vector(0, 0, 0, config.whisker_length * s, 0, 0)
        whisker.add_geom(
            name=name.lower(),
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=tip,
            size=[rounded(_WHISKER_RADIUS * s), 0, 0],
            material="part",
            group=GROUP_PARTS,
            contype=WALL_BIT,
            conaffinity=0,
            condim=1,
            priority=1,
            mass=_WHISKER_MASS,
        )
        touch = whisker.add_site(
            name=f"{name.lower()}_touch",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=tip,
            group=GROUP_TOUCH,
        )
        touch.size[0] = rounded(3 * _WHISKER_RADIUS * s)


def add_touch_sensors(spec: mujoco.MjSpec) -> None:
    """Add the six touch sensors, in the paper's order (``TACTILE_NAMES``)."""
    for name in TACTILE_NAMES:
        spec.add_sensor(
            name=name,
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{name.lower()}_touch",
        )


def _cylinder_inertia(mass: float, radius: float, height: float) -> tuple[float, float, float]:
    side = mass * (3 * radius**2 + height**2) / 12
    return side, side, mass * radius**2 / 2
