"""The wheeled drive: the robot rolls on the floor on two drive wheels, hinges under velocity
servos, with a frictionless castor fore and aft.

The robot's root is a free joint: the floor carries it and the wheels' friction moves it.
"""

from __future__ import annotations

import mujoco

from sagabot.model.params import WorldParams
from sagabot.model.spec.numbers import rounded, similar, vector
from sagabot.model.spec.surfaces import FLOOR_BIT, GROUP_PARTS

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
_CASTOR_RADIUS = 0.4
_WHEEL_HALF_WIDTH = 0.15
_WHEEL_MASS = 0.01


def build(spec: mujoco.MjSpec, robot: mujoco.MjsBody, config: WorldParams) -> None:
    """Root the robot with a free joint, stand it on its castors and wheels, and drive the
    wheels with the actuators "left" and "right"."""
    s = config.scale
    robot.add_freejoint(name="root")
    for name, x in (("castor_front", 1.4), ("castor_back", -1.4)):
        robot.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[rounded(_CASTOR_RADIUS * s), 0, 0],
            pos=vector(x * s, 0, _CASTOR_RADIUS * s),
            material="part",
            group=GROUP_PARTS,
            contype=FLOOR_BIT,
            conaffinity=0,
            condim=1,
            priority=1,
            mass=0,
        )
    cylinder = config.wheel_shape == "cylinder"
    spin = [similar(f, config, 1) for f in WHEEL_SPIN_FRICTION]
    # A sphere wheel's one contact resists turning on the spot as the cylinder's two contacts,
    # half a width either side of the tread's centre, do: with torsional friction mu * w.
    scrub = rounded(config.wheel_friction * _WHEEL_HALF_WIDTH * s)
    for side, y in (("left", config.wheel_base / 2), ("right", -config.wheel_base / 2)):
        wheel = robot.add_body(name=f"wheel_{side}", pos=vector(0, y * s, config.wheel_radius * s))
        wheel.add_joint(
            name=f"wheel_{side}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 1, 0],
            armature=similar(WHEEL_ARMATURE, config, 2),
        )
        tread = wheel.add_geom(
            name=f"wheel_{side}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER if cylinder else mujoco.mjtGeom.mjGEOM_SPHERE,
            size=vector(config.wheel_radius * s, _WHEEL_HALF_WIDTH * s if cylinder else 0, 0),
            material="part",
            group=GROUP_PARTS,
            contype=FLOOR_BIT,
            conaffinity=0,
            condim=3 if cylinder else 4,
            friction=[rounded(config.wheel_friction), *spin]
            if cylinder
            else [rounded(config.wheel_friction), scrub, spin[1]],
            mass=_WHEEL_MASS,
        )
        tread.alt.type = mujoco.mjtOrientation.mjORIENTATION_ZAXIS
        tread.alt.zaxis = [0, 1, 0]
    torque = similar(WHEEL_TORQUE_MAX, config, 2)
    for side in ("left", "right"):
        servo = spec.add_actuator(
            name=side,
            target=f"wheel_{side}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            forcerange=[-torque, torque],
            ctrlrange=vector(-config.wheel_speed_max, config.wheel_speed_max),
        )
        servo.set_to_velocity(kv=similar(WHEEL_KV, config, 2))
