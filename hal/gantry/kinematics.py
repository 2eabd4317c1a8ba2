"""The wheeled robot's kinematics without physics, for hardware that has no wheels: the gantry
follows the pose these give, and touch comes from that pose and the arena's geometry.

Differential drive: wheel commands (left, right) in [-1, 1] times the top speed give the wheels'
ground speeds; their mean is the forward speed and their difference over the wheel base the yaw
rate. A pose is integrated exactly along the arc. The arena keeps the robot in as its wall would:
a pose whose centre would leave the disc of radius 18 is put back on its rim.
"""

from __future__ import annotations

import numpy as np

from sagabot.model.mjcf import WHISKER_ANGLES
from sagabot.model.params import ARENA_RADIUS, MAX_CENTRE_DISTANCE, ROBOT_RADIUS, WorldParams

# The order of Sensors.tactile: FB, BB, then the whiskers.
_WHISKERS = ("FRW", "BRW", "BLW", "FLW")
#: A bumper counts as pressed when the body is within this of the wall, arena units.
CONTACT_SLACK = 0.02


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles (radians, any shape) wrapped into (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(angle)))


def yaw_rate(motors: np.ndarray, config: WorldParams) -> np.ndarray:
    """(N,) turning rates, radians per second (counter-clockwise), of (N, 2) wheel commands."""
    speeds = np.clip(motors, -1.0, 1.0) * config.top_speed
    return (speeds[:, 1] - speeds[:, 0]) / config.wheel_base


def step_pose(poses: np.ndarray, motors: np.ndarray, dt: float, config: WorldParams) -> np.ndarray:
    """(N, 3) poses after ``dt`` seconds under (N, 2) wheel commands, kept inside the arena."""
    forward = np.clip(motors, -1.0, 1.0).mean(axis=1) * config.top_speed
    turn = yaw_rate(motors, config)
    x, y, heading = poses[:, 0], poses[:, 1], poses[:, 2]
    dtheta = turn * dt
    # Exact arc: the chord is forward * dt * sinc(dtheta / 2) along the mean heading.
    chord = forward * dt * np.sinc(dtheta / (2 * np.pi))
    mid = heading + dtheta / 2
    moved = np.column_stack(
        [
            x + chord * np.cos(mid),
            y + chord * np.sin(mid),
            wrap_angle(heading + dtheta),
        ]
    )
    return keep_inside(moved)


def keep_inside(poses: np.ndarray, max_distance: float = MAX_CENTRE_DISTANCE) -> np.ndarray:
    """Poses whose centres lie outside the disc of ``max_distance`` put back on its rim."""
    r = np.hypot(poses[:, 0], poses[:, 1])
    scale = np.where(r > max_distance, max_distance / np.maximum(r, 1e-12), 1.0)
    return np.column_stack([poses[:, 0] * scale, poses[:, 1] * scale, poses[:, 2]])


def touch(poses: np.ndarray, config: WorldParams) -> np.ndarray:
    """(N, 6) uint8 bumpers and whiskers from (N, 3) poses: a whisker is on when its tip lies
    beyond the wall; a bumper when the body touches the wall within the bumper's arc."""
    x, y, heading = poses[:, 0], poses[:, 1], poses[:, 2]
    r = np.hypot(x, y)
    out = np.zeros((len(poses), 6), dtype=np.uint8)
    # The body meets the wall on the ray from the centre through the robot.
    touching = r >= MAX_CENTRE_DISTANCE - CONTACT_SLACK
    contact = wrap_angle(np.arctan2(y, x) - heading)
    out[:, 0] = touching & (np.abs(contact) <= config.bumper_half_arc)
    out[:, 1] = touching & (np.pi - np.abs(contact) <= config.bumper_half_arc)
    reach = ROBOT_RADIUS + config.whisker_length
    for k, name in enumerate(_WHISKERS, start=2):
        angle = heading + WHISKER_ANGLES[name]
        tip = np.hypot(x + reach * np.cos(angle), y + reach * np.sin(angle))
        out[:, k] = tip > ARENA_RADIUS
    return out
