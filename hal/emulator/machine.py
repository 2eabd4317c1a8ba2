"""An emulated GRBL gantry as a pure state machine: bytes in (``GrblMachine.receive``), machine
time on (``GrblMachine.advance``), bytes out (``GrblMachine.take_output``). No threads and
no wall clock: the same bytes at the same machine times give the same output for the same seed.
hal/emulator/pty.py puts it on a pseudo-terminal (``hal.emulator.pty.GrblEmulator``).

It is written from GRBL 1.1h's sources (protocol.c, system.c, gcode.c, jog.c, planner.c,
report.c, limits.c, motion_control.c) and split as they are: ``GrblMachine`` here is the
main loop (protocol.c) with the RX buffer (serial.c), tying together the line parser (parser.py:
gcode.c, jog.c, system.c, settings.c), the planner and steppers (planner.py: planner.c,
stepper.c), the real-time state with its alarms and resets (state.py: sys,
protocol_exec_rt_system), the reports (reports.py: report.c), the settings (settings.py) and the
faults (faults.py). It behaves like that firmware:

* The main loop reads one line at a time; a line's ``ok``/``error:N`` comes ``line_time`` after
  the loop takes it up (parse and plan), later when a motion line waits for room in the planner
  or for a jog cancel to end. A line ended by ``\\r\\n`` is two lines (the second empty, ``ok``).
  Real-time bytes (``?``, ``!``, ``~``, 0x18, 0x85) act at once; ``?`` is answered
  ``report_time`` later. Bytes above 0x7F other than 0x85 are dropped, as the serial ISR does.
* Jogs and G0/G1 go into a planner as 1.1h's plans them (planner.py). The states, feed hold,
  jog cancel and the deaf fault: state.py.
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
Soft limits and the modes' stock settings: see settings.py.

Faults (``Faults``): the firmware's own (``error``, ``alarm``,
``deaf_on_repeated_cancel``) act here; those of the link (``drop``, ``garble``, ``latency``,
``vanish_after``) in pty.py.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import random

from sagabot.hal.emulator.faults import Faults
from sagabot.hal.emulator.parser import Parsed, Parser, error
from sagabot.hal.emulator.planner import Planner
from sagabot.hal.emulator.reports import BANNERS, UNLOCK_MESSAGE, StatusReport
from sagabot.hal.emulator.settings import MachineSettings
from sagabot.hal.emulator.state import (
    BLOCKED,
    CRITICAL,
    DELAY,
    PARSING,
    READY,
    RESTART,
    SystemState,
)
from sagabot.hal.gantry.protocol import (
    CYCLE_START,
    FEED_HOLD,
    JOG_CANCEL,
    SOFT_RESET,
    STATUS_QUERY,
)

#: How many of the newest received lines, and of the newest real-time bytes, the machine keeps
#: for inspection (``lines``, ``realtime``): about four minutes of a transfer's jogs (four lines
#: per 0.1 s control timestep), while an emulator left running for days holds under 2 MB of them.
LOG_LENGTH = 10_000
#: Characters a line may have (LINE_BUFFER_SIZE - 1); a longer one is error:11.
LINE_LENGTH = 79
_REALTIME = frozenset(b[0] for b in (STATUS_QUERY, FEED_HOLD, CYCLE_START, SOFT_RESET, JOG_CANCEL))
_END_OF_LINE = frozenset(b"\r\n")


class RxBuffer:
    """The serial RX buffer (serial.c) and the lines the main loop reads from it (protocol.c's
    protocol_main_loop), with the log of the lines received.

    Args:
      settings: the machine's; ``rx_buffer`` is the buffer's size in bytes.
    """

    def __init__(self, settings: MachineSettings) -> None:
        self.settings = settings
        self._rx = bytearray()
        self._line = bytearray()
        self._comment = ""  # "(" or ";" while in a comment
        self._overflow = False
        self._arrival = bytearray()
        #: Bytes lost because the buffer was full.
        self.overflows = 0
        #: The newest ``LOG_LENGTH`` lines received (as they completed in the buffer, stripped,
        #: upper case), oldest first.
        self.lines: collections.deque[str] = collections.deque(maxlen=LOG_LENGTH)

    @property
    def free(self) -> int:
        """Bytes the buffer has room for."""
        return self.settings.rx_buffer - len(self._rx)

    def put(self, byte: int) -> None:
        """A byte arriving (lost when the buffer is full)."""
        if len(self._rx) < self.settings.rx_buffer:
            self._rx.append(byte)
            self._log_arrival(byte)
        else:
            self.overflows += 1

    def read_line(self) -> tuple[str, bool] | None:
        """Read bytes from the buffer as GRBL's main loop does (whitespace and control
        characters dropped, comments removed, upper case): the next line and whether it was too
        long (LINE_LENGTH), or None when no line has ended yet."""
        while self._rx:
            c = self._rx.pop(0)
            if c in _END_OF_LINE:
                line, overflow = self._line.decode("ascii"), self._overflow
                self._line.clear()
                self._comment, self._overflow = "", False
                return line, overflow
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
        return None

    def clear(self) -> None:
        """A reset's: the buffer emptied, a line begun forgotten (the log is kept)."""
        self._rx.clear()
        self._line.clear()
        self._arrival.clear()
        self._comment, self._overflow = "", False

    def _log_arrival(self, byte: int) -> None:
        if byte in _END_OF_LINE:
            text = self._arrival.decode("ascii", "replace").strip().upper()
            if text:
                self.lines.append(text)
            self._arrival.clear()
        elif len(self._arrival) < 4 * LINE_LENGTH:
            self._arrival.append(byte)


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
        self._planner = Planner(self.settings)
        self._parser = Parser(self.settings)
        self._sys = SystemState("Alarm" if start_alarmed else "Idle")
        self._reports = StatusReport(self.axes)
        self._parsed: Parsed | None = None  # the line in flight (PARSING, BLOCKED)
        self._taken_at = -math.inf
        self._report_at: float | None = None
        self._rx = RxBuffer(self.settings)
        self._realtime: collections.deque[tuple[float, bytes]] = collections.deque(
            maxlen=LOG_LENGTH
        )
        #: When the machine last moved, or None (machine time).
        self.last_moving: float | None = None
        #: When the run began: the first jog accepted (machine time), or None.
        self.run_started: float | None = None
        self._alarm_fired = False
        self._lines_answered = 0
        self._out = bytearray(self.settings.boot_noise)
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
            else:
                self._rx.put(byte)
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
        if self._sys.phase in (PARSING, DELAY, RESTART):
            times.append(self._sys.due)
        if self._report_at is not None and self._sys.looping:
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
        if self.state != "Alarm" and self._sys.looping:
            self._alarm_now(code)

    def reset_button(self) -> None:
        """The device resets on its own (its reset button, a brown-out): as a soft reset, with
        ALARM:3 if it was moving."""
        self._soft_reset()

    # What can be seen of it.
    @property
    def state(self) -> str:
        """Idle, Run, Jog, Hold or Alarm."""
        return self._sys.name

    @property
    def position(self) -> list[float]:
        """The machine position now, one value per axis (mm; degrees on the pan)."""
        return list(self._planner.position)

    @property
    def speed(self) -> float:
        """Speed along the current move, units per second."""
        return self._planner.speed

    @property
    def hold(self) -> bool:
        """Whether a feed hold is in effect (state Hold)."""
        return self.state == "Hold"

    @property
    def moving(self) -> bool:
        """Whether the machine is moving or has motion queued."""
        return self._planner.moving

    @property
    def planner_free(self) -> int:
        return self._planner.free

    @property
    def rx_free(self) -> int:
        return self._rx.free

    @property
    def overflows(self) -> int:
        """Bytes lost because the RX buffer was full."""
        return self._rx.overflows

    @property
    def deaf(self) -> bool:
        """Whether the deaf_on_repeated_cancel fault has struck (until a cycle start or a soft
        reset)."""
        return self._sys.deaf

    @property
    def deafened(self) -> int:
        """Times the deaf_on_repeated_cancel fault has struck since power-up: the device's own
        word, which a host cannot tell from an answer that came late."""
        return self._sys.deafened

    @property
    def lines(self) -> list[str]:
        """The newest ``LOG_LENGTH`` lines received (as they completed in the RX buffer,
        stripped, upper case), oldest first, whether or not they were run."""
        return list(self._rx.lines)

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
        sys = self._sys
        due_now = self.now >= sys.due
        if sys.phase == DELAY and due_now:
            self._end_delay()
            return True
        if sys.phase == RESTART and due_now:
            self._restart()
            return True
        if sys.phase == PARSING and due_now:
            self._deliver()
            return True
        if sys.phase == BLOCKED and self._try_plan():
            return True
        if self._report_at is not None and self.now >= self._report_at and sys.looping:
            self._report_at = None
            self._reply(self._status(refresh=True))
            return True
        if sys.auto_cycle_start(queued=bool(self._planner.blocks)):
            return True
        if sys.phase != READY or sys.suspended:
            return False
        line = self._rx.read_line()
        if line is None:
            return False
        self._take(*line)
        return True

    def _fault_alarm_time(self) -> float | None:
        f = self.faults
        if f.alarm is None or self._alarm_fired or self.run_started is None:
            return None
        return self.run_started + f.alarm_after

    def _take(self, line: str, overflow: bool) -> None:
        self._taken_at = self.now
        self._parsed = self._parse(line, overflow)
        self._sys.phase, self._sys.due = PARSING, self.now + self._draw(self.settings.line_time)

    def _parse(self, line: str, overflow: bool) -> Parsed:
        """What a line taken up now comes to (protocol_main_loop's dispatch)."""
        f = self.faults
        answered = self._lines_answered
        self._lines_answered += 1
        if f.error is not None and answered >= f.error_after:
            return error(f.error)
        if overflow:
            return error(11)
        if not line:
            return Parsed()  # an empty line is answered ok, "for syncing purposes"
        if line[0] == "$":
            return self._parser.system(line, self.state)
        if self.state in ("Alarm", "Jog"):
            return error(9)
        return self._parser.gcode(line)

    def _deliver(self) -> None:
        """The parsed line's time has come: its effect and output, then its answer, or its
        motion to the planner (mc_line)."""
        parsed = self._parsed
        if parsed.effect == "unlock":
            self._sys.name = "Idle"
        elif parsed.effect == "home":
            self._home()
        for text in parsed.output:
            self._reply(text)
        if parsed.motion is None:
            self._reply(parsed.answer)
            self._parsed, self._sys.phase = None, READY
            return
        self._sys.phase = BLOCKED
        motion, s = parsed.motion, self.settings
        beyond = not motion.jog and s.soft_limits and s.beyond_travel(motion.target)
        if beyond and self._sys.soft_limit_hit(self.now):
            self._alarm_now(2)

    def _try_plan(self) -> bool:
        """Plan the blocked motion line if the planner has room and nothing suspends the main
        loop; then answer it. Whether it was planned."""
        if self._sys.suspended or self._sys.soft_limit or self._planner.free <= 0:
            return False
        motion = self._parsed.motion
        queued = self._planner.plan(motion.target, motion.feed)
        self._parser.sync_position(motion.target)
        if motion.jog:
            if queued:
                self._sys.start_jog(max(self._taken_at, self.now - self.settings.plan_time))
            if self.run_started is None:
                self.run_started = self.now
        self._reply(self._parsed.answer)
        self._parsed, self._sys.phase = None, READY
        return True

    def _home(self) -> None:
        """A homing cycle, done at once: every axis at 0, Idle, the startup blocks."""
        self._planner.home()
        self._halt()
        self._sys.name = "Idle"
        self._run_startup()

    def _run_startup(self) -> None:
        for block in filter(None, self._parser.startup):
            parsed = self._parser.gcode(block)
            if parsed.motion is not None:
                self._planner.plan(parsed.motion.target, parsed.motion.feed)
                self._parser.sync_position(parsed.motion.target)
            self._reply(f">{block}:{parsed.answer}")

    # Motion, and the machine coming to rest.
    def _move(self, dt: float) -> float:
        """Move along the queued blocks for up to ``dt`` seconds (Planner.move), braking to a
        stop on a feed hold or jog cancel. Returns the time used: less than ``dt`` when a block
        ended or the machine stopped, so that what waits on that (a line for room in the
        planner, the end of a cancel) happens at that moment."""
        planner, sys = self._planner, self._sys
        if not (sys.moving and planner.moving):
            return dt
        if not planner.blocks:
            self._stopped(self.now, dry=True)
            return 0.0
        self.last_moving = self.now
        prepared = sys.hold_at + self.settings.hold_latency - self.now
        used = planner.move(dt, prepared if sys.holding else None)
        self.last_moving = self.now + used
        if planner.speed == 0 and (sys.holding or not planner.blocks):
            self._stopped(self.now + used, dry=not planner.blocks)
        return used

    def _stopped(self, when: float, *, dry: bool) -> None:
        """The machine has come to rest: the end of a jog cancel, a completed feed hold, or the
        planner run dry (EXEC_CYCLE_STOP)."""
        self._planner.stop()
        rest = self._sys.came_to_rest(when, dry=dry)
        if rest == "cancelled":
            self._halt()  # the planner flushed, parser and planner synced to where it stopped
        elif rest == "soft limit":
            self._alarm_now(2)

    def _halt(self) -> None:
        """Stop at once and forget the planner (a reset, an alarm, the end of a jog cancel):
        the position rounded to whole steps, as the steppers hold it, the parser's synced to
        it."""
        self._planner.halt()
        self._sys.halted()
        self._parser.sync_position(self._planner.position)

    # Real-time commands, as the serial ISR and protocol_exec_rt_system act on them.
    def _realtime_command(self, byte: int) -> None:
        self._realtime.append((self.now, bytes([byte])))
        if byte == STATUS_QUERY[0]:
            if self._report_at is None:  # several ? before one report give one report
                self._report_at = self.now + self._draw(self.settings.report_time)
        elif byte == SOFT_RESET[0]:
            self._soft_reset()
        elif not self._sys.looping:
            return  # the main loop is not running; a reset clears the flags
        elif byte == JOG_CANCEL[0]:
            self._sys.jog_cancel(self.now, deaf_fault=self.faults.deaf_on_repeated_cancel)
        elif byte == FEED_HOLD[0]:
            self._sys.feed_hold(self.now)
        elif byte == CYCLE_START[0]:
            self._sys.cycle_start(queued=bool(self._planner.blocks))

    # Alarms and resets.
    def _soft_reset(self) -> None:
        """0x18: mc_reset at once (ALARM:3 if moving), the restart when the main loop sees it."""
        if self._sys.soft_reset(self.now + self.settings.reset_time):
            self._alarm_now(3)

    def _alarm_now(self, code: int) -> None:
        """Stop at once, enter Alarm, print ALARM:code and stop the main loop for the delay."""
        self._parsed = None
        self._halt()
        self._sys.alarm(code, self.now + self.settings.alarm_delay)
        self._reply(f"ALARM:{code}")

    def _end_delay(self) -> None:
        """An alarm's delay over: the wait for 0x18, the restart, or lines again (the line that
        was in flight answered ok)."""
        phase = self._sys.end_delay()
        if phase == CRITICAL:
            self._reply("[MSG:Reset to continue]")
        elif phase == RESTART:
            self._restart()
        elif self._sys.answer_aborted():
            self._reply("ok")

    def _restart(self) -> None:
        """GRBL's main() after a reset: the line in flight returns ok, the RX buffer, planner and
        parser modes are cleared (the position is kept), then the banner."""
        if self._sys.answer_aborted():
            self._reply("ok")
        self._parsed = None
        self._halt()
        self._rx.clear()
        self._report_at = None
        self._parser.reset()
        self._reports.reset()
        self._sys.reset()
        self._power_on()

    def _power_on(self) -> None:
        """The banner, then the unlock message when locked, else the startup blocks."""
        self._out += BANNERS[self.axes]
        if self.state == "Alarm":
            self._reply(UNLOCK_MESSAGE)
        else:
            self._run_startup()

    # Output.
    def _reply(self, text: str) -> None:
        self._out += text.encode("ascii") + b"\r\n"

    def _status(self, *, refresh: bool) -> str:
        """A status report as 1.1h's report_realtime_status builds it; with ``refresh`` the
        WCO: and Ov: fields come every so often, as on the wire."""
        planner, sys = self._planner, self._sys
        return self._reports.build(
            state=sys.name,
            hold_complete=sys.hold_complete,
            mask=int(self._parser.numbers[10]),
            position=planner.steps(planner.position),
            planner_free=planner.free,
            rx_free=self.rx_free,
            speed=planner.speed,
            refresh=refresh,
        )

    def _draw(self, bounds: tuple[float, float]) -> float:
        low, high = bounds
        return low if high == low else self._random.uniform(low, high)
