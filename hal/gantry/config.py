"""The gantry's configuration: its serial link, how arena units map to machine coordinates, our
own soft limits, and the motion settings. Read from a TOML file (``configs/gantry.toml``); every
key is checked, with errors naming the key and what was expected.

The mapping: machine X = origin_x + sign_x * scale * x, Y = origin_y + sign_y * scale * y (mm),
and the pan axis (``mapping.pan_axis``: A by default; B, C, or Z on a 3-axis GRBL 1.1 whose Z
drives the pan as a rotary axis) = pan_offset + pan_sign * heading (degrees, heading unwrapped so
that it turns continuously). Everything else calls the pan "A" for short: ``travel.a``, the
third machine coordinate of a target.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from sagabot.files.config import ConfigError, from_table, hook, load_file, save_file, to_table
from sagabot.hal.gantry.protocol import BAUD, MACHINE_AXES, PAN_AXES, RX_BUFFER_GRBL
from sagabot.model.params import MAX_CENTRE_DISTANCE, WALL_HEIGHT, WALL_HEIGHT_RANGE

#: What to do when the device is in Alarm state at connect (after power-up with homing on).
STARTUP_ACTIONS = ("refuse", "unlock", "home")
#: The longest motion.watchdog, seconds: the jog cancel goes out within this of the end of the
#: last step's sends.
WATCHDOG_MAX = 0.15
#: A deceleration from the robot's top speed longer than this, seconds, is warned of at connect
#: ($120..): the head would go on well past the cancel.
STOPPING_MARGIN = 0.05
#: Tolerance of the soft-limit checks on targets rounded to the 0.001 mm GRBL is sent.
LIMIT_SLACK_MM = 0.002
#: The smallest receive buffer we accept, bytes (GRBL's is 128).
MIN_RX_BUFFER = 64
#: Lines in flight at most, by default.
LINES_IN_FLIGHT = 2
#: Seconds to wait for the answer to a line, and for the banner at connect (the defaults).
ANSWER_TIMEOUT = 1.0
BANNER_TIMEOUT = 3.0
#: Where errors in a configuration that comes from no file say it came from.
SOURCE = "gantry config"


class GantryConfigError(ConfigError):
    """A gantry configuration value is missing or wrong; the message names the key."""


@dataclasses.dataclass(frozen=True)
class SerialParams:
    """The serial link to the GRBL controller, and what to do with an Alarm at connect."""

    baud: int = BAUD
    """The serial line's speed, bits per second (GRBL and grblHAL: 115200, 8-N-1)."""
    rx_buffer: int = RX_BUFFER_GRBL
    """The device's receive buffer, bytes (128 on GRBL, 1024 on grblHAL)."""
    lines_in_flight: int = LINES_IN_FLIGHT
    """Lines sent and not yet answered, at most (within the RX buffer's bytes too). A line
    waits unanswered in the device's RX buffer while its planner is full, and each such line
    runs after a jog cancel (GRBL 1.1, gnea/grbl#95): fewer lines in flight, a shorter stop."""
    answer_timeout: float = ANSWER_TIMEOUT
    """Seconds to wait for the ok or error:N of a line, or for a status report."""
    banner_timeout: float = BANNER_TIMEOUT
    """Seconds to wait for the banner after the soft reset at connect."""
    on_alarm_at_start: str = "refuse"
    """If the device is in Alarm at connect: "refuse" (raise, the operator decides), "unlock"
    ($X) or "home" ($H). Alarms after connect are never cleared by us."""


@dataclasses.dataclass(frozen=True)
class MappingParams:
    """Where the arena lies in machine coordinates, and which axis turns the camera."""

    scale: float = 5.0
    """Millimetres of machine travel per arena unit."""
    origin: tuple[float, float] = (200.0, 200.0)
    """Machine X, Y (mm) of the arena's centre."""
    signs: tuple[int, int] = (1, 1)
    """Machine X and Y direction (+1 or -1) of the arena's +x and +y."""
    pan_axis: str = "A"
    """The machine axis that turns the camera: "A" (the default), "B" or "C" on a grblHAL with
    rotary axes, or "Z" on a 3-axis GRBL 1.1 whose Z drives the pan, in degrees."""
    pan_sign: int = 1
    """Direction of the pan axis (+1 or -1) for a counter-clockwise turn of the heading."""
    pan_offset: float = 0.0
    """The pan axis's position (degrees) at heading 0."""

    @property
    def pan_index(self) -> int:
        """Where the pan axis is among the positions of a status report (X, Y, Z, A, B, C)."""
        return MACHINE_AXES.index(self.pan_axis)

    def to_machine(self, xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """(..., 3) machine X, Y (mm) and A (degrees) of arena positions (..., 2) and unwrapped
        headings (...)."""
        xy = np.asarray(xy, dtype=np.float64)
        return np.stack(
            [
                self.origin[0] + self.signs[0] * self.scale * xy[..., 0],
                self.origin[1] + self.signs[1] * self.scale * xy[..., 1],
                self.pan_offset + self.pan_sign * np.degrees(heading),
            ],
            axis=-1,
        )

    def to_arena(self, machine: np.ndarray) -> np.ndarray:
        """(..., 3) arena x, y and unwrapped heading (radians) of machine X, Y, A (..., 3)."""
        machine = np.asarray(machine, dtype=np.float64)
        return np.stack(
            [
                (machine[..., 0] - self.origin[0]) / (self.signs[0] * self.scale),
                (machine[..., 1] - self.origin[1]) / (self.signs[1] * self.scale),
                np.radians((machine[..., 2] - self.pan_offset) / self.pan_sign),
            ],
            axis=-1,
        )


@dataclasses.dataclass(frozen=True)
class TravelParams:
    """Our own soft limits, machine coordinates: no target outside them is ever sent."""

    x: tuple[float, float] = (0.0, 400.0)
    """Low and high machine X, mm."""
    y: tuple[float, float] = (0.0, 400.0)
    """Low and high machine Y, mm."""
    a: tuple[float, float] = (-36000.0, 36000.0)
    """Low and high of the pan axis, degrees (100 turns each way by default)."""

    def outside(self, machine: np.ndarray) -> np.ndarray:
        """(...) whether (..., 3) machine targets lie outside the travel."""
        machine = np.asarray(machine, dtype=np.float64)
        out = np.zeros(machine.shape[:-1], dtype=bool)
        for i, (low, high) in enumerate((self.x, self.y, self.a)):
            value = machine[..., i]
            out |= (value < low - LIMIT_SLACK_MM) | (value > high + LIMIT_SLACK_MM)
        return out


@dataclasses.dataclass(frozen=True)
class MotionParams:
    """How a control timestep becomes jogs, the watchdog, and the moves of a reset."""

    control_dt: float = 0.1
    """Seconds per control timestep, paced by the wall clock (the simulator's)."""
    jogs_per_step: int = 4
    """Incremental jogs one control timestep is cut into (each control_dt / jogs_per_step)."""
    watchdog: float = WATCHDOG_MAX
    """Seconds without a new step's jogs after the last ones were sent, after which the jog is
    cancelled (at most WATCHDOG_MAX). The head then stops as the firmware stops it: GRBL 1.1h
    runs the step segments it has prepared (up to 50 ms of motion) and decelerates. Measured on
    GRBL 1.1h itself (grbl-sim, at a third to two thirds of real time, its head still working
    through its queue): at rest 0.27 to 0.47 s (median 0.34) after the last line, 1.7 to 2.6 mm
    past where the cancel found it (tests/stop_timing.py); a machine that keeps up has usually
    run out of jogs by then."""
    queue_ahead: float = 0.03
    """Seconds of the last timestep's motion still queued in the machine when step() returns:
    the next timestep's jogs arrive before it runs out, so that the planner does not plan a
    stop between timesteps. It must cover the read between steps (a camera frame) and the
    machine's deceleration; the measured pose lags the commanded one by about this much."""
    move_feed: float = 3000.0
    """Feed of the moves reset() makes to a start pose, mm/min."""
    pan_feed: float = 20000.0
    """Feed of a reset move that only turns the pan axis, degrees/min."""


@dataclasses.dataclass(frozen=True)
class GantryConfig:
    serial: SerialParams = SerialParams()
    mapping: MappingParams = MappingParams()
    travel: TravelParams = TravelParams()
    motion: MotionParams = MotionParams()
    wall_height: float = dataclasses.field(default=WALL_HEIGHT, metadata=hook(table="arena"))
    """The physical arena's wall height, arena units (the gantry cannot change it): the file's
    ``[arena] wall_height``."""

    def __post_init__(self) -> None:
        _check(self)

    def arena_outside(self, machine: np.ndarray) -> np.ndarray:
        """(...) whether (..., 3) machine targets put the robot's centre outside the arena."""
        xy = self.mapping.to_arena(machine)[..., :2]
        slack = LIMIT_SLACK_MM / self.mapping.scale
        return np.hypot(xy[..., 0], xy[..., 1]) > MAX_CENTRE_DISTANCE + slack

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> GantryConfig:
        """Read a gantry configuration file; missing keys take the defaults."""
        return load_file(cls, path, error=GantryConfigError, what="gantry config")

    @classmethod
    def from_dict(cls, data: dict, *, source: str = SOURCE) -> GantryConfig:
        """Check and build a configuration from parsed TOML tables (errors name ``source``)."""
        return from_table(cls, data, source=source, error=GantryConfigError)

    def to_dict(self) -> dict:
        """Plain nested data of the file's tables, every key written out."""
        return to_table(self)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the configuration file atomically, every key written out."""
        return save_file(self, path)


def _check(c: GantryConfig) -> None:
    """GantryConfigError naming every value out of range (the first one's key as ``where``)."""
    s, m, t, mo = c.serial, c.mapping, c.travel, c.motion
    problems: list[tuple[str, str]] = []  # (key, what is wrong)
    if s.baud <= 0:
        problems.append(("serial.baud", f"must be > 0, got {s.baud}"))
    if s.rx_buffer < MIN_RX_BUFFER:
        problems.append(
            ("serial.rx_buffer", f"must be >= {MIN_RX_BUFFER} bytes, got {s.rx_buffer}")
        )
    if s.lines_in_flight < 1:
        problems.append(("serial.lines_in_flight", f"must be >= 1, got {s.lines_in_flight}"))
    for key in ("answer_timeout", "banner_timeout"):
        if getattr(s, key) <= 0:
            problems.append((f"serial.{key}", f"must be > 0 seconds, got {getattr(s, key)}"))
    if s.on_alarm_at_start not in STARTUP_ACTIONS:
        problems.append(
            (
                "serial.on_alarm_at_start",
                f"must be one of {list(STARTUP_ACTIONS)}, got {s.on_alarm_at_start!r}",
            )
        )
    if m.pan_axis not in PAN_AXES:
        problems.append(
            ("mapping.pan_axis", f"must be one of {list(PAN_AXES)}, got {m.pan_axis!r}")
        )
    if m.scale <= 0:
        problems.append(("mapping.scale", f"must be > 0 mm per arena unit, got {m.scale}"))
    for key, values in (("signs", m.signs), ("pan_sign", (m.pan_sign,))):
        if any(v not in (1, -1) for v in values):
            problems.append((f"mapping.{key}", f"must be +1 or -1, got {values}"))
    for axis in ("x", "y", "a"):
        low, high = getattr(t, axis)
        if not low < high:
            problems.append(
                (f"travel.{axis}", f"must be [low, high] with low < high, got {[low, high]}")
            )
    if mo.control_dt <= 0:
        problems.append(("motion.control_dt", f"must be > 0 seconds, got {mo.control_dt}"))
    if mo.jogs_per_step < 1:
        problems.append(("motion.jogs_per_step", f"must be >= 1, got {mo.jogs_per_step}"))
    if not 0 < mo.watchdog <= WATCHDOG_MAX:
        problems.append(
            (
                "motion.watchdog",
                f"must be in (0, {WATCHDOG_MAX:g}] seconds, the longest a stopped controller's "
                f"head goes on before its jog is cancelled, got {mo.watchdog}",
            )
        )
    if not 0 <= mo.queue_ahead < mo.control_dt:
        problems.append(
            (
                "motion.queue_ahead",
                f"must be in [0, control_dt = {mo.control_dt:g}) seconds, got {mo.queue_ahead}",
            )
        )
    for key in ("move_feed", "pan_feed"):
        if getattr(mo, key) <= 0:
            problems.append((f"motion.{key}", f"must be > 0, got {getattr(mo, key)}"))
    low, high = WALL_HEIGHT_RANGE
    if not low <= c.wall_height <= high:
        problems.append(
            ("arena.wall_height", f"must be in [{low:g}, {high:g}], got {c.wall_height}")
        )
    if not problems:
        # The whole arena must lie within travel, or keeping the robot in it would not keep the
        # head within the machine.
        reach = MAX_CENTRE_DISTANCE * m.scale
        for axis, centre in (("x", m.origin[0]), ("y", m.origin[1])):
            low, high = getattr(t, axis)
            if centre - reach < low or centre + reach > high:
                problems.append(
                    (
                        f"travel.{axis}",
                        f"must hold the arena (mapping.origin {axis} = {centre:g} mm, robot "
                        f"centres within {MAX_CENTRE_DISTANCE:g} units = {reach:g} mm), got "
                        f"[{low:g}, {high:g}]",
                    )
                )
    if problems:
        (where, first), *rest = problems
        raise GantryConfigError("; ".join([first] + [f"{k}: {p}" for k, p in rest]), where=where)
