"""The arena, and the world's settings: the physics options, the defaults, the visual settings
and the materials.

A white floor, a black wall of flat panels whose inner faces are tangent to the circle of radius
20, and a white ceiling on the wall's top, seen from above by the orthographic camera "top". The
wall panels are built ``wall_height_max`` tall; a wall height h puts their tops, and the ceiling,
at h by moving them down through the floor (``arena_geom_z``): in a batch these geom positions
are per-simulation model fields, so each robot has its own wall height.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from sagabot.model.params import ARENA_RADIUS, WALL_HEIGHT, WorldParams
from sagabot.model.spec.numbers import rounded, similar, vector
from sagabot.model.spec.surfaces import (
    CONTACT_WIDTH,
    FLOOR_BIT,
    GROUP_ARENA,
    GROUP_CEILING,
    WALL_BIT,
    WALL_FRICTION,
)

#: Gravity at the reference scale, metres per second squared.
GRAVITY = 9.81
_WALL_THICKNESS = 1.0
_CEILING_HALF_THICKNESS = 0.25
#: Floor margin around the wall in the top-down camera's view.
_VIEW_MARGIN = 0.5
#: Offscreen framebuffer size, pixels.
_OFFSCREEN = 640


def build(spec: mujoco.MjSpec, config: WorldParams) -> None:
    """Add the world's settings, the materials and the arena to an empty ``spec``.

    The defaults come first: a geom takes them when it is added."""
    _add_settings(spec, config)
    _add_materials(spec)
    _add_arena(spec, config)


def _add_settings(spec: mujoco.MjSpec, c: WorldParams) -> None:
    spec.modelname = "sagabot"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    option = spec.option
    option.timestep = rounded(c.physics_dt)
    option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{c.physics_integrator.upper()}")
    option.solver = getattr(mujoco.mjtSolver, f"mjSOL_{c.solver.upper()}")
    option.iterations = c.solver_iterations
    option.tolerance = rounded(c.solver_tolerance)
    option.cone = getattr(mujoco.mjtCone, f"mjCONE_{c.cone.upper()}")
    option.gravity = [0, 0, -similar(GRAVITY, c, 1)]
    for flag in c.disabled:
        option.disableflags |= int(getattr(mujoco.mjtDisableBit, f"mjDSBL_{flag.upper()}"))
    spec.default.geom.solimp = [0.9, 0.95, similar(CONTACT_WIDTH, c, 1), 0.5, 2]
    visual = spec.visual
    visual.headlight.ambient = [0.45] * 3
    visual.headlight.diffuse = [0.55] * 3
    visual.headlight.specular = [0, 0, 0]
    visual.quality.shadowsize = 0
    visual.global_.offwidth = _OFFSCREEN
    visual.global_.offheight = _OFFSCREEN
    visual.map.znear = 0.001


def _add_materials(spec: mujoco.MjSpec) -> None:
    # Arena surfaces are pure black or pure white whatever the light: white ones glow fully.
    for name, rgba, emission in (("white", [1, 1, 1, 1], 1), ("black", [0, 0, 0, 1], 0)):
        spec.add_material(
            name=name, rgba=rgba, emission=emission, specular=0, shininess=0, reflectance=0
        )
    spec.add_material(name="body", rgba=[0.85, 0.25, 0.15, 1], specular=0)
    spec.add_material(name="part", rgba=[0.2, 0.3, 0.8, 1], specular=0)


def _add_arena(spec: mujoco.MjSpec, c: WorldParams) -> None:
    s = c.scale
    world = spec.worldbody
    floor_half = (ARENA_RADIUS + _WALL_THICKNESS + 1) * s
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=vector(floor_half, floor_half, 0.01 * s),
        material="white",
        group=GROUP_ARENA,
        contype=0,
        conaffinity=FLOOR_BIT,
    )
    view = 2 * (ARENA_RADIUS + _WALL_THICKNESS + _VIEW_MARGIN) * s
    world.add_camera(
        name="top",
        pos=vector(0, 0, 3 * c.wall_height_max * s),
        proj=mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC,
        fovy=rounded(view),
    )

    arena = world.add_body(name="arena")
    # The body's bounding volumes live in its inertial frame: pin that frame to the body's own,
    # so that moving every arena geom by dz moves the bounding volumes by dz along z too.
    arena.explicitinertial = True
    arena.ipos = [0, 0, 0]
    arena.mass = 1
    arena.inertia = [1, 1, 1]
    wall_z, ceiling_z = arena_geom_z(WALL_HEIGHT, c)
    n = c.wall_segments
    half_len = (ARENA_RADIUS + _WALL_THICKNESS) * math.tan(math.pi / n)
    rc = ARENA_RADIUS + _WALL_THICKNESS / 2
    for k in range(n):
        phi = 2 * math.pi * k / n
        wall = arena.add_geom(
            name=f"wall{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=vector(_WALL_THICKNESS / 2 * s, half_len * s, c.wall_height_max / 2 * s),
            pos=vector(rc * math.cos(phi) * s, rc * math.sin(phi) * s, float(wall_z)),
            material="black",
            group=GROUP_ARENA,
            contype=0,
            conaffinity=WALL_BIT,
        )
        wall.alt.type = mujoco.mjtOrientation.mjORIENTATION_EULER
        wall.alt.euler = vector(0, 0, phi)
        wall.friction[0] = WALL_FRICTION
    arena.add_geom(
        name="ceiling",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=vector((ARENA_RADIUS + _WALL_THICKNESS) * s, _CEILING_HALF_THICKNESS * s, 0),
        pos=vector(0, 0, float(ceiling_z)),
        material="white",
        group=GROUP_CEILING,
        contype=0,
        conaffinity=0,
    )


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
