"""What the emulated GRBL makes of a line (``Parser``), as 1.1h's gcode.c and jog.c check
G-code blocks and ``$J=`` jogs and system.c's system_execute_line the other ``$`` commands, over
the parser's modal state and position and the $-settings store (settings.c). A line comes to a
``Parsed``: what to print, its answer, the motion to plan and what the machine is to do (an
``Effect``); the parser changes nothing outside itself but the settings it was given
(``$x=``).
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Literal

from sagabot.hal.emulator.reports import HELP, build_info, settings_lines
from sagabot.hal.emulator.settings import AXIS_SETTINGS, GLOBAL_SETTINGS, MachineSettings

#: What a line makes the machine do besides print and move: $X unlocks, $H homes.
Effect = Literal["unlock", "home"]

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


@dataclasses.dataclass(frozen=True)
class Motion:
    """A parsed motion line to plan: target (machine units), feed (units/min), a jog or G-code."""

    target: tuple[float, ...]
    feed: float
    jog: bool


@dataclasses.dataclass
class Parsed:
    """What a parsed line comes to: at its answer time ``effect`` is done, ``output`` is printed,
    then ``answer`` follows, or ``motion`` goes to the planner first (ok once it is planned)."""

    answer: str = "ok"
    output: list[str] = dataclasses.field(default_factory=list)
    motion: Motion | None = None
    effect: Effect | None = None


def error(code: int) -> Parsed:
    """A line answered error:code."""
    return Parsed(answer=f"error:{code}")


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


class Parser:
    """GRBL's line parsing over its own state: the modal state (G90/G91, G20/G21, G0/G1, F),
    the parser's position (gc_state.position, machine units) and the $-settings store.

    Args:
      settings: the machine's settings, which ``$x=`` changes (shared with the machine).
    """

    def __init__(self, settings: MachineSettings) -> None:
        self.settings = settings
        self.axes = settings.axes
        self.position = list(settings.start)
        self.reset()
        s = settings
        #: The global $-settings as stored, by number ($10 the report mask...).
        self.numbers: dict[int, float] = dict(GLOBAL_SETTINGS)
        self.numbers.update(
            {10: s.report_mask, 11: s.junction_deviation, 20: int(s.soft_limits), 22: int(s.homing)}
        )
        #: $N0, $N1 (more if the settings give more): stored as GRBL reads them.
        self.startup = [*(b.replace(" ", "").upper() for b in s.startup_blocks), "", ""]
        self.startup = self.startup[: max(2, len(s.startup_blocks))]

    def reset(self) -> None:
        """gc_init after a reset: the modal state as at power-up (the position is kept)."""
        self._absolute, self._inches, self._motion_mode, self._feed = True, False, 0, 0.0

    def sync_position(self, position: list[float] | tuple[float, ...]) -> None:
        """The parser's position from now on: a motion's target once it is planned, or where
        the machine stands after it stopped (gc_sync_position)."""
        self.position = list(position)

    def system(self, line: str, state: str) -> Parsed:
        """A $ line (system_execute_line) in machine state ``state``: the state is checked before
        anything else."""
        if line == "$":
            return Parsed(output=[HELP])
        key = line[1]
        if key == "J":
            if state not in ("Idle", "Jog"):
                return error(8)
            if line[2:3] != "=":
                return error(3)
            return self._jog(line[3:])
        if key in "$GCX":
            if len(line) != 2:
                return error(3)
            if key == "$":
                if state in ("Run", "Hold"):
                    return error(8)
                return Parsed(output=settings_lines(self.numbers, self.settings))
            if key == "G":
                return Parsed(output=[self._modes()])
            if key == "X":
                if state != "Alarm":
                    return Parsed()
                return Parsed(output=["[MSG:Caution: Unlocked]"], effect="unlock")
            return error(3)  # $C: check mode is not emulated
        if state not in ("Idle", "Alarm"):
            return error(8)
        if line == "$#":
            zeros = ",".join(["0.000"] * len(self.axes))
            names = ("G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30", "G92")
            return Parsed(
                output=[f"[{name}:{zeros}]" for name in names] + ["[TLO:0.000]", f"[PRB:{zeros}:0]"]
            )
        if line == "$H":
            if not self.settings.homing:
                return error(5)
            return Parsed(effect="home")
        if line == "$I":
            return Parsed(output=build_info(self.settings))
        if line == "$N":
            return Parsed(output=[f"$N{i}={b}" for i, b in enumerate(self.startup)])
        startup = re.fullmatch(r"\$N(\d)=(.*)", line)
        if startup and int(startup.group(1)) < len(self.startup):
            self.startup[int(startup.group(1))] = startup.group(2)
            return Parsed()
        if re.match(r"^\$\d", line):
            return self._setting(line[1:])
        return error(3)

    def _setting(self, text: str) -> Parsed:
        """$N=value: the settings the emulator acts on change it; the others are kept."""
        match = re.fullmatch(r"(\d+)=(.*)", text)
        if match is None:
            return error(3)
        key = int(match.group(1))
        value = _NUMBER.fullmatch(match.group(2))
        if value is None:
            return error(2)
        number = float(value.group())
        if number < 0:
            return error(4)
        n, s = len(self.axes), self.settings
        base, axis = key - key % 10, key % 10
        if base in AXIS_SETTINGS and axis < n:
            if number == 0 and base != 130:
                return error(4)  # the emulator divides by these
            values = list(getattr(s, AXIS_SETTINGS[base]))
            values[axis] = number
            setattr(s, AXIS_SETTINGS[base], tuple(values))
        elif key in self.numbers:
            self.numbers[key] = number
            s.report_mask, s.junction_deviation = int(self.numbers[10]), self.numbers[11]
            s.soft_limits, s.homing = bool(self.numbers[20]), bool(self.numbers[22])
        else:
            return error(3)
        return Parsed()

    def _modes(self) -> str:
        """The line ``$G`` prints (report_gcode_modes)."""
        distance = "G90" if self._absolute else "G91"
        units = "G20" if self._inches else "G21"
        feed = f"F{self._feed:.0f}"
        return f"[GC:G{self._motion_mode} G54 G17 {units} {distance} G94 M5 M9 T0 {feed} S0]"

    def _jog(self, text: str) -> Parsed:
        """$J=...: jog words as 1.1h's gcode.c checks them, then jog_execute's soft limits."""
        words = _words(text)
        if isinstance(words, int):
            return error(words)
        absolute, inches, machine = self._absolute, self._inches, False
        values: dict[str, float] = {}
        groups: set[str] = set()
        not_jog = False
        for letter, value in words:
            if letter == "G":
                code = int(value)
                if code != value or code not in _G_KNOWN:
                    return error(20)
                group = _G_GROUPS.get(code, f"G{code}")
                if group in groups:
                    return error(21)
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
                    return error(20)
                not_jog = True
            elif letter in self.axes or letter in _VALUE_LETTERS:
                if refused := _take_value(values, letter, value):
                    return error(refused)
            else:
                return error(20)  # a letter 1.1h does not know (A on a 3-axis GRBL)
        if "F" not in values:
            return error(22)
        axis_words = [a for a in self.axes if a in values]
        if axis_words and values["F"] == 0:
            return error(22)
        if set(values) - set(self.axes) - {"F", "N"}:
            return error(36)
        if not_jog:
            return error(16)
        if not axis_words:
            return Parsed()  # nothing to move (1.1h's own code would target machine zero)
        scale = 25.4 if inches else 1.0
        target = self._target(values, scale, absolute or machine)
        if self.settings.soft_limits and self.settings.beyond_travel(target):
            return error(15)
        return Parsed(motion=Motion(tuple(target), values["F"] * scale, jog=True))

    def gcode(self, line: str) -> Parsed:
        """A G-code block: the modal words, G0/G1 moves, spindle and coolant words (accepted,
        with nothing to drive); other commands are beyond this emulator (error:20)."""
        words = _words(line)
        if isinstance(words, int):
            return error(words)
        absolute, inches, mode, machine = self._absolute, self._inches, self._motion_mode, False
        values: dict[str, float] = {}
        groups: set[str] = set()
        for letter, value in words:
            if letter == "G":
                code = int(value)
                if code != value or code not in _G_RUN:
                    return error(20)
                group = _G_GROUPS[code]
                if group in groups:
                    return error(21)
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
                    return error(20)
            elif letter in self.axes or letter in _VALUE_LETTERS:
                if refused := _take_value(values, letter, value):
                    return error(refused)
            else:
                return error(20)
        if set(values) & set("IJKLPR"):
            return error(36)
        scale = 25.4 if inches else 1.0
        feed = values["F"] * scale if "F" in values else self._feed
        axis_words = [a for a in self.axes if a in values]
        if axis_words and mode == 1 and feed == 0:
            return error(22)
        self._absolute, self._inches, self._motion_mode, self._feed = absolute, inches, mode, feed
        if not axis_words:
            return Parsed()
        target = self._target(values, scale, absolute or machine)
        return Parsed(motion=Motion(tuple(target), math.inf if mode == 0 else feed, jog=False))

    def _target(self, values: dict[str, float], scale: float, absolute: bool) -> list[float]:
        """Machine target of a block's axis words (no work offsets: G54 is zero)."""
        target = list(self.position)
        for i, a in enumerate(self.axes):
            if a in values:
                target[i] = values[a] * scale if absolute else target[i] + values[a] * scale
        return target
