"""The emulated GRBL's planner and steppers (``Planner``), as 1.1h's planner.c and stepper.c
move: jogs (``$J=``, G90/G91/G53, G20/G21, F) and G0/G1 go into a planner of
``planner_blocks`` blocks with each axis's rate and acceleration projected on the block's
direction, the junction deviation ($11) at corners, and the last block always planned to end at
speed zero: a stream of short jogs that arrives late slows down and stops between them. Block
ends are whole steps ($100..). Motion along the blocks is followed exactly, in machine time.
"""

from __future__ import annotations

import collections
import dataclasses
import math

from sagabot.hal.emulator.settings import MachineSettings

#: Machine time too short to move in, seconds.
_TIME_EPSILON = 1e-9


@dataclasses.dataclass
class Block:
    """One planner block: a straight move to ``target`` (whole steps)."""

    target: tuple[float, ...]
    unit: tuple[float, ...]
    length: float
    rate: float
    """Nominal speed along the move, units/s: the feed, limited by every axis's max rate."""
    accel: float
    """Acceleration along the move, units/s^2, limited by every axis's."""
    max_entry: float
    """Fastest speed at which it may be entered (the junction with the block before), units/s."""
    done: float = 0.0


def _lround(value: float) -> int:
    """C's lround: halves away from zero, as GRBL rounds a target to steps."""
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


class Planner:
    """The planner's blocks and the motion along them: the machine position (sys_position, one
    value per axis, units), the queued blocks and the speed along the first (units/s).

    Args:
      settings: the machine's settings, read as they are when a block is planned ($x= changes
        them).
    """

    def __init__(self, settings: MachineSettings) -> None:
        self.settings = settings
        self.position = list(settings.start)
        self.blocks: collections.deque[Block] = collections.deque()
        self.speed = 0.0
        self._exit: float | None = None  # the first block's planned exit speed, cached
        self._planned_end = self.steps(self.position)  # where the last block ends

    @property
    def moving(self) -> bool:
        """Whether the machine is moving or has motion queued."""
        return bool(self.blocks) or self.speed > 0

    @property
    def free(self) -> int:
        """Blocks the planner has room for."""
        return self.settings.planner_blocks - len(self.blocks)

    def steps(self, position: list[float]) -> tuple[float, ...]:
        """A position rounded to whole steps of each axis."""
        spu = self.settings.steps_per_unit
        return tuple(_lround(p * s) / s for p, s in zip(position, spu, strict=True))

    def plan(self, target: tuple[float, ...], feed: float) -> bool:
        """Queue a block to ``target`` at ``feed`` units/min (inf: rapid), as plan_buffer_line
        does; whether one was queued (a move of no whole step is not)."""
        end = self.steps(list(target))
        delta = [e - p for e, p in zip(end, self._planned_end, strict=True)]
        length = math.sqrt(sum(d * d for d in delta))
        if length == 0:
            return False
        unit = tuple(d / length for d in delta)
        rate, accel = self._limited(unit, feed / 60.0)
        if not self.blocks:
            max_entry = 0.0  # from rest
        else:
            previous = self.blocks[-1]
            junction = self._junction_speed(previous.unit, unit)
            max_entry = min(junction, rate, previous.rate)
        self.blocks.append(Block(end, unit, length, rate, accel, max_entry))
        self._planned_end = end
        self._exit = None
        return True

    def _limited(self, unit: tuple[float, ...], rate: float) -> tuple[float, float]:
        """Rate and acceleration along ``unit`` within every axis's limits (units/s, /s^2)."""
        s = self.settings
        accel = math.inf
        for u, max_rate, max_accel in zip(unit, s.max_rate, s.acceleration, strict=True):
            if u != 0:
                rate = min(rate, max_rate / 60.0 / abs(u))
                accel = min(accel, max_accel / abs(u))
        return rate, accel

    def _junction_speed(self, before: tuple[float, ...], after: tuple[float, ...]) -> float:
        """GRBL's junction deviation: the fastest speed through the corner between two moves."""
        cos_theta = -sum(b * a for b, a in zip(before, after, strict=True))
        if cos_theta > 0.999999:
            return 0.0  # a reversal
        if cos_theta < -0.999999:
            return math.inf  # straight on
        direction = [a - b for a, b in zip(after, before, strict=True)]
        norm = math.sqrt(sum(d * d for d in direction))
        _, accel = self._limited(tuple(d / norm for d in direction), math.inf)
        sin_half = math.sqrt(0.5 * (1.0 - cos_theta))
        return math.sqrt(accel * self.settings.junction_deviation * sin_half / (1.0 - sin_half))

    def _exit_speed(self) -> float:
        """The fastest the current block may end so that everything queued can stop at its end
        (the backward pass of planner_recalculate)."""
        if self._exit is None:
            speed = 0.0
            for block in list(self.blocks)[:0:-1]:
                speed = min(
                    block.max_entry, math.sqrt(speed * speed + 2 * block.accel * block.length)
                )
            self._exit = speed
        return self._exit

    def move(self, dt: float, brake_after: float | None) -> float:
        """Move along the first queued block (there must be one) for up to ``dt`` seconds,
        exactly: accelerate to its rate, slow down so as to enter the next no faster than
        planned and to stop at the end of the queue; with ``brake_after`` (a feed hold or jog
        cancel in effect) run on so for that many seconds (the step segments already prepared),
        then brake to a stop. Returns the time used: less than ``dt`` when the block ended or
        the machine stopped."""
        block = self.blocks[0]
        remaining = block.length - block.done
        if brake_after is not None and brake_after <= _TIME_EPSILON:
            used, done = self._brake(block, remaining, dt)
        else:
            # The segments the stepper has already prepared run before a hold's deceleration.
            run = dt if brake_after is None else min(dt, brake_after)
            used, done = self._run_block(block, remaining, run)
        if done:
            self.blocks.popleft()
            self._exit = None
            self.position = list(block.target)
        return used

    def _run_block(self, block: Block, remaining: float, dt: float) -> tuple[float, bool]:
        """Follow the current block's profile for up to ``dt``: accelerate (at its acceleration)
        to its rate or as far as it can, cruise, and decelerate to its planned exit speed at its
        end. (time used, whether the block ended)."""
        a, exit_speed = block.accel, self._exit_speed()
        v = min(self.speed, block.rate, math.sqrt(exit_speed**2 + 2 * a * remaining))
        peak = min(block.rate, math.sqrt((2 * a * remaining + v * v + exit_speed**2) / 2))
        if peak < exit_speed:  # it cannot reach its exit speed: accelerate all the way
            peak = exit_speed = min(block.rate, math.sqrt(v * v + 2 * a * remaining))
        speeding = (peak * peak - v * v) / (2 * a)
        braking = (peak * peak - exit_speed**2) / (2 * a)
        cruise = max(remaining - speeding - braking, 0.0)
        phases = (
            ((peak - v) / a, v, a),
            (cruise / peak if peak > 0 else 0.0, peak, 0.0),
            ((peak - exit_speed) / a, peak, -a),
        )
        used = 0.0
        for duration, start, accel in phases:
            t = min(duration, dt - used)
            if t < duration:
                self._along(block, start * t + 0.5 * accel * t * t)
                self.speed = start + accel * t
                return dt, False
            self._along(block, start * t + 0.5 * accel * t * t)
            used += duration
        self.speed = exit_speed
        return used, True

    def _brake(self, block: Block, remaining: float, dt: float) -> tuple[float, bool]:
        """Decelerate at the block's acceleration for up to ``dt``, to a stop or to its end.
        (time used, whether the block ended)."""
        v, a = self.speed, block.accel
        stopping_distance = v * v / (2 * a)
        if stopping_distance <= remaining:
            duration, distance, speed = v / a, stopping_distance, 0.0
        else:
            speed = math.sqrt(v * v - 2 * a * remaining)
            duration, distance = (v - speed) / a, remaining
        if duration > dt:
            self._along(block, v * dt - 0.5 * a * dt * dt)
            self.speed = v - a * dt
            return dt, False
        self._along(block, distance)
        self.speed = speed
        return duration, speed > 0 or distance >= remaining

    def _along(self, block: Block, distance: float) -> None:
        block.done += distance
        for i, u in enumerate(block.unit):
            self.position[i] += u * distance

    def stop(self) -> None:
        """The steppers at rest: no speed (the blocks are kept)."""
        self.speed = 0.0

    def home(self) -> None:
        """The end of a homing cycle: every axis at 0 (the blocks are flushed by ``halt``)."""
        self.position = [0.0] * len(self.position)

    def halt(self) -> None:
        """Stop at once and forget the blocks: the position rounded to whole steps, as the
        steppers hold it, and the planner's own synced to it (plan_sync_position)."""
        self.blocks.clear()
        self._exit = None
        self.speed = 0.0
        self.position = list(self.steps(self.position))
        self._planned_end = tuple(self.position)
