"""The gantry's own soft limits (hal/gantry/motion.py, ``plan_step`` and ``jog_lines``): under
fuzzed controller outputs no command ever leaves the travel or the arena.

The fuzz chains the two pure functions exactly as ``GantryBackend._advance`` does, reads every
jog line back the way the device would, and accumulates the increments from the start target.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from sagabot.hal.api import HalError
from sagabot.hal.gantry.config import GantryConfig, MappingParams, MotionParams, TravelParams
from sagabot.hal.gantry.motion import jog_lines, plan_step
from sagabot.model.params import MAX_CENTRE_DISTANCE, WorldParams

#: The soft limits' tolerance on targets rounded to the 0.001 mm that jog lines carry.
SLACK_MM = 0.002


#: What the device parses: an incremental jog, axes it does not move left out, feed always given.
def _jog_pattern(pan_axis: str) -> re.Pattern[bytes]:
    pan = pan_axis.encode()
    return re.compile(
        rb"\$J=G91(?: X(-?\d+\.\d{3}))?(?: Y(-?\d+\.\d{3}))?(?: " + pan + rb"(-?\d+\.\d{3}))?"
        rb" F(\d+\.\d)\n"
    )


#: Short sequences from random states (thousands in all), and a few long ones.
SHORT_SEQUENCES = 1000
SHORT_STEPS = 10
LONG_SEQUENCES = 6
LONG_STEPS = 150
#: Start headings are unwrapped by up to this many turns either way, as after a long run.
START_TURNS = 15
WORLD = WorldParams()

#: A mapping unlike the default in every way, with the tightest travel its arena allows.
MIRRORED = GantryConfig(
    mapping=MappingParams(
        scale=3.0, origin=(120.0, 300.0), signs=(-1, -1), pan_sign=-1, pan_offset=90.0
    ),
    travel=TravelParams(x=(66.0, 174.0), y=(246.0, 400.0), a=(-10000.0, 10000.0)),
    motion=MotionParams(control_dt=0.05, jogs_per_step=3, queue_ahead=0.02),
)
#: The mirrored mapping with the pan on each other axis it may be on (Z: a 3-axis GRBL 1.1).
CONFIGS = {"default": GantryConfig(), "mirrored": MIRRORED} | {
    f"mirrored, pan on {axis}": dataclasses.replace(
        MIRRORED, mapping=dataclasses.replace(MIRRORED.mapping, pan_axis=axis)
    )
    for axis in ("B", "C", "Z")
}


def _motor_sequence(kind: str, steps: int, rng: np.random.Generator) -> np.ndarray:
    """(steps, 2) wheel commands of one kind of controller output."""
    if kind == "uniform":
        return rng.uniform(-1.0, 1.0, (steps, 2))
    if kind == "extreme":
        return rng.choice([-1.0, 1.0], (steps, 2))
    if kind == "flip":  # full commands whose sign flips every step
        return rng.choice([-1.0, 1.0], 2) * np.where(np.arange(steps) % 2, -1.0, 1.0)[:, None]
    if kind == "wall":  # straight ahead, or an arc that scrapes along the wall
        return np.tile([1.0, rng.choice([1.0, 0.9, 0.5])], (steps, 1)) * rng.choice([-1.0, 1.0])
    if kind == "spin":
        return np.tile([1.0, -1.0], (steps, 1)) * rng.choice([-1.0, 1.0])
    if kind == "beyond":  # a buggy controller: plan_step clips what the API would refuse
        return rng.uniform(-4.0, 4.0, (steps, 2))
    raise AssertionError(kind)


KINDS = ("uniform", "extreme", "flip", "wall", "spin", "beyond")


def _start(config: GantryConfig, rng: np.random.Generator) -> tuple[np.ndarray, float, np.ndarray]:
    """A random commanded pose (a third on the arena's rim, facing anywhere), its heading
    unwrapped by whole turns, and the machine target reset() would have sent for it."""
    r = MAX_CENTRE_DISTANCE if rng.uniform() < 1 / 3 else MAX_CENTRE_DISTANCE * rng.uniform() ** 0.5
    phi, heading = rng.uniform(-np.pi, np.pi, 2)
    pose = np.array([r * math.cos(phi), r * math.sin(phi), heading])
    unwrapped = heading + 2 * np.pi * rng.integers(-START_TURNS, START_TURNS + 1)
    return pose, unwrapped, np.round(config.mapping.to_machine(pose[:2], unwrapped), 3)


def _run_device(
    config: GantryConfig,
    pose: np.ndarray,
    heading: float,
    target: np.ndarray,
    motors: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Every position the device passes through (M, 3), and at the end of each step (S, 10) the
    commanded pose, the device's position, the backend's target and the steps taken, for one
    motor sequence."""
    seconds = config.motion.control_dt / config.motion.jogs_per_step
    x, y, a = (float(v) for v in target)
    positions, ends = [], []
    jog = _jog_pattern(config.mapping.pan_axis)
    for step, command in enumerate(motors, start=1):
        # As GantryBackend._advance chains them.
        pose, heading, targets = plan_step(pose, heading, command, config=config, world=WORLD)
        lines = jog_lines(target, targets, seconds, config)
        for line, end in lines:
            match = jog.fullmatch(line)
            assert match, line
            dx, dy, da = (float(v) if v else 0.0 for v in match.groups()[:3])
            feed = float(match.group(4))
            assert math.isfinite(feed) and feed > 0, line
            # The feed makes the jog last its share of the control timestep.
            assert abs(feed - math.hypot(dx, dy, da) / seconds * 60.0) <= 0.05 + 1e-9, line
            x, y, a = x + dx, y + dy, a + da
            np.testing.assert_allclose(end, (x, y, a), atol=1e-9)  # where the line ends
            positions.append((x, y, a))
        target = targets[-1]
        ends.append((*pose, x, y, a, *target, step))
    return np.array(positions).reshape(-1, 3), np.array(ends)


def _assert_within_limits(config: GantryConfig, positions: np.ndarray) -> None:
    for axis, (low, high) in enumerate((config.travel.x, config.travel.y, config.travel.a)):
        assert (positions[:, axis] >= low - SLACK_MM).all(), positions[:, axis].min()
        assert (positions[:, axis] <= high + SLACK_MM).all(), positions[:, axis].max()
    # The robot's centre, from the machine position (sign-free: the distance to the origin).
    m = config.mapping
    distance = np.hypot(positions[:, 0] - m.origin[0], positions[:, 1] - m.origin[1]) / m.scale
    assert distance.max() <= MAX_CENTRE_DISTANCE + SLACK_MM / m.scale, distance.max()


def _assert_follows_the_pose(config: GantryConfig, ends: np.ndarray) -> None:
    """The device ends each step where the backend believes it is (no drift between them), and
    the head where the commanded pose says, to the rounding of a jog line."""
    np.testing.assert_allclose(ends[:, 3:6], ends[:, 6:9], rtol=0, atol=1e-6)
    pose, device = ends[:, :3], ends[:, 3:6]
    assert (np.hypot(pose[:, 0], pose[:, 1]) <= MAX_CENTRE_DISTANCE + 1e-9).all()
    m = config.mapping
    xy = np.column_stack(
        [
            m.origin[0] + m.signs[0] * m.scale * pose[:, 0],
            m.origin[1] + m.signs[1] * m.scale * pose[:, 1],
        ]
    )
    np.testing.assert_allclose(device[:, :2], xy, rtol=0, atol=0.0005 + 1e-9)
    pan = np.radians((device[:, 2] - m.pan_offset) / m.pan_sign)
    # A follows the unwrapped heading to the rounding of one jog line, however long the run:
    # the rounding of one step is not carried into the next.
    drift = np.abs(np.angle(np.exp(1j * (pan - pose[:, 2]))))
    assert (drift <= np.radians(0.0005) + 1e-9).all(), drift.max()


@pytest.mark.parametrize("name", list(CONFIGS))
def test_no_fuzzed_motor_sequence_takes_the_head_outside_the_arena(name):
    config = CONFIGS[name]
    rng = np.random.default_rng(list(CONFIGS).index(name))
    runs = [(KINDS[k % len(KINDS)], SHORT_STEPS) for k in range(SHORT_SEQUENCES)]
    runs += [(KINDS[k % len(KINDS)], LONG_STEPS) for k in range(LONG_SEQUENCES)]
    positions, ends = [], []
    for kind, steps in runs:
        pose, heading, target = _start(config, rng)
        moved, ended = _run_device(config, pose, heading, target, _motor_sequence(kind, steps, rng))
        positions.append(moved)
        ends.append(ended)
    positions = np.concatenate(positions)
    ends = np.concatenate(ends)
    _assert_within_limits(config, positions)
    _assert_follows_the_pose(config, ends)
    # The fuzz did press on the arena's rim (for MIRRORED, the travel's edge in X and Y).
    m = config.mapping
    distance = np.hypot(positions[:, 0] - m.origin[0], positions[:, 1] - m.origin[1]) / m.scale
    assert distance.max() >= MAX_CENTRE_DISTANCE - 1e-3
    assert len(positions) >= SHORT_SEQUENCES * SHORT_STEPS


def test_the_rim_of_a_travel_tight_arena_is_reached_and_held():
    config = MIRRORED
    # Straight at the wall along -x, which is machine +X at the travel's high end.
    pose = np.array([0.0, 0.0, np.pi])
    target = np.round(config.mapping.to_machine(pose[:2], pose[2]), 3)
    positions, ends = _run_device(config, pose, pose[2], target, np.ones((60, 2)))
    assert positions[:, 0].max() == pytest.approx(config.travel.x[1], abs=SLACK_MM)
    _assert_within_limits(config, positions)
    np.testing.assert_allclose(ends[-1, :3], [-MAX_CENTRE_DISTANCE, 0.0, np.pi], atol=1e-9)


# --- jog_lines refuses what it must not send --------------------------------------------------


START = np.array([200.0, 200.0, 0.0])
REACH = MAX_CENTRE_DISTANCE * GantryConfig().mapping.scale  # 90 mm: the default arena's rim


@pytest.mark.parametrize(
    "targets",
    [
        [[200.0, 200.0, 36000.5]],  # the pan beyond its travel, the robot at the centre
        [[200.0, 200.0, -36001.0]],
        [[400.5, 200.0, 0.0]],  # beyond the travel (and the arena)
        [[200.0, -0.01, 0.0]],
        [[200.0 + REACH + 0.01, 200.0, 0.0]],  # inside the travel, the robot beyond the arena
        [[200.0 + REACH * 0.8, 200.0 + REACH * 0.8, 0.0]],
        # One bad target among good ones: nothing at all.
        [
            [201.0, 200.0, 0.0],
            [202.0, 200.0, 0.0],
            [200.0, 200.0 - REACH - 0.01, 5.0],
            [203.0, 200.0, 0.0],
        ],
        [[200.0, 200.0, 0.0], [np.inf, 200.0, 0.0]],
    ],
)
def test_jog_lines_refuses_a_target_outside_the_travel_or_the_arena(targets):
    targets = np.array(targets)
    before = targets.copy()
    lines = "not called"
    with pytest.raises(HalError, match=r"refusing to send a jog to machine X"):
        lines = jog_lines(START, targets, 0.025, GantryConfig())
    assert lines == "not called"
    np.testing.assert_array_equal(targets, before)


def test_the_refusal_names_the_first_bad_target():
    targets = np.array([[201.0, 200.0, 0.0], [200.0, 295.5, 12.25], [200.0, 96.0, 0.0]])
    with pytest.raises(HalError, match=r"X 200\.000, Y 295\.500, A 12\.250"):
        jog_lines(START, targets, 0.025, GantryConfig())


def test_targets_on_the_rim_within_the_slack_are_sent():
    config = GantryConfig()
    edge = 200.0 + REACH + 0.9 * SLACK_MM
    lines = jog_lines(START, np.array([[edge, 200.0, 0.0]]), 1.0, config)
    assert len(lines) == 1 and _jog_pattern("A").fullmatch(lines[0][0]).group(1) == b"90.002"
    with pytest.raises(HalError):
        jog_lines(START, np.array([[edge + 0.9 * SLACK_MM, 200.0, 0.0]]), 1.0, config)


def test_moves_that_round_to_nothing_send_nothing():
    config = GantryConfig()
    assert jog_lines(START, np.array([START, START + 0.0004]), 0.025, config) == []
    lines = jog_lines(
        START, np.array([START, [200.5, 199.75, -3.0], [200.5, 199.75, -3.0]]), 0.025, config
    )
    assert [line for line, _ in lines] == [b"$J=G91 X0.500 Y-0.250 A-3.000 F7323.9\n"]
    np.testing.assert_allclose(lines[0][1], [200.5, 199.75, -3.0])
