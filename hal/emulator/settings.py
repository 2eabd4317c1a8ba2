"""The emulated machine's settings (``MachineSettings``): its axes with their defaults per
mode, the $-settings it starts with, its buffers and its reply timing; and the tables of GRBL
1.1h's $-settings (settings.c, defaults.h).

Soft limits count as 1.1h's do, from 0 at home down to -``$13x`` on every axis; in the grblHAL
mode from 0 up to ``$13x`` (a rotary pan axis from -$13x to +$13x). The XYZ mode ships as 1.1h
does ($20=0, $22=0, $10=1); the grblHAL mode with soft limits, homing and the Bf: field on.
"""

from __future__ import annotations

import dataclasses

from sagabot.hal.gantry.protocol import RX_BUFFER_GRBL

#: The axis modes: classic GRBL 1.1h with three axes, or a grblHAL with a fourth (A) axis.
AXIS_MODES = ("XYZ", "XYZA")
#: The axis that turns the camera's pan in each mode: a rotary axis, in degrees.
PAN_AXIS = {"XYZ": "Z", "XYZA": "A"}


@dataclasses.dataclass(frozen=True)
class AxisDefaults:
    """One axis's defaults: max travel ($13x, units), max rate ($11x, units/min), acceleration
    ($12x, units/s^2) and steps per unit ($10x)."""

    travel: float
    rate: float
    acceleration: float
    steps: float


LINEAR = AxisDefaults(travel=400.0, rate=6000.0, acceleration=1500.0, steps=250.0)
HEIGHT = AxisDefaults(travel=100.0, rate=1000.0, acceleration=200.0, steps=250.0)
#: The pan: practically unlimited travel, in degrees.
ROTARY = AxisDefaults(travel=1e9, rate=36000.0, acceleration=30000.0, steps=100.0)
#: Per mode, the defaults of each axis in order: on a 3-axis GRBL the pan is Z.
AXIS_DEFAULTS = {"XYZ": (LINEAR, LINEAR, ROTARY), "XYZA": (LINEAR, LINEAR, HEIGHT, ROTARY)}

#: $-settings 1.1h has besides the per-axis ones, with their stock values.
GLOBAL_SETTINGS = {
    0: 10,
    1: 25,
    2: 0,
    3: 0,
    4: 0,
    5: 0,
    6: 0,
    10: 1,
    11: 0.010,
    12: 0.002,
    13: 0,
    20: 0,
    21: 0,
    22: 0,
    23: 0,
    24: 25.0,
    25: 500.0,
    26: 250,
    27: 1.0,
    30: 1000,
    31: 0,
    32: 0,
}
#: The global $-settings that $$ prints with three decimals (the others are whole numbers).
FLOAT_SETTINGS = frozenset({11, 12, 24, 25, 27})
#: The per-axis $-settings: the first axis's number, and the MachineSettings field they hold.
AXIS_SETTINGS = {100: "steps_per_unit", 110: "max_rate", 120: "acceleration", 130: "max_travel"}


@dataclasses.dataclass
class MachineSettings:
    """The emulated machine: its axes, $-settings, buffers and reply timing.

    The per-axis tuples have one value per letter of ``axes``; left as None they take that mode's
    defaults (AXIS_DEFAULTS), so ``MachineSettings(axes="XYZ")`` is a 3-axis machine whose Z is
    the pan.
    """

    axes: str = "XYZA"
    """"XYZ": classic GRBL 1.1h; "XYZA": presents as grblHAL."""
    max_travel: tuple[float, ...] | None = None
    """$130..: per axis, mm (degrees on the pan)."""
    max_rate: tuple[float, ...] | None = None
    """$110..: per axis, units per minute."""
    acceleration: tuple[float, ...] | None = None
    """$120..: per axis, units per second squared."""
    steps_per_unit: tuple[float, ...] | None = None
    """$100..: per axis; block ends are whole steps."""
    start: tuple[float, ...] | None = None
    """Machine position at power-up (where the operator left the head); zeros by default."""
    junction_deviation: float = 0.01
    """$11, mm: how fast the planner takes a corner."""
    rx_buffer: int = RX_BUFFER_GRBL
    planner_blocks: int = 15
    soft_limits: bool | None = None
    """$20 (None: the mode's default, off on GRBL 1.1h as shipped, on in the grblHAL mode)."""
    homing: bool | None = None
    """$22: homing cycle enabled (None: as soft_limits)."""
    report_mask: int | None = None
    """$10: 1 machine positions (else work positions), 2 the Bf: field (None: 1 on GRBL
    1.1h as shipped, 3 in the grblHAL mode)."""
    startup_blocks: tuple[str, ...] = ()
    """$N0, $N1: G-code blocks run after every reset, each echoed as ``>block:ok``."""
    boot_noise: bytes = b""
    """What the board prints at power-up before GRBL starts (an ESP32's boot log, say)."""
    line_time: tuple[float, float] = (0.001, 0.005)
    """Seconds from the main loop taking a line up to its answer when nothing makes it wait
    (parse and plan), drawn uniformly from this range."""
    plan_time: float = 0.001
    """The last part of a line's time, seconds, in which a jog is planned (plan_buffer_line):
    the previous jog running dry then makes it start as Run (an estimate)."""
    report_time: tuple[float, float] = (0.001, 0.003)
    """Seconds from ``?`` to its status report, drawn uniformly from this range."""
    reset_time: float = 0.002
    """Seconds from a soft reset without an alarm to the banner."""
    alarm_delay: float = 0.5
    """Seconds the main loop stops after each ALARM:N line (1.1h's delay_ms(500))."""
    hold_latency: float = 0.05
    """Seconds of motion a hold or jog cancel lets run before it decelerates: the step segments
    already prepared (stepper.c: SEGMENT_BUFFER_SIZE 6, so 5 segments of 10 ms,
    ACCELERATION_TICKS_PER_SECOND 100), at the speed they were prepared for."""

    def __post_init__(self) -> None:
        if self.axes not in AXIS_MODES:
            raise ValueError(f"axes must be one of {list(AXIS_MODES)}, got {self.axes!r}")
        defaults = AXIS_DEFAULTS[self.axes]
        classic = self.axes == "XYZ"  # GRBL 1.1h's defaults.h: $20=0, $22=0, $10=1
        if self.soft_limits is None:
            self.soft_limits = not classic
        if self.homing is None:
            self.homing = not classic
        if self.report_mask is None:
            self.report_mask = 1 if classic else 3
        filled = {
            "max_travel": tuple(d.travel for d in defaults),
            "max_rate": tuple(d.rate for d in defaults),
            "acceleration": tuple(d.acceleration for d in defaults),
            "steps_per_unit": tuple(d.steps for d in defaults),
            "start": (0.0,) * len(defaults),
        }
        for name, default in filled.items():
            value = getattr(self, name)
            if value is None:
                setattr(self, name, default)
            elif len(value) != len(self.axes):
                raise ValueError(
                    f"{name} must have {len(self.axes)} values (one per axis of {self.axes!r}), "
                    f"got {len(value)}: {tuple(value)}"
                )
            else:
                setattr(self, name, tuple(float(v) for v in value))
        for name in ("max_rate", "acceleration", "steps_per_unit", "max_travel"):
            if min(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be > 0 on every axis, got {getattr(self, name)}")
        if self.plan_time < 0:
            raise ValueError(f"plan_time must be >= 0 seconds, got {self.plan_time}")
        for name in ("line_time", "report_time"):
            low, high = getattr(self, name)
            if not 0 <= low <= high:
                raise ValueError(
                    f"{name} must be (low, high) with 0 <= low <= high, got {getattr(self, name)}"
                )
        if self.rx_buffer < 2 or self.planner_blocks < 1:
            raise ValueError(
                f"rx_buffer must be >= 2 bytes and planner_blocks >= 1, got {self.rx_buffer} and "
                f"{self.planner_blocks}"
            )

    def beyond_travel(self, target: list[float] | tuple[float, ...]) -> bool:
        """Whether a machine target lies beyond the soft limits. GRBL 1.1h counts machine space
        from 0 at home down to -$13x on every axis (system.c, system_check_travel_limits, built
        without HOMING_FORCE_SET_ORIGIN); the grblHAL mode counts 0 up to $13x, the pan -$13x to
        $13x."""
        classic = self.axes == "XYZ"
        pan = self.axes.index(PAN_AXIS[self.axes])
        for i, (value, travel) in enumerate(zip(target, self.max_travel, strict=True)):
            low, high = (-travel, 0.0) if classic else (-travel if i == pan else 0.0, travel)
            if not low <= value <= high:
                return True
        return False
