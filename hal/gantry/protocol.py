"""The GRBL 1.1 / grblHAL serial protocol, as a client needs it: what each line from the device
means, status reports, the meanings of error and alarm codes, jog commands, and character
counting. Pure functions and small classes with no I/O, so that the gantry backend and the
emulator share them and tests can pin them on real report strings.

See docs/guides/gantry-internals.md for the protocol facts this builds on.
"""

from __future__ import annotations

import dataclasses
import math
import re

#: The serial baud rate of GRBL 1.1 and grblHAL out of the box.
BAUD = 115200
#: Receive buffer of classic GRBL and of grblHAL, bytes.
RX_BUFFER_GRBL = 128
RX_BUFFER_GRBLHAL = 1024
# Real-time bytes: acted on at once, never answered with ok.
STATUS_QUERY = b"?"
FEED_HOLD = b"!"
CYCLE_START = b"~"
SOFT_RESET = b"\x18"
JOG_CANCEL = b"\x85"
#: The axes a GRBL-family controller reports, in the order of its status reports' positions.
MACHINE_AXES = "XYZABC"
#: The axes a camera's pan may be on: A, B or C (grblHAL), or Z (a 3-axis GRBL 1.1).
PAN_AXES = ("A", "B", "C", "Z")

STATES = ("Idle", "Run", "Hold", "Jog", "Alarm", "Door", "Check", "Home", "Sleep", "Tool")

#: error:N meanings (GRBL 1.1; grblHAL adds more, reported as unknown here).
ERRORS = {
    1: "expected a command letter",
    2: "bad number format",
    3: "invalid $ statement",
    4: "negative value where a positive one is expected",
    5: "homing is not enabled",
    6: "step pulse time below 3 microseconds",
    7: "EEPROM read failed; settings restored to defaults",
    8: "$ command only valid when Idle",
    9: "G-code locked out during alarm or jog",
    10: "soft limits need homing enabled",
    11: "line longer than the maximum",
    12: "setting exceeds the maximum step rate",
    13: "safety door opened",
    14: "build info or startup line too long",
    15: "jog target exceeds machine travel; jog ignored",
    16: "invalid jog command",
    17: "laser mode needs PWM output",
    20: "unsupported or invalid G-code command",
    21: "more than one command of one modal group in the block",
    22: "feed rate not set",
    23: "command needs an integer value",
    24: "two commands in the block need the axis words",
    25: "word repeated in the block",
    26: "command needs axis words, none given",
    27: "line number out of range",
    28: "command is missing a P or L word",
    29: "unsupported work coordinate system",
    30: "G53 needs G0 or G1 active",
    31: "axis words unused while G80 is active",
    32: "arc without axis words in the selected plane",
    33: "motion target invalid",
    34: "arc radius computation failed",
    35: "arc missing its IJK offset in the selected plane",
    36: "unused words left in the block",
    37: "tool length offset not on the configured axis",
    38: "tool number above the maximum",
}

#: ALARM:N meanings. After any alarm, motion is locked until $X (unlock) or $H (home).
#: Alarms after which GRBL 1.1 answers nothing, not even a status query, until a soft reset
#: (hard and soft limit: protocol.c's critical event).
CRITICAL_ALARMS = frozenset({1, 2})
ALARMS = {
    1: "hard limit triggered; position likely lost, re-home",
    2: "soft limit: motion target exceeds machine travel; position kept",
    3: "reset while moving; position likely lost, re-home",
    4: "probe fail: probe not in the expected initial state",
    5: "probe fail: no contact within the programmed travel",
    6: "homing fail: the homing cycle was reset",
    7: "homing fail: safety door opened during homing",
    8: "homing fail: pull-off did not clear the limit switch",
    9: "homing fail: limit switch not found within the search distance",
    10: "emergency stop (grblHAL)",
    11: "homing required (grblHAL)",
}


def error_meaning(code: int) -> str:
    return ERRORS.get(code, "unknown error code")


def alarm_meaning(code: int) -> str:
    return ALARMS.get(code, "unknown alarm code")


@dataclasses.dataclass(frozen=True)
class Status:
    """A parsed status report.

    Attributes:
      state: one of STATES; substate: the N of Hold:N or Door:N, else None.
      mpos: machine position, one value per reported axis (X, Y, Z[, A, ...]), or None when
        the device reports WPos and no work offset is known yet.
      wpos: work position likewise.
      feed, speed: from FS: or F:.
      planner_free, rx_free: from Bf: (planner blocks and RX bytes free), else None.
      pins: the letters of Pn: (e.g. "XP": X limit and probe).
      fields: every other field as raw text (WCO, Ov, A, Ln, ...).
    """

    state: str
    substate: int | None
    mpos: tuple[float, ...] | None
    wpos: tuple[float, ...] | None
    feed: float | None
    speed: float | None
    planner_free: int | None
    rx_free: int | None
    pins: str
    fields: dict[str, str]


_NUMBERS = re.compile(r"^-?\d+(\.\d*)?(,-?\d+(\.\d*)?)*$")


def _numbers(where: str, text: str) -> tuple[float, ...]:
    if not _NUMBERS.match(text):
        raise ValueError(f"{where} must be comma-separated numbers, got {text!r}")
    return tuple(float(v) for v in text.split(","))


def parse_status(line: str, *, wco: tuple[float, ...] | None = None) -> Status:
    """Parse ``<State|MPos:...|FS:...|...>``; ``wco`` is the last work offset seen (GRBL
    sends WCO only every few reports), used to derive MPos from WPos or WPos from MPos."""
    text = line.strip()
    if not (text.startswith("<") and text.endswith(">")):
        raise ValueError(f"a status report is enclosed in < >, got {line!r}")
    parts = text[1:-1].split("|")
    state, _, sub = parts[0].partition(":")
    if state not in STATES:
        raise ValueError(f"unknown machine state {parts[0]!r} in {line!r}")
    fields: dict[str, str] = {}
    for part in parts[1:]:
        key, sep, value = part.partition(":")
        if not sep:
            raise ValueError(f"status field {part!r} has no ':' in {line!r}")
        fields[key] = value
    mpos = _numbers("MPos", fields.pop("MPos")) if "MPos" in fields else None
    wpos = _numbers("WPos", fields.pop("WPos")) if "WPos" in fields else None
    if "WCO" in fields:
        wco = _numbers("WCO", fields["WCO"])
    if wco is not None and len(wco) == len(mpos or wpos or ()):
        if mpos is None and wpos is not None:
            mpos = tuple(w + o for w, o in zip(wpos, wco, strict=True))
        elif wpos is None and mpos is not None:
            wpos = tuple(m - o for m, o in zip(mpos, wco, strict=True))
    feed = speed = None
    if "FS" in fields:
        feed, speed = _numbers("FS", fields.pop("FS"))[:2]
    elif "F" in fields:
        feed = _numbers("F", fields.pop("F"))[0]
    planner_free = rx_free = None
    if "Bf" in fields:
        planner_free, rx_free = (int(v) for v in _numbers("Bf", fields.pop("Bf"))[:2])
    return Status(
        state=state,
        substate=int(sub) if sub else None,
        mpos=mpos,
        wpos=wpos,
        feed=feed,
        speed=speed,
        planner_free=planner_free,
        rx_free=rx_free,
        pins=fields.pop("Pn", ""),
        fields=fields,
    )


@dataclasses.dataclass(frozen=True)
class Line:
    """One line from the device, classified: kind is "ok", "error", "alarm", "status",
    "banner", "message" ([MSG:...], [GC:...] and other bracketed lines), "startup" (the echo of
    a startup block, ``>G21G90:ok``), "setting" ($N=v) or "other"; code is N for error and
    alarm lines."""

    kind: str
    text: str
    code: int | None = None


@dataclasses.dataclass(frozen=True)
class BuildInfo:
    """What ``$I`` tells: ``[VER:1.1h.20190830:]`` and ``[OPT:V,15,128]`` on GRBL 1.1 (option
    letters, planner blocks, RX buffer bytes); grblHAL adds the axis count and tool count to
    OPT, and ``[AXS:4:XYZA]`` (the axis count and letters).

    Attributes:
      version: the VER field's version (``1.1h.20190830``), or None where there was no VER.
      planner_blocks, rx_buffer: from OPT, or None.
      axes: the axis letters from AXS, or None.
    """

    version: str | None = None
    planner_blocks: int | None = None
    rx_buffer: int | None = None
    axes: str | None = None


def parse_build_info(lines: list[str]) -> BuildInfo:
    """The build information among the message lines a ``$I`` got; ValueError naming the line
    if an OPT or AXS line cannot be read."""
    version = blocks = rx = axes = None
    for line in lines:
        text = line.strip()
        if not (text.startswith("[") and text.endswith("]")):
            continue
        key, _, value = text[1:-1].partition(":")
        if key == "VER":
            version = value.split(":")[0]
        elif key == "OPT":
            parts = value.split(",")
            if len(parts) < 3 or not parts[1].isdigit() or not parts[2].isdigit():
                raise ValueError(
                    f"the $I line {text!r} is not [OPT:letters,planner blocks,RX bytes]"
                )
            blocks, rx = int(parts[1]), int(parts[2])
        elif key == "AXS":
            count, _, letters = value.partition(":")
            if not count.isdigit() or len(letters) != int(count) or not letters.isalpha():
                raise ValueError(f"the $I line {text!r} is not [AXS:count:letters]")
            axes = letters.upper()
    return BuildInfo(version, blocks, rx, axes)


_BANNER = re.compile(r"^Grbl(HAL)? \S+ \[.*\]$", re.IGNORECASE)


def classify(raw: str) -> Line:
    """What a line the device sent means."""
    text = raw.strip()
    if text == "ok":
        return Line("ok", text)
    for prefix, kind in (("error:", "error"), ("ALARM:", "alarm")):
        if text.startswith(prefix):
            number = text[len(prefix) :]
            if not number.isdigit():
                return Line("other", text)
            return Line(kind, text, int(number))
    if text.startswith("<") and text.endswith(">"):
        return Line("status", text)
    if _BANNER.match(text):
        return Line("banner", text)
    if text.startswith("[") and text.endswith("]"):
        return Line("message", text)
    if text.startswith(">") and (text.endswith(":ok") or ":error:" in text):
        return Line("startup", text)  # the echo of a $N startup block as it runs
    if re.match(r"^\$\d+=", text):
        return Line("setting", text)
    return Line("other", text)


def jog_line(dx: float, dy: float, da: float, feed: float, pan_axis: str = "A") -> bytes:
    """An incremental jog ``$J=G91 X.. Y.. A.. F..\\n`` (mm, mm, degrees, mm/min), the pan on
    ``pan_axis`` (A, B, C or Z); zero axes are left out. Values are rounded to 0.001."""
    _check_jog((("dx", dx), ("dy", dy), ("da", da)), feed, pan_axis)
    moves = (("X", dx), ("Y", dy), (pan_axis, da))
    words = [f"{axis}{value:.3f}" for axis, value in moves if round(value, 3) != 0]
    if not words:
        raise ValueError("a jog needs a non-zero move on some axis")
    return ("$J=G91 " + " ".join(words) + f" F{feed:.1f}\n").encode("ascii")


def jog_to(x: float, y: float, a: float, feed: float, pan_axis: str = "A") -> bytes:
    """An absolute jog in machine coordinates ``$J=G53 X.. Y.. A.. F..\n`` (mm, mm, degrees,
    mm/min), the pan on ``pan_axis``, every axis given. Values are rounded to 0.001."""
    _check_jog((("x", x), ("y", y), ("a", a)), feed, pan_axis)
    return f"$J=G53 X{x:.3f} Y{y:.3f} {pan_axis}{a:.3f} F{feed:.1f}\n".encode("ascii")


def _check_jog(moves: tuple[tuple[str, float], ...], feed: float, pan_axis: str) -> None:
    """ValueError naming the first argument of a jog that cannot be sent."""
    for name, value in (*moves, ("feed", feed)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if feed <= 0:
        raise ValueError(f"feed must be > 0 mm/min, got {feed!r}")
    if pan_axis not in PAN_AXES:
        raise ValueError(f"pan_axis must be one of {list(PAN_AXES)}, got {pan_axis!r}")


class CharacterCounter:
    """GRBL's character-counting stream: the bytes of lines sent and not yet answered must stay
    within the device's RX buffer; each ok or error answers the oldest line.

    Args:
      rx_buffer: the device's RX buffer in bytes (128 on GRBL, 1024 on grblHAL).
    """

    def __init__(self, rx_buffer: int = RX_BUFFER_GRBL) -> None:
        if rx_buffer < 2:
            raise ValueError(f"rx_buffer must be >= 2 bytes, got {rx_buffer}")
        self.rx_buffer = rx_buffer
        self._pending: list[int] = []

    @property
    def in_flight(self) -> int:
        """Bytes sent and not yet answered."""
        return sum(self._pending)

    @property
    def lines_in_flight(self) -> int:
        return len(self._pending)

    def fits(self, line: bytes) -> bool:
        """Whether ``line`` may be sent now without overflowing the device's buffer."""
        if len(line) > self.rx_buffer:
            raise ValueError(
                f"a {len(line)}-byte line can never fit a {self.rx_buffer}-byte RX buffer"
            )
        return self.in_flight + len(line) <= self.rx_buffer

    def sent(self, line: bytes) -> None:
        """Record that ``line`` went out (check ``fits`` first)."""
        if not self.fits(line):
            raise RuntimeError(
                f"sending {len(line)} bytes would overflow the RX buffer "
                f"({self.in_flight} of {self.rx_buffer} in flight)"
            )
        self._pending.append(len(line))

    def answered(self) -> None:
        """An ok or error:N arrived: the oldest line is done."""
        if not self._pending:
            raise RuntimeError("an answer arrived with no line in flight: the stream is lost")
        self._pending.pop(0)

    def reset(self) -> None:
        """After a soft reset the device has forgotten every queued line."""
        self._pending.clear()
