"""An emulated GRBL 1.1 gantry on a pseudo-terminal, written from the protocol description
(GANTRY.md): a client opens ``emulator.port`` with pyserial exactly as it would a real device.

What it does: the banner after start and after a soft reset; one ``ok`` or ``error:N`` per line;
real-time bytes (``?`` status, ``!`` feed hold, ``~`` resume, 0x18 soft reset, 0x85 jog cancel);
``$J=G91 ...`` incremental jogs queued in a planner of limited blocks and executed with a maximum
rate and an acceleration per axis, on a 10 ms tick; soft limits (a jog beyond travel is
``error:15``, a G0/G1 move beyond it ``ALARM:2``); alarms that lock motion (``error:9``) until
``$X`` or ``$H``; homing; and a receive buffer of realistic size that loses what overflows it.

Faults can be injected (:class:`Faults`, each switchable while it runs): bytes dropped or garbled
on the link, latency added to everything the device sends, error:N answers, an alarm mid-run and
the port vanishing. "Mid-run" times count from the first jog the device accepts.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import os
import random
import re
import select
import threading
import time
import tty

from hal.gantry.protocol import (
    ALARMS,
    CYCLE_START,
    ERRORS,
    FEED_HOLD,
    JOG_CANCEL,
    RX_BUFFER_GRBL,
    SOFT_RESET,
    STATUS_QUERY,
)

BANNER = b"Grbl 1.1h ['$' for help]\r\n"
AXES = "XYZA"
TICK = 0.01
PLANNER_BLOCKS = 15
_REALTIME = (STATUS_QUERY, FEED_HOLD, CYCLE_START, SOFT_RESET, JOG_CANCEL)
#: How many of the newest received lines, and of the newest real-time bytes, the emulator keeps
#: for inspection (``lines``, ``realtime``): about four minutes of a transfer's jogs (four lines
#: per 0.1 s control timestep), while an emulator left running for days holds under 2 MB of them.
LOG_LENGTH = 10_000


@dataclasses.dataclass
class MachineSettings:
    """The $-settings the emulator honours: travel (mm, degrees for A), rates, accelerations."""

    max_travel: tuple[float, float, float, float] = (400.0, 400.0, 100.0, 1e9)
    max_rate: tuple[float, float, float, float] = (6000.0, 6000.0, 1000.0, 36000.0)
    """Per axis, units per minute."""
    acceleration: tuple[float, float, float, float] = (1500.0, 1500.0, 200.0, 30000.0)
    """Per axis, units per second squared."""
    rx_buffer: int = RX_BUFFER_GRBL
    soft_limits: bool = True
    homing: bool = True
    """$22: homing cycle enabled."""
    startup_blocks: tuple[str, ...] = ()
    """$N0, $N1: G-code blocks run after every reset, each echoed as ``>block:ok``."""
    boot_noise: bytes = b""
    """What the board prints at power-up before GRBL starts (an ESP32's boot log, say)."""
    start: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """Machine position at power-up (where the operator left the head)."""


@dataclasses.dataclass
class Faults:
    """Faults to inject; change the fields of ``emulator.faults`` at any time."""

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


class GrblEmulator:
    """A GRBL device on a pseudo-terminal, running in a thread until :meth:`close`.

    Args:
      settings: travel, rates and buffer size.
      start_alarmed: start in Alarm state, as a device with homing enabled does after power-up.
    """

    def __init__(
        self,
        settings: MachineSettings | None = None,
        *,
        start_alarmed: bool = False,
        faults: Faults | None = None,
        seed: int = 0,
    ) -> None:
        self.settings = settings or MachineSettings()
        self.faults = faults or Faults()
        self.faults.check()
        self._random = random.Random(seed)
        self._master, slave = os.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self._lock = threading.Lock()
        self.position = list(self.settings.start)
        self._velocity = [0.0, 0.0, 0.0, 0.0]
        self._speed = 0.0
        self._cancelling = False
        self._blocks: list[tuple[list[float], float]] = []  # (target, feed per minute)
        self.state = "Alarm" if start_alarmed else "Idle"
        self.hold = False
        self._rx = bytearray()
        self.overflows = 0
        self._lines: collections.deque[str] = collections.deque(maxlen=LOG_LENGTH)
        self._realtime: collections.deque[tuple[float, bytes]] = collections.deque(
            maxlen=LOG_LENGTH
        )
        #: When the machine last moved (time.monotonic()), or None.
        self.last_moving: float | None = None
        #: When the run began: the first jog accepted.
        self.run_started: float | None = None
        self.vanished = False
        self._alarm_raised = False
        self._absolute = True  # G90, the power-up distance mode
        self._lines_answered = 0
        self._outbox: list[tuple[float, bytes]] = []
        self._running = True
        self._thread = threading.Thread(target=self._run, name="grbl-emulator", daemon=True)
        self._write(self.settings.boot_noise)
        self._banner()
        self._flush(time.monotonic())
        self._thread.start()

    def close(self) -> None:
        """Stop the device and close the terminal."""
        self._running = False
        self._thread.join(timeout=2)
        self._close_fds()

    def vanish(self) -> None:
        """The port disappears (a USB cable pulled): the terminal closes under the client, and
        the machine runs out what its planner holds, as a real controller left alone would."""
        with self._lock:
            self.vanished = True
            self._close_fds()

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._master = self._slave = -1

    def alarm(self, code: int) -> None:
        """Raise ALARM:N now (a limit switch, an e-stop...): motion stops and locks."""
        with self._lock:
            self._alarm(code)

    def reset_button(self) -> None:
        """The device resets on its own (its reset button, a brown-out): the banner, and
        ALARM:3 if it was moving."""
        with self._lock:
            self._soft_reset()

    @property
    def lines(self) -> list[str]:
        """The newest ``LOG_LENGTH`` lines received (stripped, upper case), oldest first.

        A copy taken under the device's lock: the device appends as it runs, and a deque
        iterated while it grows raises RuntimeError.
        """
        with self._lock:
            return list(self._lines)

    @property
    def realtime(self) -> list[tuple[float, bytes]]:
        """(time.monotonic(), byte) of the newest ``LOG_LENGTH`` real-time bytes received,
        oldest first; a copy, as ``lines``."""
        with self._lock:
            return list(self._realtime)

    @property
    def moving(self) -> bool:
        """Whether the machine is moving or has motion queued."""
        with self._lock:
            return bool(self._blocks) or any(self._velocity)

    def __enter__(self) -> GrblEmulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # The device's loop: read bytes, act on real-time ones, parse lines, move.
    def _run(self) -> None:
        last = time.monotonic()
        while self._running:
            if self.vanished:
                ready = []
                time.sleep(TICK)
            else:
                try:
                    ready, _, _ = select.select([self._master], [], [], TICK / 2)
                except (OSError, ValueError):
                    ready = []
                    time.sleep(TICK)
            if ready:
                try:
                    data = os.read(self._master, 4096)
                except OSError:
                    data = b""
                self._receive(self._lossy(data))
            now = time.monotonic()
            if now - last >= TICK:
                with self._lock:
                    self._move(now - last)
                    if self._blocks or any(self._velocity):
                        self.last_moving = now
                    self._inject(now)
                    self._parse_lines()
                last = now
            with self._lock:
                self._flush(now)

    def _lossy(self, data: bytes) -> bytes:
        if not self.faults.drop:
            return data
        return bytes(b for b in data if self._random.random() >= self.faults.drop)

    def _inject(self, now: float) -> None:
        """Time-triggered faults, counted from the first jog."""
        f = self.faults
        if self.run_started is None:
            return
        into = now - self.run_started
        if f.alarm is not None and not self._alarm_raised and into >= f.alarm_after:
            self._alarm_raised = True
            self._alarm(f.alarm)
        if f.vanish_after is not None and not self.vanished and into >= f.vanish_after:
            self.vanished = True
            self._close_fds()

    def _alarm(self, code: int) -> None:
        """Enter Alarm: motion stops at once (a hard stop, as on a limit switch)."""
        self._blocks.clear()
        self._velocity = [0.0] * 4
        self._speed = 0.0
        self.hold = False
        self.state = "Alarm"
        self._reply(f"ALARM:{code}")

    def _write(self, data: bytes) -> None:
        """Queue bytes to send, after the injected latency."""
        self._outbox.append((time.monotonic() + self.faults.latency, data))

    def _flush(self, now: float) -> None:
        due = [data for when, data in self._outbox if when <= now]
        if not due or self.vanished:
            return
        self._outbox = [(when, data) for when, data in self._outbox if when > now]
        data = b"".join(due)
        f = self.faults
        if f.drop or f.garble:
            out = bytearray()
            for byte in data:
                if self._random.random() < f.drop:
                    continue
                if self._random.random() < f.garble:
                    byte = self._random.randrange(32, 127)
                out.append(byte)
            data = bytes(out)
        with contextlib.suppress(OSError):  # a real device's bytes go nowhere too
            os.write(self._master, data)

    def _reply(self, text: str) -> None:
        self._write(text.encode("ascii") + b"\r\n")

    def _receive(self, data: bytes) -> None:
        with self._lock:
            for byte in data:
                b = bytes([byte])
                if b in _REALTIME:
                    self._realtime.append((time.monotonic(), b))
                if b == STATUS_QUERY:
                    self._write(self.status_report().encode("ascii") + b"\r\n")
                elif b == FEED_HOLD:
                    if self.state == "Jog":  # GRBL 1.1: a feed hold cancels a jog
                        self._cancelling = True
                    else:
                        self.hold = bool(self._blocks) or any(self._velocity)
                elif b == CYCLE_START:
                    self.hold = False
                elif b == SOFT_RESET:
                    self._soft_reset()
                elif b == JOG_CANCEL:
                    if self.state == "Jog":
                        self._cancelling = True  # decelerate to a stop, then flush
                elif len(self._rx) < self.settings.rx_buffer:
                    self._rx += b
                else:
                    self.overflows += 1  # a real GRBL loses it
            self._parse_lines()

    def _soft_reset(self) -> None:
        moving = bool(self._blocks) or any(self._velocity)
        self._blocks.clear()
        self._velocity = [0.0] * 4
        self._speed = 0.0
        self._cancelling = False
        self._rx.clear()
        self.hold = False
        self._absolute = True
        if moving:  # GRBL reports the alarm, then restarts with its banner
            self.state = "Alarm"
            self._reply("ALARM:3")
        elif self.state != "Alarm":
            self.state = "Idle"
        self._banner()

    def _banner(self) -> None:
        """What GRBL prints as it starts: the banner, the unlock hint when locked, and the echo
        of its startup blocks (which it runs only when not locked)."""
        self._write(BANNER)
        if self.state == "Alarm":
            self._reply("[MSG:'$H'|'$X' to unlock]")
            return
        for block in self.settings.startup_blocks:
            self._reply(f">{block}:ok")

    def _parse_lines(self) -> None:
        while b"\n" in self._rx and len(self._blocks) < PLANNER_BLOCKS:
            raw, _, rest = bytes(self._rx).partition(b"\n")
            self._rx = bytearray(rest)
            line = raw.decode("ascii", "replace").strip().upper()
            if not line:
                continue
            self._lines.append(line)
            f = self.faults
            if f.error is not None and self._lines_answered >= f.error_after:
                answer = f"error:{f.error}"
            else:
                answer = self._execute(line)
            self._lines_answered += 1
            self._reply(answer)

    def _execute(self, line: str) -> str:
        """The answer to one line: ok or error:N (and any side effect)."""
        if line == "$X":
            if self.state == "Alarm":
                self.state = "Idle"
                self._reply("[MSG:Caution: Unlocked]")
            return "ok"
        if line == "$H":
            if not self.settings.homing:
                return "error:5"
            self.position = [0.0, 0.0, 0.0, 0.0]
            self.state = "Idle"
            return "ok"
        if line == "$$":
            s = self.settings
            for i in range(len(AXES)):
                self._reply(f"${110 + i}={s.max_rate[i]:.3f}")
                self._reply(f"${130 + i}={s.max_travel[i]:.3f}")
            return "ok"
        if line == "$G":
            mode = "G90" if self._absolute else "G91"
            self._reply(f"[GC:G0 G54 G17 G21 {mode} G94 M5 M9 T0 F0 S0]")
            return "ok"
        if line == "$I":
            self._reply("[VER:1.1h.20190825:sagabot emulator]")
            self._reply(f"[OPT:V,{PLANNER_BLOCKS},{self.settings.rx_buffer}]")
            return "ok"
        if line.startswith("$J="):
            return self._jog(line[3:])
        if re.match(r"^\$\d+=", line):
            return self._setting(line[1:])
        if line.startswith("$"):
            return "error:3"
        if line in ("G90", "G91"):
            self._absolute = line == "G90"
            return "ok"
        if line in ("G21", "G94", "G54", "G17"):
            return "ok"
        if re.match(r"^G[01]\b", line):
            return self._move_to(line)
        return "error:20"

    def _setting(self, text: str) -> str:
        """$N=value: the settings the emulator honours; others are accepted and kept."""
        key, _, value = text.partition("=")
        try:
            number = float(value)
        except ValueError:
            return "error:2"
        n, s = int(key), self.settings
        axis = n % 10
        if n == 20:
            s.soft_limits = bool(number)
        elif n == 22:
            s.homing = bool(number)
        elif 110 <= n <= 113:
            s.max_rate = _replaced(s.max_rate, axis, number)
        elif 120 <= n <= 123:
            s.acceleration = _replaced(s.acceleration, axis, number)
        elif 130 <= n <= 133:
            s.max_travel = _replaced(s.max_travel, axis, number)
        return "ok"

    def _words(self, text: str) -> dict[str, float] | None:
        words = re.findall(r"([A-Z])(-?\d*\.?\d+)", text.replace(" ", ""))
        if "".join(f"{k}{v}" for k, v in words) != text.replace(" ", ""):
            return None
        return {k: float(v) for k, v in words}

    def _jog(self, text: str) -> str:
        """$J=[G90|G91|G53] axis words F..: incremental (G91) or absolute (G90, or G53 machine
        coordinates; this emulator has no work offsets), the modal mode when none is given."""
        if self.state == "Alarm":
            return "error:9"
        if self.state not in ("Idle", "Jog"):
            return "error:8"
        absolute = self._absolute
        mode = re.match(r"^(G90|G91|G53)", text.replace(" ", ""))
        if mode:
            absolute = mode.group(1) != "G91"
            text = text.replace(" ", "")[len(mode.group(1)) :]
        words = self._words(text)
        if words is None or set(words) - set(AXES) - {"F"}:
            return "error:16"
        if "F" not in words:
            return "error:22"
        if words["F"] <= 0:
            return "error:16"
        base = self._blocks[-1][0] if self._blocks else self.position
        target = [
            words.get(axis, base[i]) if absolute else base[i] + words.get(axis, 0.0)
            for i, axis in enumerate(AXES)
        ]
        if self.settings.soft_limits and not self._within_travel(target):
            return "error:15"
        self._blocks.append((target, words["F"]))
        self.state = "Jog"
        if self.run_started is None:
            self.run_started = time.monotonic()
        return "ok"

    def _move_to(self, line: str) -> str:
        if self.state == "Alarm":
            return "error:9"
        words = self._words(line[2:])
        if words is None:
            return "error:20"
        target = [words.get(axis, self.position[i]) for i, axis in enumerate(AXES)]
        if self.settings.soft_limits and not self._within_travel(target):
            self._alarm(2)
            return "ok"
        self._blocks.append((target, words.get("F", self.settings.max_rate[0])))
        self.state = "Run"
        return "ok"

    def _within_travel(self, target: list[float]) -> bool:
        return all(0.0 <= target[i] <= self.settings.max_travel[i] for i in range(3))

    def _move(self, dt: float) -> None:
        """Advance along the queued blocks for ``dt`` seconds, at each block's feed within the
        axes' maximum rates and accelerations; a block that ends within the tick hands the rest
        of the tick, and its speed, to the next one (the planner's blending of short jogs)."""
        s = self.settings
        left = dt
        while left > 1e-9:
            if not self._blocks:
                self._speed = 0.0
                self._velocity = [0.0] * 4
                if self.state in ("Jog", "Run"):
                    self.state = "Idle"
                return
            target, feed = self._blocks[0]
            remaining = [t - p for t, p in zip(target, self.position, strict=True)]
            # As GRBL's planner: the feed is along the move in all its axes (grblHAL counts a
            # rotary axis's degrees as length), lowered so that no axis exceeds its limits.
            distance = sum(d * d for d in remaining) ** 0.5
            if distance < 1e-6:
                self._blocks.pop(0)
                continue
            u = [d / distance for d in remaining]
            moving = [i for i in range(4) if abs(u[i]) > 1e-12]
            rate = min([feed / 60.0] + [s.max_rate[i] / 60.0 / abs(u[i]) for i in moving])
            accel = min(s.acceleration[i] / abs(u[i]) for i in moving)
            wanted = 0.0 if self.hold or self._cancelling else rate
            self._speed += max(-accel * left, min(accel * left, wanted - self._speed))
            self._velocity = [self._speed * v for v in u]
            if self._speed <= 0.0:
                self._speed = 0.0
                if self._cancelling:  # stopped: the jog is cancelled, the planner flushed
                    self._cancelling = False
                    self._blocks.clear()
                    continue
                return
            used = min(left, distance / self._speed)
            advance = min(distance, self._speed * used)
            for i in range(4):
                self.position[i] += u[i] * advance
            if advance >= distance - 1e-9:
                self.position[:] = list(target)
                self._blocks.pop(0)
            left -= used

    def status_report(self) -> str:
        """The report ``?`` gets: state, machine position, planner and RX space, feed."""
        state = "Hold:0" if self.hold and self.state in ("Jog", "Run") else self.state
        mpos = ",".join(f"{v:.3f}" for v in self.position)
        free = PLANNER_BLOCKS - len(self._blocks)
        rx_free = self.settings.rx_buffer - len(self._rx)
        speed = sum(v * v for v in self._velocity[:3]) ** 0.5 * 60.0
        return f"<{state}|MPos:{mpos}|Bf:{free},{rx_free}|FS:{speed:.0f},0>"


def _replaced(values: tuple[float, ...], index: int, value: float) -> tuple[float, ...]:
    return tuple(value if i == index else v for i, v in enumerate(values))
