"""An emulated GRBL gantry as a pure state machine: bytes in (:meth:`GrblMachine.receive`), machine
time on (:meth:`GrblMachine.advance`), bytes out (:meth:`GrblMachine.take_output`). No threads and
no wall clock: the same bytes at the same machine times give the same output for the same seed.
hal/emulator/pty.py puts it on a pseudo-terminal (:class:`hal.emulator.pty.GrblEmulator`).

It is written from GRBL 1.1h's sources (protocol.c, system.c, gcode.c, jog.c, planner.c,
report.c, limits.c, motion_control.c) and behaves like that firmware:

* The main loop reads one line at a time; a line's ``ok``/``error:N`` comes ``line_time`` after
  the loop takes it up (parse and plan), later when a motion line waits for room in the planner
  or for a jog cancel to end. A line ended by ``\\r\\n`` is two lines (the second empty, ``ok``).
  Real-time bytes (``?``, ``!``, ``~``, 0x18, 0x85) act at once; ``?`` is answered
  ``report_time`` later. Bytes above 0x7F other than 0x85 are dropped, as the serial ISR does.
* Jogs (``$J=``, G90/G91/G53, G20/G21, F) and G0/G1 go into a planner of ``planner_blocks``
  blocks with each axis's rate and acceleration projected on the block's direction, the junction
  deviation ($11) at corners, and the last block always planned to end at speed zero: a stream of
  short jogs that arrives late slows down and stops between them. Block ends are whole steps
  ($100..).
* States Idle, Run, Jog, Hold:0/1, Alarm. A jog cancel (0x85, or ``!`` in Jog) decelerates in
  Jog with no line parsed meanwhile (``?`` is answered), then flushes the planner (not the RX
  buffer) and goes Idle; 0x85 outside Jog does nothing, and a second one while decelerating
  leaves the device deaf (``deaf_on_repeated_cancel``, on by default) until ``~`` or 0x18. A
  jog being planned (the last ``plan_time`` of its line's time) as the previous jog runs dry
  starts through auto cycle start as Run: ``$J=`` then gets error:8 and 0x85 is ignored until
  that block ends. A jog line in flight at a cancel runs after it with the target it was parsed
  with (gnea/grbl#95).
* Alarms: every ``ALARM:N`` line is followed by ``alarm_delay`` (500 ms) in which the main loop
  does nothing. ALARM:1 and 2 (hard and soft limit) are critical: ``[MSG:Reset to continue]``,
  then nothing is answered, not even ``?``, until 0x18, and what arrived meanwhile is discarded.
  A soft reset while moving is ALARM:3, once, then the banner and ``[MSG:'$H'|'$X' to unlock]``.
  In Alarm ``$J=`` is error:8 (the state is checked first), G-code error:9, ``$X`` unlocks.
  A line in flight at a reset is answered ``ok`` just before the banner (its parse returns
  normally after the abort).
* ``axes="XYZ"`` is classic GRBL 1.1h (three axes, the pan on Z as a rotary axis in degrees:
  ``$J=`` with an A word is error:20); ``axes="XYZA"`` presents as grblHAL (banner, ``$I``,
  ``$$`` with $103/$113/$123/$133) and otherwise acts as 1.1h does.

Not emulated: homing takes no time and probing, check mode ($C), overrides, work offsets other
than a zero G54, arcs, dwell and grblHAL's own behaviour (its RX flush on 0x85, 100 ms alarm
delay, ``Alarm:N`` substates) are absent; bytes lost during EEPROM writes are not lost here.
Soft limits count as 1.1h's do, from 0 at home down to -``$13x`` on every axis; in the grblHAL
mode from 0 up to ``$13x`` (a rotary pan axis from -$13x to +$13x). The XYZ mode ships as 1.1h
does ($20=0, $22=0, $10=1); the grblHAL mode with soft limits, homing and the Bf: field on.

Faults (:class:`Faults`): the firmware's own (``error``, ``alarm``, ``deaf_on_repeated_cancel``)
act here; those of the link (``drop``, ``garble``, ``latency``, ``vanish_after``) in pty.py.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import random
import re
from collections.abc import Callable

from sagabot.hal.gantry.protocol import (
    ALARMS,
    CRITICAL_ALARMS,
    CYCLE_START,
    ERRORS,
    FEED_HOLD,
    JOG_CANCEL,
    RX_BUFFER_GRBL,
    SOFT_RESET,
    STATUS_QUERY,
)

#: How many of the newest received lines, and of the newest real-time bytes, the machine keeps
#: for inspection (``lines``, ``realtime``): about four minutes of a transfer's jogs (four lines
#: per 0.1 s control timestep), while an emulator left running for days holds under 2 MB of them.
LOG_LENGTH = 10_000
#: The axis modes: classic GRBL 1.1h with three axes, or a grblHAL with a fourth (A) axis.
AXIS_MODES = ("XYZ", "XYZA")
#: The axis that turns the camera's pan in each mode: a rotary axis, in degrees.
PAN_AXIS = {"XYZ": "Z", "XYZA": "A"}
BANNERS = {
    "XYZ": b"\r\nGrbl 1.1h ['$' for help]\r\n",
    "XYZA": b"\r\nGrblHAL 1.1f ['$' or '$HELP' for help]\r\n",
}
#: The build dates $I reports: the 1.1h release most boards run, and a grblHAL build.
GRBL_BUILD = "20190825"
GRBLHAL_BUILD = "20240222"
#: Characters a line may have (LINE_BUFFER_SIZE - 1); a longer one is error:11.
LINE_LENGTH = 79
#: Alarms GRBL raises through a reset of its own (reset while moving, homing failures): the
#: banner and the unlock message follow.
RESET_ALARMS = frozenset({3, 6, 7, 8, 9, 10})
HELP = "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]"
UNLOCK_MESSAGE = "[MSG:'$H'|'$X' to unlock]"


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


@dataclasses.dataclass
class Faults:
    """Faults to inject; change the fields of ``emulator.faults`` at any time.

    The firmware's own (``error``, ``alarm``, ``deaf_on_repeated_cancel``) act in the machine, on
    its clock; those of the link (``drop``, ``garble``, ``latency``, ``vanish_after``) in the
    transport (hal/emulator/pty.py), on the wall clock. "Into the run" counts from the first jog
    the machine accepts.
    """

    drop: float = 0.0
    """Probability that a byte on the link (either way) is lost."""
    garble: float = 0.0
    """Probability that a byte the device sends is replaced by another."""
    latency: float = 0.0
    """Seconds added before everything the device sends."""
    error: int | None = None
    """Answer lines with error:N instead of executing them, from line ``error_after`` on."""
    error_after: int = 0
    alarm: int | None = None
    """Raise ALARM:N once, ``alarm_after`` seconds into the run."""
    alarm_after: float = 0.0
    vanish_after: float | None = None
    """The port disappears this many seconds into the run."""
    deaf_on_repeated_cancel: bool = True
    """A jog cancel (0x85) that arrives while one is still decelerating leaves the device deaf,
    as GRBL 1.1h is (protocol.c: the suspend left at HOLD_COMPLETE | MOTION_CANCEL; grbl-sim fed
    two cancels about 90 ms apart went deaf in most stops): once stopped it reports Idle and
    answers ``?`` but parses no line until a cycle start (``~``), after which a line that was
    waiting runs, or a soft reset, which loses it. On by default, as on the firmware."""

    def check(self) -> None:
        """ValueError naming the first fault setting that makes no sense."""
        for key in ("drop", "garble"):
            value = getattr(self, key)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"fault {key} is a probability in [0, 1], got {value}")
        for key in ("latency", "alarm_after", "error_after"):
            if getattr(self, key) < 0:
                raise ValueError(f"fault {key} must be >= 0, got {getattr(self, key)}")
        if self.vanish_after is not None and self.vanish_after < 0:
            raise ValueError(f"fault vanish_after must be >= 0 seconds, got {self.vanish_after}")
        for key, known in (("error", ERRORS), ("alarm", ALARMS)):
            code = getattr(self, key)
            if code is not None and code not in known:
                raise ValueError(
                    f"fault {key} must be a GRBL {key} code ({min(known)} to {max(known)}), "
                    f"got {code}"
                )
        if self.alarm is None and self.alarm_after:
            raise ValueError("fault alarm_after needs alarm (the ALARM:N code to raise)")
        if self.error is None and self.error_after:
            raise ValueError("fault error_after needs error (the error:N code to answer)")


# What the main loop is doing.
_READY = "ready"  # reading lines
_PARSING = "parsing"  # a line taken up, answered at _due
_BLOCKED = "blocked"  # a parsed motion line waits for room in the planner or the end of a suspend
_DELAY = "delay"  # the delay after an ALARM:N line, until _due; then _after_delay
_CRITICAL = "critical"  # ALARM:1/2: nothing but 0x18
_RESTART = "restart"  # a soft reset: the banner at _due
# What follows an alarm's delay.
_THEN_CRITICAL, _THEN_RESTART, _THEN_GO_ON = "critical", "restart", "go on"

#: Machine time too short to move in, seconds.
_TIME_EPSILON = 1e-9
_REALTIME = frozenset(b[0] for b in (STATUS_QUERY, FEED_HOLD, CYCLE_START, SOFT_RESET, JOG_CANCEL))
_END_OF_LINE = frozenset(b"\r\n")
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)")
#: The G commands 1.1h knows, and those this emulator runs; a jog takes only G20/21, G53, G90/91.
_G_KNOWN = frozenset(
    {0, 1, 2, 3, 4, 10, 17, 18, 19, 20, 21, 28, 30, 38, 40, 43, 49}
    | {53, 54, 55, 56, 57, 58, 59, 61, 80, 90, 91, 92, 93, 94}
)
_G_RUN = frozenset({0, 1, 17, 20, 21, 53, 54, 90, 91, 94})
_G_JOG = frozenset({20, 21, 53, 90, 91})
_G_GROUPS = {
    0: "motion",
    1: "motion",
    17: "plane",
    20: "units",
    21: "units",
    53: "non-modal",
    54: "coordinates",
    90: "distance",
    91: "distance",
    94: "feed mode",
}
#: M commands: spindle and coolant (accepted, nothing to drive) and program flow.
_M_KNOWN = frozenset({0, 1, 2, 3, 4, 5, 7, 8, 9, 30})
#: Value words 1.1h knows besides the axes; those a jog or this emulator's G-code never uses are
#: unused words (error:36).
_VALUE_LETTERS = frozenset("FIJKLNPRST")
#: $-settings 1.1h has besides the per-axis ones, with their stock values.
_GLOBAL_SETTINGS = {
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
_FLOAT_SETTINGS = frozenset({11, 12, 24, 25, 27})
#: The per-axis $-settings: the first axis's number, and the MachineSettings field they hold.
_AXIS_SETTINGS = {100: "steps_per_unit", 110: "max_rate", 120: "acceleration", 130: "max_travel"}
_BUSY_STATES = frozenset({"Run", "Hold", "Jog"})


@dataclasses.dataclass
class _Block:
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


@dataclasses.dataclass(frozen=True)
class _Motion:
    """A parsed motion line to plan: target (machine units), feed (units/min), a jog or G-code."""

    target: tuple[float, ...]
    feed: float
    jog: bool


@dataclasses.dataclass
class _Parsed:
    """What a parsed line comes to: at its answer time ``effect`` runs, ``output`` is printed,
    then ``answer`` follows, or ``motion`` goes to the planner first (ok once it is planned)."""

    answer: str = "ok"
    output: list[str] = dataclasses.field(default_factory=list)
    motion: _Motion | None = None
    effect: Callable[[], None] | None = None


def _error(code: int) -> _Parsed:
    return _Parsed(answer=f"error:{code}")


def _lround(value: float) -> int:
    """C's lround: halves away from zero, as GRBL rounds a target to steps."""
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


def _take_value(values: dict[str, float], letter: str, value: float) -> int | None:
    """Put a value word (an axis, F, N, P, T...) into ``values``; the error code 1.1h gives
    where it is refused (error:25 a word twice, error:4 a negative F, N, P or T)."""
    if letter in values:
        return 25
    if letter in "FNPT" and value < 0:
        return 4
    values[letter] = value
    return None


def _words(text: str) -> list[tuple[str, float]] | int:
    """A block's words (letter, value), or the error code 1.1h gives: 1 for a character that is
    not a letter, 2 for a letter without a number."""
    words, i = [], 0
    while i < len(text):
        letter = text[i]
        if not "A" <= letter <= "Z":
            return 1
        number = _NUMBER.match(text, i + 1)
        if number is None:
            return 2
        words.append((letter, float(number.group())))
        i = number.end()
    return words


class GrblMachine:
    """A GRBL 1.1h (or grblHAL-looking) machine on a clock of its own.

    Args:
      settings: axes, $-settings, buffers and timing (copied: ``$x=`` changes the copy).
      start_alarmed: power up in Alarm, as a device with homing enabled does.
      faults: the firmware faults to inject (shared with the transport, which acts on the link's).
      seed: the stream from which reply times are drawn.

    ``now`` is the machine's clock in seconds since power-up; times it records (``realtime``,
    ``last_moving``, ``run_started``) are on it.
    """

    def __init__(
        self,
        settings: MachineSettings | None = None,
        *,
        start_alarmed: bool = False,
        faults: Faults | None = None,
        seed: int = 0,
    ) -> None:
        self.settings = dataclasses.replace(settings) if settings else MachineSettings()
        self.faults = faults or Faults()
        self.faults.check()
        self.axes = self.settings.axes
        self._random = random.Random(seed)
        self.now = 0.0
        self._position = list(self.settings.start)
        self._blocks: collections.deque[_Block] = collections.deque()
        self._exit: float | None = None  # the first block's planned exit speed, cached
        self._speed = 0.0  # along the current block, units/s
        self._planned_end = self._steps(self._position)  # where the last block ends
        self._gc_position = list(self._position)  # the parser's position: the last target parsed
        self._absolute, self._inches, self._motion_mode, self._feed = True, False, 0, 0.0
        self.state = "Alarm" if start_alarmed else "Idle"
        self._hold_complete = False
        self._cancelling = False
        self._hold_at = -math.inf  # when the last hold or jog cancel began
        self._soft_limit = False  # a G-code move beyond travel waits for the machine to stop
        self._deaf_pending = False
        self._deaf = False  # the deaf_on_repeated_cancel fault struck: no line until ~ or 0x18
        self._phase = _READY
        self._due = math.inf
        self._after_delay = _THEN_GO_ON
        self._parsed: _Parsed | None = None
        self._taken_at = -math.inf
        self._ran_dry_at = -math.inf
        self._aborted = False  # a line in flight at an alarm or reset, answered ok later
        self._report_at: float | None = None
        self._wco_count = self._ovr_count = 0
        self._rx = bytearray()
        self._line = bytearray()
        self._comment = ""  # "(" or ";" while in a comment
        self._overflow = False
        self._arrival = bytearray()
        #: Bytes lost because the RX buffer was full.
        self.overflows = 0
        self._lines: collections.deque[str] = collections.deque(maxlen=LOG_LENGTH)
        self._realtime: collections.deque[tuple[float, bytes]] = collections.deque(
            maxlen=LOG_LENGTH
        )
        #: When the machine last moved, or None (machine time).
        self.last_moving: float | None = None
        #: When the run began: the first jog accepted (machine time), or None.
        self.run_started: float | None = None
        self._alarm_fired = False
        self._lines_answered = 0
        self._numbers: dict[int, float] = dict(_GLOBAL_SETTINGS)
        s = self.settings
        self._numbers.update(
            {10: s.report_mask, 11: s.junction_deviation, 20: int(s.soft_limits), 22: int(s.homing)}
        )
        #: $N0, $N1 (more if the settings give more): stored as GRBL reads them.
        self._startup = [*(b.replace(" ", "").upper() for b in s.startup_blocks), "", ""]
        self._startup = self._startup[: max(2, len(s.startup_blocks))]
        self._out = bytearray(s.boot_noise)
        self._power_on()

    # The interface: bytes in, time on, bytes out.
    def receive(self, data: bytes) -> None:
        """Bytes from the host, arriving now: real-time ones act at once, others go to the RX
        buffer (those that do not fit are lost)."""
        for byte in data:
            if byte in _REALTIME:
                self._realtime_command(byte)
            elif byte > 0x7F:
                continue  # extended ASCII that is no command: the serial ISR drops it
            elif len(self._rx) < self.settings.rx_buffer:
                self._rx.append(byte)
                self._log_arrival(byte)
            else:
                self.overflows += 1
        self._process()

    def advance(self, dt: float) -> None:
        """Run the machine for ``dt`` seconds of its own time."""
        if not dt >= 0:
            raise ValueError(f"dt must be >= 0 seconds, got {dt!r}")
        end = self.now + dt
        self._process()
        while self.now < end:
            event = self.next_event()
            stop = end if event is None else min(end, event)
            used = self._move(stop - self.now)
            self.now = stop if used >= stop - self.now else self.now + used
            self._process()

    def take_output(self) -> bytes:
        """What the machine has sent since the last call (all of it due by its clock)."""
        out = bytes(self._out)
        self._out.clear()
        return out

    def next_event(self) -> float | None:
        """Machine time of the next thing the machine does on its own that a host sees (an
        answer or report coming due, the end of a delay or of a reset, a timed fault), or None.
        Motion, and what waits on it, goes on regardless: advance often while ``moving``."""
        times = []
        if self._phase in (_PARSING, _DELAY, _RESTART):
            times.append(self._due)
        if self._report_at is not None and self._phase not in (_DELAY, _CRITICAL, _RESTART):
            times.append(self._report_at)
        alarm_at = self._fault_alarm_time()
        if alarm_at is not None:
            times.append(alarm_at)
        return min(times) if times else None

    # What a test or an operator does to the machine.
    def alarm(self, code: int) -> None:
        """Raise ALARM:code now (a limit switch, an e-stop...): motion stops at once. 1 and 2 are
        critical (nothing answered until 0x18), 3 and 6-10 reset the machine (banner and unlock
        message after the delay), the others lock it. A machine already in Alarm, or in the
        middle of a reset, raises nothing, as GRBL's limit handler does."""
        if self.state == "Alarm" or self._phase in (_DELAY, _CRITICAL, _RESTART):
            return
        if code in CRITICAL_ALARMS:
            self._alarm_now(code, _THEN_CRITICAL)
        elif code in RESET_ALARMS:
            self._alarm_now(code, _THEN_RESTART)
        else:
            self._alarm_now(code, _THEN_GO_ON)

    def reset_button(self) -> None:
        """The device resets on its own (its reset button, a brown-out): as a soft reset, with
        ALARM:3 if it was moving."""
        self._soft_reset()

    # What can be seen of it.
    @property
    def position(self) -> list[float]:
        """The machine position now, one value per axis (mm; degrees on the pan)."""
        return list(self._position)

    @property
    def speed(self) -> float:
        """Speed along the current move, units per second."""
        return self._speed

    @property
    def hold(self) -> bool:
        """Whether a feed hold is in effect (state Hold)."""
        return self.state == "Hold"

    @property
    def moving(self) -> bool:
        """Whether the machine is moving or has motion queued."""
        return bool(self._blocks) or self._speed > 0

    @property
    def planner_free(self) -> int:
        return self.settings.planner_blocks - len(self._blocks)

    @property
    def rx_free(self) -> int:
        return self.settings.rx_buffer - len(self._rx)

    @property
    def deaf(self) -> bool:
        """Whether the deaf_on_repeated_cancel fault has struck (until a cycle start or a soft
        reset)."""
        return self._deaf

    @property
    def lines(self) -> list[str]:
        """The newest ``LOG_LENGTH`` lines received (as they completed in the RX buffer,
        stripped, upper case), oldest first, whether or not they were run."""
        return list(self._lines)

    @property
    def realtime(self) -> list[tuple[float, bytes]]:
        """(machine time, byte) of the newest ``LOG_LENGTH`` real-time bytes received."""
        return list(self._realtime)

    def status_report(self) -> str:
        """The report ``?`` gets now: state, position, planner and RX space, feed (without the
        WCO: and Ov: fields that real reports carry every so often)."""
        return self._status(refresh=False)

    # The main loop.
    def _process(self) -> None:
        while self._step():
            pass

    def _step(self) -> bool:
        """Do the next thing due now; whether anything was done."""
        alarm_at = self._fault_alarm_time()
        if alarm_at is not None and self.now >= alarm_at:
            self._alarm_fired = True
            self.alarm(self.faults.alarm)
            return True
        phase = self._phase
        if phase == _DELAY and self.now >= self._due:
            self._end_delay()
            return True
        if phase == _RESTART and self.now >= self._due:
            self._restart()
            return True
        if phase == _PARSING and self.now >= self._due:
            self._deliver()
            return True
        if phase == _BLOCKED and self._try_plan():
            return True
        if (
            self._report_at is not None
            and self.now >= self._report_at
            and phase not in (_DELAY, _CRITICAL, _RESTART)
        ):
            self._report_at = None
            self._reply(self._status(refresh=True))
            return True
        if self.state == "Idle" and self._blocks and not self._cancelling:
            self.state = "Run"  # auto cycle start: a queued block and nothing running it
            return True
        return phase == _READY and not self._suspended() and self._read_line()

    def _fault_alarm_time(self) -> float | None:
        f = self.faults
        if f.alarm is None or self._alarm_fired or self.run_started is None:
            return None
        return self.run_started + f.alarm_after

    def _suspended(self) -> bool:
        """Whether the main loop sits in GRBL's suspend loop: a jog cancel decelerating, a
        completed feed hold, or the suspend a repeated jog cancel leaves (deaf)."""
        return self._cancelling or self._deaf or (self.state == "Hold" and self._hold_complete)

    def _read_line(self) -> bool:
        """Read bytes from the RX buffer as GRBL's main loop does (whitespace and control
        characters dropped, comments removed, upper case); at the end of a line take it up.
        Whether a line was taken up."""
        while self._rx:
            c = self._rx.pop(0)
            if c in _END_OF_LINE:
                line, overflow = self._line.decode("ascii"), self._overflow
                self._line.clear()
                self._comment, self._overflow = "", False
                self._take(line, overflow)
                return True
            if self._comment:
                if self._comment == "(" and c == ord(")"):
                    self._comment = ""
            elif c <= 0x20 or c == ord("/"):
                continue
            elif c in b"(;":
                self._comment = chr(c)
            elif len(self._line) >= LINE_LENGTH:
                self._overflow = True
            else:
                self._line.append(ord(chr(c).upper()))
        return False

    def _take(self, line: str, overflow: bool) -> None:
        self._taken_at = self.now
        self._parsed = self._parse(line, overflow)
        self._phase = _PARSING
        self._due = self.now + self._draw(self.settings.line_time)

    def _deliver(self) -> None:
        """The parsed line's time has come: its effect and output, then its answer, or its
        motion to the planner (mc_line)."""
        parsed = self._parsed
        if parsed.effect is not None:
            parsed.effect()
        for text in parsed.output:
            self._reply(text)
        if parsed.motion is None:
            self._reply(parsed.answer)
            self._parsed, self._phase = None, _READY
            return
        self._phase = _BLOCKED
        motion = parsed.motion
        if not motion.jog and self.settings.soft_limits and self._outside(motion.target):
            # limits_soft_check: hold to a stop if running, then the critical ALARM:2.
            self._soft_limit = True
            if self.state == "Run":
                self._begin_hold()
            elif not (self.state == "Hold" and not self._hold_complete):
                self._alarm_now(2, _THEN_CRITICAL)

    def _try_plan(self) -> bool:
        """Plan the blocked motion line if the planner has room and nothing suspends the main
        loop; then answer it. Whether it was planned."""
        if (
            self._suspended()
            or self._soft_limit
            or len(self._blocks) >= self.settings.planner_blocks
        ):
            return False
        motion = self._parsed.motion
        queued = self._plan(motion.target, motion.feed)
        self._gc_position = list(motion.target)
        if motion.jog:
            if self.state == "Idle" and queued:
                # jog_execute starts a jog from Idle. If the previous jog ran dry while this
                # one was being planned, GRBL saw Jog there and left the block to auto cycle
                # start, which runs it as Run.
                planning = max(self._taken_at, self.now - self.settings.plan_time)
                self.state = "Run" if self._ran_dry_at > planning else "Jog"
            if self.run_started is None:
                self.run_started = self.now
        self._reply(self._parsed.answer)
        self._parsed, self._phase = None, _READY
        return True

    # Real-time commands, as the serial ISR and protocol_exec_rt_system act on them.
    def _realtime_command(self, byte: int) -> None:
        self._realtime.append((self.now, bytes([byte])))
        if byte == STATUS_QUERY[0]:
            if self._report_at is None:  # several ? before one report give one report
                self._report_at = self.now + self._draw(self.settings.report_time)
        elif byte == SOFT_RESET[0]:
            self._soft_reset()
        elif self._phase in (_DELAY, _CRITICAL, _RESTART):
            return  # the main loop is not running; a reset clears the flags
        elif byte == JOG_CANCEL[0]:
            if self.state == "Jog":
                self._jog_cancel(repeated_counts=True)
        elif byte == FEED_HOLD[0]:
            if self.state == "Jog":
                self._jog_cancel(repeated_counts=False)  # a feed hold cancels a jog
            elif self.state == "Run":
                self._begin_hold()
            elif self.state == "Idle":
                self.state, self._hold_complete = "Hold", True
        elif byte == CYCLE_START[0] and self._deaf:
            self._deaf = False  # the suspend cleared: a line that was waiting runs
        elif byte == CYCLE_START[0] and self.state == "Hold" and self._hold_complete:
            self._hold_complete = False
            self.state = "Run" if self._blocks else "Idle"

    def _begin_hold(self) -> None:
        self.state, self._hold_complete = "Hold", False
        self._hold_at = self.now

    def _jog_cancel(self, *, repeated_counts: bool) -> None:
        if not self._cancelling:
            self._cancelling = True
            self._hold_at = self.now
        elif repeated_counts and self.faults.deaf_on_repeated_cancel:
            self._deaf_pending = True
        # Otherwise GRBL's "already holding" guard: nothing.

    def _soft_reset(self) -> None:
        """0x18: mc_reset at once (ALARM:3 if moving), the restart when the main loop sees it."""
        if self._phase == _RESTART:
            return
        if self._phase == _DELAY:
            # An alarm's reset flag is still set (a critical alarm clears it after the delay,
            # losing this one); a locking alarm's delay ends in the restart instead.
            if self._after_delay == _THEN_GO_ON:
                self._after_delay = _THEN_RESTART
            return
        moving = self.state in ("Run", "Jog") or (self.state == "Hold" and not self._hold_complete)
        if moving:
            self._alarm_now(3, _THEN_RESTART)
            return
        self._aborted = self._aborted or self._phase in (_PARSING, _BLOCKED)
        self._parsed = None
        self._phase, self._due = _RESTART, self.now + self.settings.reset_time

    def _alarm_now(self, code: int, then: str) -> None:
        """Stop at once, enter Alarm, print ALARM:code and stop the main loop for the delay."""
        self._aborted = self._aborted or self._phase in (_PARSING, _BLOCKED)
        self._parsed = None
        self._halt()
        self.state = "Alarm"
        self._reply(f"ALARM:{code}")
        self._phase, self._due = _DELAY, self.now + self.settings.alarm_delay
        self._after_delay = then

    def _end_delay(self) -> None:
        if self._after_delay == _THEN_CRITICAL:
            self._reply("[MSG:Reset to continue]")
            self._phase = _CRITICAL
        elif self._after_delay == _THEN_RESTART:
            self._restart()
        else:
            if self._aborted:
                self._reply("ok")
                self._aborted = False
            self._phase = _READY

    def _restart(self) -> None:
        """GRBL's main() after a reset: the line in flight returns ok, the RX buffer, planner and
        parser modes are cleared (the position is kept), then the banner."""
        if self._aborted:
            self._reply("ok")
        self._aborted = False
        self._parsed = None
        self._halt()
        self._rx.clear()
        self._line.clear()
        self._arrival.clear()
        self._comment, self._overflow = "", False
        self._report_at = None
        self._deaf = False
        self._absolute, self._inches, self._motion_mode, self._feed = True, False, 0, 0.0
        self._wco_count = self._ovr_count = 0
        if self.state != "Alarm":
            self.state, self._hold_complete = "Idle", False
        self._phase = _READY
        self._power_on()

    def _power_on(self) -> None:
        """The banner, then the unlock message when locked, else the startup blocks."""
        self._out += BANNERS[self.axes]
        if self.state == "Alarm":
            self._reply(UNLOCK_MESSAGE)
        else:
            self._run_startup()

    def _run_startup(self) -> None:
        for block in filter(None, self._startup):
            parsed = self._gcode(block)
            if parsed.motion is not None:
                self._plan(parsed.motion.target, parsed.motion.feed)
                self._gc_position = list(parsed.motion.target)
            self._reply(f">{block}:{parsed.answer}")

    # Lines.
    def _parse(self, line: str, overflow: bool) -> _Parsed:
        """What a line taken up now comes to (protocol_main_loop's dispatch)."""
        f = self.faults
        answered = self._lines_answered
        self._lines_answered += 1
        if f.error is not None and answered >= f.error_after:
            return _error(f.error)
        if overflow:
            return _error(11)
        if not line:
            return _Parsed()  # an empty line is answered ok, "for syncing purposes"
        if line[0] == "$":
            return self._system(line)
        if self.state in ("Alarm", "Jog"):
            return _error(9)
        return self._gcode(line)

    def _system(self, line: str) -> _Parsed:
        """A $ line (system_execute_line): the state is checked before anything else."""
        if line == "$":
            return _Parsed(output=[HELP])
        key = line[1]
        if key == "J":
            if self.state not in ("Idle", "Jog"):
                return _error(8)
            if line[2:3] != "=":
                return _error(3)
            return self._jog(line[3:])
        if key in "$GCX":
            if len(line) != 2:
                return _error(3)
            if key == "$":
                if self.state in ("Run", "Hold"):
                    return _error(8)
                return _Parsed(output=self._settings_lines())
            if key == "G":
                return _Parsed(output=[self._modes()])
            if key == "X":
                if self.state != "Alarm":
                    return _Parsed()
                return _Parsed(output=["[MSG:Caution: Unlocked]"], effect=self._unlock)
            return _error(3)  # $C: check mode is not emulated
        if self.state not in ("Idle", "Alarm"):
            return _error(8)
        if line == "$#":
            zeros = ",".join(["0.000"] * len(self.axes))
            names = ("G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30", "G92")
            return _Parsed(
                output=[f"[{name}:{zeros}]" for name in names] + ["[TLO:0.000]", f"[PRB:{zeros}:0]"]
            )
        if line == "$H":
            if not self.settings.homing:
                return _error(5)
            return _Parsed(effect=self._home)
        if line == "$I":
            return _Parsed(output=self._build_info())
        if line == "$N":
            return _Parsed(output=[f"$N{i}={b}" for i, b in enumerate(self._startup)])
        startup = re.fullmatch(r"\$N(\d)=(.*)", line)
        if startup and int(startup.group(1)) < len(self._startup):
            self._startup[int(startup.group(1))] = startup.group(2)
            return _Parsed()
        if re.match(r"^\$\d", line):
            return self._setting(line[1:])
        return _error(3)

    def _unlock(self) -> None:
        self.state = "Idle"

    def _home(self) -> None:
        """A homing cycle, done at once: every axis at 0, Idle, the startup blocks."""
        self._position = [0.0] * len(self.axes)
        self._halt()
        self.state = "Idle"
        self._run_startup()

    def _build_info(self) -> list[str]:
        s = self.settings
        if self.axes == "XYZ":
            return [f"[VER:1.1h.{GRBL_BUILD}:]", f"[OPT:V,{s.planner_blocks},{s.rx_buffer}]"]
        n = len(self.axes)
        return [
            f"[VER:1.1f.{GRBLHAL_BUILD}:]",
            f"[OPT:V,{s.planner_blocks},{s.rx_buffer},{n},0]",
            f"[AXS:{n}:{self.axes}]",
            "[FIRMWARE:grblHAL]",
        ]

    def _settings_lines(self) -> list[str]:
        lines = []
        for key, value in self._numbers.items():
            text = f"{value:.3f}" if key in _FLOAT_SETTINGS else f"{value:.0f}"
            lines.append(f"${key}={text}")
        for base, field in _AXIS_SETTINGS.items():
            values = getattr(self.settings, field)
            lines += [f"${base + i}={v:.3f}" for i, v in enumerate(values)]
        return lines

    def _setting(self, text: str) -> _Parsed:
        """$N=value: the settings the emulator acts on change it; the others are kept."""
        match = re.fullmatch(r"(\d+)=(.*)", text)
        if match is None:
            return _error(3)
        key = int(match.group(1))
        value = _NUMBER.fullmatch(match.group(2))
        if value is None:
            return _error(2)
        number = float(value.group())
        if number < 0:
            return _error(4)
        n, s = len(self.axes), self.settings
        base, axis = key - key % 10, key % 10
        if base in _AXIS_SETTINGS and axis < n:
            if number == 0 and base != 130:
                return _error(4)  # the emulator divides by these
            values = list(getattr(s, _AXIS_SETTINGS[base]))
            values[axis] = number
            setattr(s, _AXIS_SETTINGS[base], tuple(values))
            self._exit = None
        elif key in self._numbers:
            self._numbers[key] = number
            s.report_mask, s.junction_deviation = int(self._numbers[10]), self._numbers[11]
            s.soft_limits, s.homing = bool(self._numbers[20]), bool(self._numbers[22])
        else:
            return _error(3)
        return _Parsed()

    def _modes(self) -> str:
        distance = "G90" if self._absolute else "G91"
        units = "G20" if self._inches else "G21"
        feed = f"F{self._feed:.0f}"
        return f"[GC:G{self._motion_mode} G54 G17 {units} {distance} G94 M5 M9 T0 {feed} S0]"

    def _jog(self, text: str) -> _Parsed:
        """$J=...: jog words as 1.1h's gcode.c checks them, then jog_execute's soft limits."""
        words = _words(text)
        if isinstance(words, int):
            return _error(words)
        absolute, inches, machine = self._absolute, self._inches, False
        values: dict[str, float] = {}
        groups: set[str] = set()
        not_jog = False
        for letter, value in words:
            if letter == "G":
                code = int(value)
                if code != value or code not in _G_KNOWN:
                    return _error(20)
                group = _G_GROUPS.get(code, f"G{code}")
                if group in groups:
                    return _error(21)
                groups.add(group)
                if code not in _G_JOG:
                    not_jog = True
                elif code in (90, 91):
                    absolute = code == 90
                elif code in (20, 21):
                    inches = code == 20
                else:
                    machine = True
            elif letter == "M":
                if value != int(value) or int(value) not in _M_KNOWN:
                    return _error(20)
                not_jog = True
            elif letter in self.axes or letter in _VALUE_LETTERS:
                if refused := _take_value(values, letter, value):
                    return _error(refused)
            else:
                return _error(20)  # a letter 1.1h does not know (A on a 3-axis GRBL)
        if "F" not in values:
            return _error(22)
        axis_words = [a for a in self.axes if a in values]
        if axis_words and values["F"] == 0:
            return _error(22)
        if set(values) - set(self.axes) - {"F", "N"}:
            return _error(36)
        if not_jog:
            return _error(16)
        if not axis_words:
            return _Parsed()  # nothing to move (1.1h's own code would target machine zero)
        scale = 25.4 if inches else 1.0
        target = self._target(values, scale, absolute or machine)
        if self.settings.soft_limits and self._outside(target):
            return _error(15)
        return _Parsed(motion=_Motion(tuple(target), values["F"] * scale, jog=True))

    def _gcode(self, line: str) -> _Parsed:
        """A G-code block: the modal words, G0/G1 moves, spindle and coolant words (accepted,
        with nothing to drive); other commands are beyond this emulator (error:20)."""
        words = _words(line)
        if isinstance(words, int):
            return _error(words)
        absolute, inches, mode, machine = self._absolute, self._inches, self._motion_mode, False
        values: dict[str, float] = {}
        groups: set[str] = set()
        for letter, value in words:
            if letter == "G":
                code = int(value)
                if code != value or code not in _G_RUN:
                    return _error(20)
                group = _G_GROUPS[code]
                if group in groups:
                    return _error(21)
                groups.add(group)
                if code in (0, 1):
                    mode = code
                elif code in (90, 91):
                    absolute = code == 90
                elif code in (20, 21):
                    inches = code == 20
                elif code == 53:
                    machine = True
            elif letter == "M":
                if value != int(value) or int(value) not in _M_KNOWN:
                    return _error(20)
            elif letter in self.axes or letter in _VALUE_LETTERS:
                if refused := _take_value(values, letter, value):
                    return _error(refused)
            else:
                return _error(20)
        if set(values) & set("IJKLPR"):
            return _error(36)
        scale = 25.4 if inches else 1.0
        feed = values["F"] * scale if "F" in values else self._feed
        axis_words = [a for a in self.axes if a in values]
        if axis_words and mode == 1 and feed == 0:
            return _error(22)
        self._absolute, self._inches, self._motion_mode, self._feed = absolute, inches, mode, feed
        if not axis_words:
            return _Parsed()
        target = self._target(values, scale, absolute or machine)
        return _Parsed(motion=_Motion(tuple(target), math.inf if mode == 0 else feed, jog=False))

    def _target(self, values: dict[str, float], scale: float, absolute: bool) -> list[float]:
        """Machine target of a block's axis words (no work offsets: G54 is zero)."""
        target = list(self._gc_position)
        for i, a in enumerate(self.axes):
            if a in values:
                target[i] = values[a] * scale if absolute else target[i] + values[a] * scale
        return target

    def _outside(self, target: list[float] | tuple[float, ...]) -> bool:
        """Whether a target lies beyond the soft limits. GRBL 1.1h counts machine space from 0
        at home down to -$13x on every axis (system.c, system_check_travel_limits, built without
        HOMING_FORCE_SET_ORIGIN); the grblHAL mode counts 0 up to $13x, the pan -$13x to
        $13x."""
        classic = self.axes == "XYZ"
        pan = self.axes.index(PAN_AXIS[self.axes])
        for i, (value, travel) in enumerate(zip(target, self.settings.max_travel, strict=True)):
            low, high = (-travel, 0.0) if classic else (-travel if i == pan else 0.0, travel)
            if not low <= value <= high:
                return True
        return False

    # The planner and the steppers.
    def _steps(self, position: list[float]) -> tuple[float, ...]:
        """A position rounded to whole steps of each axis."""
        spu = self.settings.steps_per_unit
        return tuple(_lround(p * s) / s for p, s in zip(position, spu, strict=True))

    def _plan(self, target: tuple[float, ...], feed: float) -> bool:
        """Queue a block to ``target`` at ``feed`` units/min (inf: rapid), as plan_buffer_line
        does; whether one was queued (a move of no whole step is not)."""
        end = self._steps(list(target))
        delta = [e - p for e, p in zip(end, self._planned_end, strict=True)]
        length = math.sqrt(sum(d * d for d in delta))
        if length == 0:
            return False
        unit = tuple(d / length for d in delta)
        rate, accel = self._limited(unit, feed / 60.0)
        if not self._blocks:
            max_entry = 0.0  # from rest
        else:
            previous = self._blocks[-1]
            junction = self._junction_speed(previous.unit, unit)
            max_entry = min(junction, rate, previous.rate)
        self._blocks.append(_Block(end, unit, length, rate, accel, max_entry))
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
            for block in list(self._blocks)[:0:-1]:
                speed = min(
                    block.max_entry, math.sqrt(speed * speed + 2 * block.accel * block.length)
                )
            self._exit = speed
        return self._exit

    def _in_motion(self) -> bool:
        if self.state not in ("Run", "Jog", "Hold") or (
            self.state == "Hold" and self._hold_complete
        ):
            return False
        return bool(self._blocks) or self._speed > 0

    def _move(self, dt: float) -> float:
        """Move along the queued blocks for up to ``dt`` seconds, exactly: accelerate to each
        block's rate, slow down so as to enter the next no faster than planned and to stop at the
        end of the queue, or brake to a stop on a feed hold or jog cancel. Returns the time used:
        less than ``dt`` when a block ended or the machine stopped, so that what waits on that
        (a line for room in the planner, the end of a cancel) happens at that moment."""
        if not self._in_motion():
            return dt
        if not self._blocks:
            self._stopped(self.now, dry=True)
            return 0.0
        self.last_moving = self.now
        block = self._blocks[0]
        remaining = block.length - block.done
        holding = self._cancelling or self.state == "Hold"
        prepared = self._hold_at + self.settings.hold_latency - self.now
        if holding and prepared <= _TIME_EPSILON:
            used, done = self._brake(block, remaining, dt)
        else:
            # The segments the stepper has already prepared run before a hold's deceleration.
            used, done = self._run_block(block, remaining, min(dt, prepared) if holding else dt)
        self.last_moving = self.now + used
        if done:
            self._blocks.popleft()
            self._exit = None
            self._position = list(block.target)
        if self._speed == 0 and (self._cancelling or self.state == "Hold" or not self._blocks):
            self._stopped(self.now + used, dry=not self._blocks)
        return used

    def _run_block(self, block: _Block, remaining: float, dt: float) -> tuple[float, bool]:
        """Follow the current block's profile for up to ``dt``: accelerate (at its acceleration)
        to its rate or as far as it can, cruise, and decelerate to its planned exit speed at its
        end. (time used, whether the block ended)."""
        a, exit_speed = block.accel, self._exit_speed()
        v = min(self._speed, block.rate, math.sqrt(exit_speed**2 + 2 * a * remaining))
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
                self._speed = start + accel * t
                return dt, False
            self._along(block, start * t + 0.5 * accel * t * t)
            used += duration
        self._speed = exit_speed
        return used, True

    def _brake(self, block: _Block, remaining: float, dt: float) -> tuple[float, bool]:
        """Decelerate at the block's acceleration for up to ``dt``, to a stop or to its end.
        (time used, whether the block ended)."""
        v, a = self._speed, block.accel
        stopping_distance = v * v / (2 * a)
        if stopping_distance <= remaining:
            duration, distance, speed = v / a, stopping_distance, 0.0
        else:
            speed = math.sqrt(v * v - 2 * a * remaining)
            duration, distance = (v - speed) / a, remaining
        if duration > dt:
            self._along(block, v * dt - 0.5 * a * dt * dt)
            self._speed = v - a * dt
            return dt, False
        self._along(block, distance)
        self._speed = speed
        return duration, speed > 0 or distance >= remaining

    def _along(self, block: _Block, distance: float) -> None:
        block.done += distance
        for i, u in enumerate(block.unit):
            self._position[i] += u * distance

    def _stopped(self, when: float, *, dry: bool) -> None:
        """The machine has come to rest: the end of a jog cancel, a completed feed hold, or the
        planner run dry (EXEC_CYCLE_STOP)."""
        self._speed = 0.0
        if self._cancelling:
            deaf = self._deaf_pending
            self._halt()  # the planner flushed, parser and planner synced to where it stopped
            self.state = "Idle"
            if deaf:  # a line waiting for the cancel to end waits on, until ~ or 0x18
                self._deaf = True
        elif self.state == "Hold":
            if self._soft_limit:
                self._alarm_now(2, _THEN_CRITICAL)
            else:
                self._hold_complete = True
        elif dry:
            self._ran_dry_at = when
            if self.state in ("Run", "Jog"):
                self.state = "Idle"

    def _halt(self) -> None:
        """Stop at once and forget the planner (a reset, an alarm, the end of a jog cancel):
        the position rounded to whole steps, as the steppers hold it."""
        self._blocks.clear()
        self._exit = None
        self._speed = 0.0
        self._cancelling = self._soft_limit = self._deaf_pending = False
        if self.state == "Hold":
            self._hold_complete = True
        self._position = list(self._steps(self._position))
        self._planned_end = tuple(self._position)
        self._gc_position = list(self._position)

    # Output.
    def _reply(self, text: str) -> None:
        self._out += text.encode("ascii") + b"\r\n"

    def _status(self, *, refresh: bool) -> str:
        """A status report as 1.1h's report_realtime_status builds it; with ``refresh`` the
        WCO: and Ov: fields come every so often, as on the wire."""
        state = self.state
        if state == "Hold":
            state = f"Hold:{0 if self._hold_complete else 1}"
        mask = int(self._numbers[10])
        where = "MPos" if mask & 1 else "WPos"
        fields = [state, f"{where}:" + ",".join(f"{v:.3f}" for v in self._steps(self._position))]
        if mask & 2:
            fields.append(f"Bf:{self.planner_free},{self.rx_free}")
        fields.append(f"FS:{self._speed * 60.0:.0f},0")
        if refresh:
            busy = self.state in _BUSY_STATES
            if self._wco_count > 0:
                self._wco_count -= 1
            else:
                self._wco_count = 29 if busy else 9
                self._ovr_count = max(self._ovr_count, 1)
                fields.append("WCO:" + ",".join(["0.000"] * len(self.axes)))
            if self._ovr_count > 0:
                self._ovr_count -= 1
            else:
                self._ovr_count = 19 if busy else 9
                fields.append("Ov:100,100,100")
        return "<" + "|".join(fields) + ">"

    def _log_arrival(self, byte: int) -> None:
        if byte in _END_OF_LINE:
            text = self._arrival.decode("ascii", "replace").strip().upper()
            if text:
                self._lines.append(text)
            self._arrival.clear()
        elif len(self._arrival) < 4 * LINE_LENGTH:
            self._arrival.append(byte)

    def _draw(self, bounds: tuple[float, float]) -> float:
        low, high = bounds
        return low if high == low else self._random.uniform(low, high)
