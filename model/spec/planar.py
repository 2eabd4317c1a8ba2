"""The planar drive: the wheeled robot's body on slide x, slide y and hinge z joints, with no
floor, no castors and no gravity, driven through its wheels' contact points.

Each wheel's command drives its contact point along the rolling direction: a velocity servo
through a site at the contact point, geared by 1 / wheel radius so that its control is the
wheel's angular speed, as the wheels' is, with the wheels' gain and torque limit. A second servo
at each contact point, held at 0 across the rolling direction, stands for the tyre's grip. The
wheel motors' reflected inertia, which the wheeled robot carries along its rolling direction, is
armature on the joints; a little damping on them stands for what the rolling wheels lose to the
floor.

The motors' inertia moves with the body: where the wheeled robot's wheels slip as its body hits
the wall, the planar body brings that inertia into the wall, and at its 20 ms steps sinks in up
to 0.2 units at top speed (the wheels: under 0.01) before it comes to rest against it.

Those last constants (the ``PLANAR_*`` below) are fitted to the wheeled robot's 1 ms reference,
open loop away from the wall at 10 substeps (``tests/planar_fit.py``'s coordinate descent), and
kept because the closed-loop fidelity bench finds them closer than every other set tried
(docs/results/benchmarks.md); the rest are the wheels'. Walls,
touch, eyes and noise are the body's and the world's, unchanged.
"""

from __future__ import annotations

import mujoco

from sagabot.model.params import WorldParams
from sagabot.model.spec.numbers import rounded, similar, vector
from sagabot.model.spec.wheels import WHEEL_ARMATURE, WHEEL_KV, WHEEL_TORQUE_MAX

#: The planar robot's root joints, in qpos order: x and y of the body's origin, metres, and its
#: heading, radians.
ROOT_JOINTS = ("root_x", "root_y", "root_yaw")
#: Armature of the slides and of the hinge as multiples of what the two wheel motors reflect
#: (2 WHEEL_ARMATURE / r^2 along the rolling direction, times (wheel_base / 2)^2 about z).
PLANAR_LINEAR_INERTIA = 1.0625
PLANAR_YAW_INERTIA = 1.1
#: Damping of the slides, newton seconds per metre, and of the hinge, newton metre seconds per
#: radian, at the reference scale: the wheels' rolling and turning losses.
PLANAR_LINEAR_DAMPING = 0.075
PLANAR_YAW_DAMPING = 0.0002625
#: The grip servo's gain as a multiple of the drive servo's.
PLANAR_GRIP = 4.5
#: The wheels' rolling radius as a share of their radius: a wheel sinks a little into the soft
#: floor contact and rolls on a slightly smaller circle.
PLANAR_ROLLING_RADIUS = 0.9955
#: How far above and below the chassis the bumpers' touch volumes reach, arena units. With no
#: floor to sink into, the chassis stands exactly at its clearance and meets the wall at its
#: rims, on the volumes' top and bottom faces, where a contact falls in or out by rounding.
PLANAR_TOUCH_RIM = 0.5
#: The distance between the wheels' lines of drive as a share of ``wheel_base``: the wheeled
#: robot turns some 3.7% slower than its wheel speeds and ``wheel_base`` say, where its rolling
#: radius alone would make 0.8%.
PLANAR_TRACK = 1.02875


def build(spec: mujoco.MjSpec, robot: mujoco.MjsBody, config: WorldParams) -> None:
    """Root the robot on planar joints, turn gravity off, reach the bumpers over the chassis's
    rims, and drive its wheels' contact points with the actuators "left" and "right" (then the
    grips, "left_grip" and "right_grip")."""
    s = config.scale
    r = config.wheel_radius * s
    spec.option.gravity = [0.0, 0.0, 0.0]
    for bumper in ("fb_touch", "bb_touch"):
        site = spec.site(bumper)
        site.size = [site.size[0], site.size[1], rounded(site.size[2] + PLANAR_TOUCH_RIM * s)]
    motor = 2 * similar(WHEEL_ARMATURE, config, 2) / r**2
    track = config.wheel_base * PLANAR_TRACK
    yaw_arm = motor * (track * s / 2) ** 2
    slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
    linear = (motor * PLANAR_LINEAR_INERTIA, similar(PLANAR_LINEAR_DAMPING, config, 0))
    yaw = (yaw_arm * PLANAR_YAW_INERTIA, similar(PLANAR_YAW_DAMPING, config, 2))
    for name, kind, axis, (armature, damping) in zip(
        ROOT_JOINTS,
        (slide, slide, hinge),
        ([1, 0, 0], [0, 1, 0], [0, 0, 1]),
        (linear, linear, yaw),
        strict=True,
    ):
        robot.add_joint(
            name=name, type=kind, axis=axis, armature=rounded(armature), damping=[damping]
        )
    for side, y in (("left", track / 2), ("right", -track / 2)):
        robot.add_site(name=f"contact_{side}", pos=vector(0, y * s, 0), size=[0.005, 0.005, 0.005])
    kv = similar(WHEEL_KV, config, 2)
    torque = similar(WHEEL_TORQUE_MAX, config, 2)
    gear = rounded(1 / (r * PLANAR_ROLLING_RADIUS))
    for side in ("left", "right"):
        servo = spec.add_actuator(
            name=side,
            target=f"contact_{side}",
            trntype=mujoco.mjtTrn.mjTRN_SITE,
            gear=[gear, 0, 0, 0, 0, 0],
            forcerange=[-torque, torque],
            ctrlrange=vector(-config.wheel_speed_max, config.wheel_speed_max),
        )
        servo.set_to_velocity(kv=kv)
    for side in ("left", "right"):
        grip = spec.add_actuator(
            name=f"{side}_grip",
            target=f"contact_{side}",
            trntype=mujoco.mjtTrn.mjTRN_SITE,
            gear=[0, gear, 0, 0, 0, 0],
        )
        grip.set_to_velocity(kv=rounded(kv * PLANAR_GRIP))
