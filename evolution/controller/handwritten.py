"""A hand-written Braitenberg-style controller: it turns away from darkness and drives on when
the view ahead is bright, which takes it off the wall and toward the middle of the arena.

Near the wall the wall fills the view ahead (dark); the far side of the arena, across the centre,
shows more floor and ceiling (bright). So: turn toward the brighter eye (crossed excitation),
drive forward in proportion to how bright it is ahead, and back off a touched bumper.
"""

from __future__ import annotations

import math

import numpy as np

from sagabot.hal.api import Sensors
from sagabot.hal.gantry.kinematics import wrap_angle

#: Eye settings the controller was written for: eyes 30 degrees either side of the midline,
#: 72 degrees acceptance angle (wide enough to see floor and ceiling across the arena).
MOUNT = math.pi / 6
ACCEPT = 2 * math.pi / 5
#: Photoreceptor level below which the view counts as dark (wall ahead).
DARK = 0.3
TURN_GAIN = 4.0
SPEED_GAIN = 2.0
#: Slowest (reversing) forward command when the view ahead is darker than DARK.
REVERSE_MAX = 0.2
#: Forward command away from a touched bumper.
BACK_OFF = 0.5
#: Pose oracle: turn gain (per radian of heading error), the heading error within which it
#: drives, the distance over which it slows down, and the distance at which it stops.
ORACLE_TURN_GAIN = 2.0
ORACLE_AIM = 0.5
ORACLE_SLOWDOWN = 2.0
ORACLE_STOP = 0.3


def braitenberg(sensors: Sensors) -> np.ndarray:
    """(N, 2) wheel commands in [-1, 1] from N robots' sensors (eyes at MOUNT, ACCEPT)."""
    left, right = sensors.photo[:, 0], sensors.photo[:, 1]
    brightness = (left + right) / 2
    forward = np.clip(SPEED_GAIN * (brightness - DARK), -REVERSE_MAX, 1.0)
    turn = np.clip(TURN_GAIN * (left - right), -1.0, 1.0)
    # Both eyes dark: spin on the spot until the view ahead clears.
    turn = np.where(np.maximum(left, right) < DARK, 1.0, turn)
    bumped_front = sensors.tactile[:, 0] > 0
    bumped_back = sensors.tactile[:, 1] > 0
    forward = np.where(bumped_front, -BACK_OFF, np.where(bumped_back, BACK_OFF, forward))
    motors = np.column_stack([forward - turn / 2, forward + turn / 2])
    return np.clip(motors, -1.0, 1.0)


def pose_oracle(poses: np.ndarray) -> np.ndarray:
    """(N, 2) wheel commands that steer each robot straight to the centre from its known pose.

    Not a visual controller: it cheats with the exact pose, to show the best score a trial
    allows (turn toward the centre on the spot, drive there at top speed, stop), given the
    drive's speed, the noise, and starts near the wall.
    """
    x, y, heading = poses[:, 0], poses[:, 1], poses[:, 2]
    distance = np.hypot(x, y)
    error = wrap_angle(np.arctan2(-y, -x) - heading)
    turn = np.clip(ORACLE_TURN_GAIN * error, -1.0, 1.0)
    forward = np.where(
        np.abs(error) < ORACLE_AIM, np.clip(distance / ORACLE_SLOWDOWN, 0.0, 1.0), 0.0
    )
    scale = np.maximum(1.0, np.abs(forward) + np.abs(turn) / 2)
    motors = np.column_stack([forward - turn / 2, forward + turn / 2]) / scale[:, None]
    return np.where(distance[:, None] < ORACLE_STOP, 0.0, motors)
