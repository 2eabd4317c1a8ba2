"""The gantry's motion, without I/O: the machine targets of one control timestep along the
wheeled robot's arc, and the incremental jog lines that reach them, refused before anything is
sent when one would leave the travel or the arena. No I/O, so that both can be fuzzed
(tests/test_gantry_limits.py)."""

from __future__ import annotations

import numpy as np

from sagabot.hal.api import HalError
from sagabot.hal.gantry import protocol
from sagabot.hal.gantry.config import GantryConfig
from sagabot.hal.gantry.kinematics import step_pose, yaw_rate
from sagabot.model.params import WorldParams


def plan_step(
    pose: np.ndarray,
    heading: float,
    motors: np.ndarray,
    *,
    config: GantryConfig,
    world: WorldParams,
) -> tuple[np.ndarray, float, np.ndarray]:
    """The machine targets of one control timestep: no I/O, so that it can be fuzzed.

    Args:
      pose: (3,) the commanded pose now: x, y, heading (wrapped).
      heading: the same heading unwrapped (radians turned since the start), which the pan
        axis follows.
      motors: (2,) wheel commands in [-1, 1].

    Returns:
      the pose after the timestep (3,), its unwrapped heading, and the (jogs_per_step, 3)
      machine targets along the arc, rounded to the 0.001 mm (degree) that jog lines carry.
    """
    m = config.motion
    times = np.arange(1, m.jogs_per_step + 1) / m.jogs_per_step * m.control_dt
    motors = np.repeat(np.asarray(motors, dtype=np.float64)[None], m.jogs_per_step, axis=0)
    poses = step_pose(np.repeat(pose[None], m.jogs_per_step, axis=0), motors, times, world)
    headings = heading + yaw_rate(motors, world) * times
    machine = config.mapping.to_machine(poses[:, :2], headings)
    return poses[-1], float(headings[-1]), np.round(machine, 3)


def jog_lines(
    start: np.ndarray, targets: np.ndarray, seconds: float, config: GantryConfig
) -> list[tuple[bytes, np.ndarray]]:
    """Incremental jog lines from machine target ``start`` through ``targets`` (K, 3), each
    taking ``seconds``, with the target each ends at; refuses (HalError, nothing sent) if any
    target leaves the travel or the arena. Moves that round to nothing are left out."""
    outside = config.travel.outside(targets) | config.arena_outside(targets)
    outside |= ~np.isfinite(targets).all(axis=-1)
    if outside.any():
        bad = targets[int(np.argmax(outside))]
        raise HalError(
            f"refusing to send a jog to machine X {bad[0]:.3f}, Y {bad[1]:.3f}, A {bad[2]:.3f}: "
            f"it lies outside the travel (x {list(config.travel.x)}, y {list(config.travel.y)}, "
            f"a {list(config.travel.a)}) or puts the robot outside the arena"
        )
    lines = []
    previous = np.round(start, 3)
    for point in targets:
        delta = np.round(point - previous, 3)
        if np.any(delta != 0):
            distance = float(np.sqrt((delta**2).sum()))
            feed = distance / seconds * 60.0
            line = protocol.jog_line(*delta, feed=feed, pan_axis=config.mapping.pan_axis)
            lines.append((line, previous + delta))
        previous = point
    return lines
