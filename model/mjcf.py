"""The MJCF of one robot in its arena, generated from a ``WorldParams``.

The robot: a vertical cylinder on two drive wheels (hinges under velocity actuators) with a
frictionless castor fore and aft, a front and a back bumper read by ``touch`` sensors over an arc
of the body, and four sprung whiskers. The arena: a white floor, a black wall of flat panels whose
inner faces are tangent to the circle of radius 20, and a white ceiling on the wall's top. The
wall panels are built ``wall_height_max`` tall; a wall height h puts their tops, and the ceiling,
at h by moving them down through the floor (``arena_geom_z``): in a batch these geom positions are
per-simulation model fields, so each robot has its own wall height.

Geom groups: 0 the floor and wall, 3 the ceiling (what the eyes see); 1 the chassis, 2 the
wheels, castors and whiskers (the robot, which the eyes never see and the top-down view shows).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from sagabot.model.params import (
    ARENA_RADIUS,
    EYE_HEIGHT,
    ROBOT_HEIGHT,
    ROBOT_RADIUS,
    WALL_HEIGHT,
    WorldParams,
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
GROUP_ARENA = 0
GROUP_CHASSIS = 1
GROUP_PARTS = 2
GROUP_CEILING = 3
#: Geom groups the photoreceptors see.
EYE_GROUPS = (GROUP_ARENA, GROUP_CEILING)

# Contact filtering: wheels and castors touch only the floor, chassis and whiskers only the wall.
_FLOOR_BIT = 1
_WALL_BIT = 2
CHASSIS_CLEARANCE = 0.4
_WALL_THICKNESS = 1.0
_CASTOR_RADIUS = 0.4
_WHEEL_HALF_WIDTH = 0.15
_WHISKER_RADIUS = 0.08
_WHISKER_HEIGHT = 2.0
_WHEEL_MASS = 0.01
_CEILING_HALF_THICKNESS = 0.25
#: How far beyond the body surface a bumper's touch volume reaches.
_TOUCH_MARGIN = 0.5
#: Floor margin around the wall in the top-down camera's view.
_VIEW_MARGIN = 0.5
_WHISKER_MASS = 0.001
# Physical constants below are for the reference scale (1 unit = 1 cm). At another scale the
# model is built as its geometric similar: with lengths x k and time unchanged, gravity and
# forces scale by k and torques, inertias and torsional springs by k^2, so a robot moves the same
# in arena units at any scale (``_similar``).
REFERENCE_SCALE = 0.01
GRAVITY = 9.81
#: Velocity servo gain of each wheel, newton metres per (radian per second), and its torque
#: limit. The limit keeps the drive force (0.37 N a wheel) below what friction holds (about
#: 0.55 N), so a robot pushing against the wall grips instead of slip-stick chattering, and a
#: full reverse-to-forward command cannot tip it over.
WHEEL_KV = 0.003
WHEEL_TORQUE_MAX = 0.003
#: Reflected inertia of each geared wheel motor, kg m^2: the servo's time constant is
#: WHEEL_ARMATURE / WHEEL_KV = 10 ms, and kv * dt / armature = 1 keeps the explicit (Euler)
#: servo stable at the 10 ms physics step. (An implicit integrator with a clamped servo force
#: lets the wheels over-speed; an unclamped one flips the robot on hard reversals.)
WHEEL_ARMATURE = 3e-5
#: Wheels' torsional and rolling friction, metres.
WHEEL_SPIN_FRICTION = (0.005, 0.0001)
#: Whisker damping as a fraction of its stiffness, seconds.
WHISKER_DAMPING_TIME = 0.05
#: Whisker hinge's added inertia, kg m^2: keeps the light sprung whisker stable at 10 ms steps.
WHISKER_ARMATURE = 1e-7
#: Whisker hinge travel either way, radians.
WHISKER_RANGE = 1.2
#: MuJoCo's default contact softness width, metres.
CONTACT_WIDTH = 0.001
#: Sliding friction between the body or whiskers and the wall: low, so the robot slides along it.
WALL_FRICTION = 0.2


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def arena_geom_z(wall_height: np.ndarray | float, config: WorldParams) -> tuple[object, object]:
    """z of the wall panels' centres and of the ceiling's centre, metres, for wall heights in
    arena units (any shape; the results have that shape)."""
    h = np.asarray(wall_height, dtype=np.float64)
    wall = (h - config.wall_height_max / 2) * config.scale
    ceiling = (h + _CEILING_HALF_THICKNESS) * config.scale
    return wall, ceiling


def arena_geom_ids(model: mujoco.MjModel) -> tuple[np.ndarray, int]:
    """Ids of the wall panels and of the ceiling."""
    walls = np.array([model.geom(f"wall{k}").id for k in range(_count_walls(model))])
    return walls, model.geom("ceiling").id


def _count_walls(model: mujoco.MjModel) -> int:
    count = 0
    while mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"wall{count}") >= 0:
        count += 1
    return count


def set_wall_height(model: mujoco.MjModel, wall_height: float, config: WorldParams) -> None:
    """Move one MjModel's wall and ceiling to ``wall_height`` (for rendering one robot)."""
    walls, ceiling = arena_geom_ids(model)
    wall_z, ceiling_z = arena_geom_z(wall_height, config)
    model.geom_pos[walls, 2] = wall_z
    model.geom_pos[ceiling, 2] = ceiling_z


def _similar(value: float, config: WorldParams, power: int) -> str:
    """A reference-scale constant of dimension length^power at the config's scale."""
    return f"{value * (config.scale / REFERENCE_SCALE) ** power:.9g}"


def build_mjcf(config: WorldParams | None = None) -> str:
    """The MJCF text of one robot in its arena (metres; wall at its default height 15)."""
    c = WorldParams() if config is None else config
    if not isinstance(c, WorldParams):
        raise TypeError(f"config must be a WorldParams, got {type(c).__name__}")
    s = c.scale
    root = ET.Element("mujoco", model="sagabot")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(
        root,
        "option",
        timestep=f"{c.physics_dt:.9g}",
        integrator=c.integrator,
        solver=c.solver,
        iterations=str(c.solver_iterations),
        tolerance=f"{c.solver_tolerance:.9g}",
        cone=c.cone,
        gravity=f"0 0 -{_similar(GRAVITY, c, 1)}",
    )
    if c.disabled:
        option = root.find("option")
        ET.SubElement(option, "flag", **dict.fromkeys(c.disabled, "disable"))
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", solimp=f"0.9 0.95 {_similar(CONTACT_WIDTH, c, 1)} 0.5 2")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(
        visual,
        "headlight",
        ambient=".45 .45 .45",
        diffuse=".55 .55 .55",
        specular="0 0 0",
    )
    ET.SubElement(visual, "quality", shadowsize="0")
    ET.SubElement(visual, "global", offwidth="640", offheight="640")
    ET.SubElement(visual, "map", znear="0.001")

    asset = ET.SubElement(root, "asset")
    # Arena surfaces are pure black or pure white whatever the light: white ones glow fully.
    for name, rgba, emission in (("white", "1 1 1 1", "1"), ("black", "0 0 0 1", "0")):
        ET.SubElement(
            asset,
            "material",
            name=name,
            rgba=rgba,
            emission=emission,
            specular="0",
            shininess="0",
            reflectance="0",
        )
    ET.SubElement(asset, "material", name="body", rgba=".85 .25 .15 1", specular="0")
    ET.SubElement(asset, "material", name="part", rgba=".2 .3 .8 1", specular="0")

    world = ET.SubElement(root, "worldbody")
    floor_half = (ARENA_RADIUS + _WALL_THICKNESS + 1) * s
    ET.SubElement(
        world,
        "geom",
        name="floor",
        type="plane",
        size=_fmt(floor_half, floor_half, 0.01 * s),
        material="white",
        group=str(GROUP_ARENA),
        contype="0",
        conaffinity=str(_FLOOR_BIT),
    )
    view = 2 * (ARENA_RADIUS + _WALL_THICKNESS + _VIEW_MARGIN) * s
    ET.SubElement(
        world,
        "camera",
        name="top",
        pos=_fmt(0, 0, 3 * c.wall_height_max * s),
        projection="orthographic",
        fovy=f"{view:.9g}",
    )

    arena = ET.SubElement(world, "body", name="arena")
    # The body's bounding volumes live in its inertial frame: pin that frame to the body's own,
    # so that moving every arena geom by dz moves the bounding volumes by dz along z too.
    ET.SubElement(arena, "inertial", pos="0 0 0", mass="1", diaginertia="1 1 1")
    wall_z, ceiling_z = arena_geom_z(WALL_HEIGHT, c)
    n = c.wall_segments
    hmax = c.wall_height_max
    half_len = (ARENA_RADIUS + _WALL_THICKNESS) * math.tan(math.pi / n)
    for k in range(n):
        phi = 2 * math.pi * k / n
        rc = ARENA_RADIUS + _WALL_THICKNESS / 2
        ET.SubElement(
            arena,
            "geom",
            name=f"wall{k}",
            type="box",
            size=_fmt(_WALL_THICKNESS / 2 * s, half_len * s, hmax / 2 * s),
            pos=_fmt(rc * math.cos(phi) * s, rc * math.sin(phi) * s, float(wall_z)),
            euler=_fmt(0, 0, phi),
            material="black",
            group=str(GROUP_ARENA),
            contype="0",
            conaffinity=str(_WALL_BIT),
            friction=f"{WALL_FRICTION}",
        )
    ET.SubElement(
        arena,
        "geom",
        name="ceiling",
        type="cylinder",
        size=_fmt((ARENA_RADIUS + _WALL_THICKNESS) * s, _CEILING_HALF_THICKNESS * s),
        pos=_fmt(0, 0, float(ceiling_z)),
        material="white",
        group=str(GROUP_CEILING),
        contype="0",
        conaffinity="0",
    )

    robot = ET.SubElement(world, "body", name="robot", pos="0 0 0")
    ET.SubElement(robot, "freejoint", name="root")
    zc = CHASSIS_CLEARANCE + ROBOT_HEIGHT / 2
    ET.SubElement(
        robot,
        "inertial",
        pos=_fmt(0, 0, zc * s),
        mass=f"{c.body_mass:.9g}",
        diaginertia=_fmt(*_cylinder_inertia(c.body_mass, ROBOT_RADIUS * s, ROBOT_HEIGHT * s)),
    )
    ET.SubElement(
        robot,
        "geom",
        name="chassis",
        type="cylinder",
        size=_fmt(ROBOT_RADIUS * s, ROBOT_HEIGHT / 2 * s),
        pos=_fmt(0, 0, zc * s),
        material="body",
        group=str(GROUP_CHASSIS),
        contype=str(_WALL_BIT),
        conaffinity="0",
        mass="0",
        condim="3",
        friction=f"{WALL_FRICTION}",
    )
    # A nose so the heading shows in the top-down view; it never collides.
    ET.SubElement(
        robot,
        "geom",
        name="nose",
        type="box",
        size=_fmt(0.6 * s, 0.25 * s, 0.05 * s),
        pos=_fmt((ROBOT_RADIUS - 0.7) * s, 0, (CHASSIS_CLEARANCE + ROBOT_HEIGHT + 0.05) * s),
        rgba="1 .9 .2 1",
        group=str(GROUP_PARTS),
        contype="0",
        conaffinity="0",
        mass="0",
    )
    for name, x in (("castor_front", 1.4), ("castor_back", -1.4)):
        ET.SubElement(
            robot,
            "geom",
            name=name,
            type="sphere",
            size=f"{_CASTOR_RADIUS * s:.9g}",
            pos=_fmt(x * s, 0, _CASTOR_RADIUS * s),
            material="part",
            group=str(GROUP_PARTS),
            contype=str(_FLOOR_BIT),
            conaffinity="0",
            condim="1",
            priority="1",
            mass="0",
        )
    for name, a0 in (("FB", 0.0), ("BB", math.pi)):
        # A box over the body's arc |angle - a0| < half_arc: the chord at R cos(half_arc) out to
        # a little beyond the surface, where contact points with the wall lie.
        reach = ROBOT_RADIUS * (1 - math.cos(c.bumper_half_arc)) + _TOUCH_MARGIN
        xc = (ROBOT_RADIUS + _TOUCH_MARGIN - reach / 2) * math.cos(a0)
        ET.SubElement(
            robot,
            "site",
            name=f"{name.lower()}_touch",
            type="box",
            size=_fmt(reach / 2 * s, (ROBOT_RADIUS + _TOUCH_MARGIN) * s, ROBOT_HEIGHT / 2 * s),
            pos=_fmt(xc * s, 0, zc * s),
            group="4",
        )
    # Eye cameras for the camera-rendered mode; their poses are set per robot at render time.
    for name in ("eye_left", "eye_right"):
        ET.SubElement(robot, "camera", name=name, pos=_fmt(ROBOT_RADIUS * s, 0, EYE_HEIGHT * s))

    spin = " ".join(_similar(f, c, 1) for f in WHEEL_SPIN_FRICTION)
    # A sphere wheel's one contact resists turning on the spot as the cylinder's two contacts,
    # half a width either side of the tread's centre, do: with torsional friction mu * w.
    scrub = f"{c.wheel_friction * _WHEEL_HALF_WIDTH * s:.9g}"
    for side, y in (("left", c.wheel_base / 2), ("right", -c.wheel_base / 2)):
        wheel = ET.SubElement(
            robot, "body", name=f"wheel_{side}", pos=_fmt(0, y * s, c.wheel_radius * s)
        )
        ET.SubElement(
            wheel,
            "joint",
            name=f"wheel_{side}",
            type="hinge",
            axis="0 1 0",
            armature=_similar(WHEEL_ARMATURE, c, 2),
            damping="0",
        )
        ET.SubElement(
            wheel,
            "geom",
            name=f"wheel_{side}",
            type=c.wheel_shape,
            size=_fmt(c.wheel_radius * s, _WHEEL_HALF_WIDTH * s)
            if c.wheel_shape == "cylinder"
            else _fmt(c.wheel_radius * s),
            zaxis="0 1 0",
            material="part",
            group=str(GROUP_PARTS),
            contype=str(_FLOOR_BIT),
            conaffinity="0",
            condim="3" if c.wheel_shape == "cylinder" else "4",
            friction=f"{c.wheel_friction:.9g} {spin}"
            if c.wheel_shape == "cylinder"
            else f"{c.wheel_friction:.9g} {scrub} {spin.split()[1]}",
            mass=f"{_WHEEL_MASS}",
        )

    for name, phi in WHISKER_ANGLES.items():
        root_xy = (ROBOT_RADIUS * math.cos(phi) * s, ROBOT_RADIUS * math.sin(phi) * s)
        whisker = ET.SubElement(
            robot,
            "body",
            name=name.lower(),
            pos=_fmt(*root_xy, _WHISKER_HEIGHT * s),
            euler=_fmt(0, 0, phi),
        )
        ET.SubElement(
            whisker,
            "joint",
            name=name.lower(),
            type="hinge",
            axis="0 0 1",
            stiffness=_similar(c.whisker_stiffness, c, 2),
            damping=_similar(c.whisker_stiffness * WHISKER_DAMPING_TIME, c, 2),
            range=_fmt(-WHISKER_RANGE, WHISKER_RANGE),
            armature=_similar(WHISKER_ARMATURE, c, 2),
        )
        tip = _fmt(0, 0, 0, c.whisker_length * s, 0, 0)
        ET.SubElement(
            whisker,
            "geom",
            name=name.lower(),
            type="capsule",
            fromto=tip,
            size=f"{_WHISKER_RADIUS * s:.9g}",
            material="part",
            group=str(GROUP_PARTS),
            contype=str(_WALL_BIT),
            conaffinity="0",
            condim="1",
            priority="1",
            mass=f"{_WHISKER_MASS}",
        )
        ET.SubElement(
            whisker,
            "site",
            name=f"{name.lower()}_touch",
            type="capsule",
            fromto=tip,
            size=f"{3 * _WHISKER_RADIUS * s:.9g}",
            group="4",
        )

    actuators = ET.SubElement(root, "actuator")
    for side in ("left", "right"):
        ET.SubElement(
            actuators,
            "velocity",
            name=side,
            joint=f"wheel_{side}",
            kv=_similar(WHEEL_KV, c, 2),
            forcerange=f"-{_similar(WHEEL_TORQUE_MAX, c, 2)} {_similar(WHEEL_TORQUE_MAX, c, 2)}",
            ctrlrange=_fmt(-c.wheel_speed_max, c.wheel_speed_max),
        )
    sensors = ET.SubElement(root, "sensor")
    for name in TACTILE_NAMES:
        ET.SubElement(sensors, "touch", name=name, site=f"{name.lower()}_touch")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _cylinder_inertia(mass: float, radius: float, height: float) -> tuple[float, float, float]:
    side = mass * (3 * radius**2 + height**2) / 12
    return side, side, mass * radius**2 / 2
