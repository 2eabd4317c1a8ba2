"""An emulated GRBL 1.1 gantry on a pseudo-terminal, written from the protocol description
(GANTRY.md): a client opens ``emulator.port`` with pyserial exactly as it would a real device.

What it does: the banner after start and after a soft reset; one ``ok`` or ``error:N`` per line;
real-time bytes (``?`` status, ``!`` feed hold, ``~`` resume, 0x18 soft reset, 0x85 jog cancel);
``$J=G91 ...`` incremental jogs queued in a planner of limited blocks and executed with a maximum
rate and an acceleration per axis, on a 10 ms tick; soft limits (a jog beyond travel is
``error:15``, a G0/G1 move beyond it ``ALARM:2``); alarms that lock motion (``error:9``) until
``$X`` or ``$H``; homing; and a receive buffer of realistic size that loses what overflows it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import select
import threading
import time
import tty

from hal.grbl import CYCLE_START, FEED_HOLD, JOG_CANCEL, RX_BUFFER_GRBL, SOFT_RESET, STATUS_QUERY

BANNER = b"Grbl 1.1h ['$' for help]\r\n"
AXES = "XYZA"
TICK = 0.01
PLANNER_BLOCKS = 15


@dataclasses.dataclass
class MachineSettings:
    """The $-settings the emulator honours: travel (mm, degrees for A), rates, accelerations."""

    max_travel: tuple[float, float, float, float] = (400.0, 400.0, 100.0, 1e9)
    max_rate: tuple[float, float, float, float] = (3000.0, 3000.0, 1000.0, 36000.0)
    """Per axis, units per minute."""
    acceleration: tuple[float, float, float, float] = (500.0, 500.0, 200.0, 7200.0)
    """Per axis, units per second squared."""
    rx_buffer: int = RX_BUFFER_GRBL
    soft_limits: bool = True


class GrblEmulator:
    """A GRBL device on a pseudo-terminal, running in a thread until :meth:`close`.

    Args:
      settings: travel, rates and buffer size.
      start_alarmed: start in Alarm state, as a device with homing enabled does after power-up.
    """

    def __init__(
        self, settings: MachineSettings | None = None, *, start_alarmed: bool = False
    ) -> None:
        self.settings = settings or MachineSettings()
        self._master, slave = os.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self._lock = threading.Lock()
        self.position = [0.0, 0.0, 0.0, 0.0]
        self._velocity = [0.0, 0.0, 0.0, 0.0]
        self._blocks: list[tuple[list[float], float]] = []  # (target, feed per minute)
        self.state = "Alarm" if start_alarmed else "Idle"
        self.hold = False
        self._rx = bytearray()
        self.overflows = 0
        self.lines: list[str] = []
        self._running = True
        self._thread = threading.Thread(target=self._run, name="grbl-emulator", daemon=True)
        self._write(BANNER)
        self._thread.start()

    def close(self) -> None:
        """Stop the device and close the terminal."""
        self._running = False
        self._thread.join(timeout=2)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> GrblEmulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # The device's loop: read bytes, act on real-time ones, parse lines, move.
    def _run(self) -> None:
        last = time.monotonic()
        while self._running:
            ready, _, _ = select.select([self._master], [], [], TICK)
            if ready:
                try:
                    data = os.read(self._master, 4096)
                except OSError:
                    return
                self._receive(data)
            now = time.monotonic()
            if now - last >= TICK:
                with self._lock:
                    self._move(now - last)
                    self._parse_lines()
                last = now

    def _write(self, data: bytes) -> None:
        try:
            os.write(self._master, data)
        except OSError:
            self._running = False

    def _reply(self, text: str) -> None:
        self._write(text.encode("ascii") + b"\r\n")

    def _receive(self, data: bytes) -> None:
        with self._lock:
            for byte in data:
                b = bytes([byte])
                if b == STATUS_QUERY:
                    self._write(self.status_report().encode("ascii") + b"\r\n")
                elif b == FEED_HOLD:
                    self.hold = bool(self._blocks) or any(self._velocity)
                elif b == CYCLE_START:
                    self.hold = False
                elif b == SOFT_RESET:
                    self._soft_reset()
                elif b == JOG_CANCEL:
                    if self.state == "Jog":
                        self._blocks.clear()
                elif len(self._rx) < self.settings.rx_buffer:
                    self._rx += b
                else:
                    self.overflows += 1  # a real GRBL loses it
            self._parse_lines()

    def _soft_reset(self) -> None:
        moving = bool(self._blocks) or any(self._velocity)
        self._blocks.clear()
        self._velocity = [0.0] * 4
        self._rx.clear()
        self.hold = False
        self._write(BANNER)
        if moving:
            self.state = "Alarm"
            self._reply("ALARM:3")
        elif self.state != "Alarm":
            self.state = "Idle"

    def _parse_lines(self) -> None:
        while b"\n" in self._rx and len(self._blocks) < PLANNER_BLOCKS:
            raw, _, rest = bytes(self._rx).partition(b"\n")
            self._rx = bytearray(rest)
            line = raw.decode("ascii", "replace").strip().upper()
            if not line:
                continue
            self.lines.append(line)
            self._reply(self._execute(line))

    def _execute(self, line: str) -> str:
        """The answer to one line: ok or error:N (and any side effect)."""
        if line == "$X":
            if self.state == "Alarm":
                self.state = "Idle"
                self._reply("[MSG:Caution: Unlocked]")
            return "ok"
        if line == "$H":
            self.position = [0.0, 0.0, 0.0, 0.0]
            self.state = "Idle"
            return "ok"
        if line == "$$":
            s = self.settings
            for i in range(len(AXES)):
                self._reply(f"${110 + i}={s.max_rate[i]:.3f}")
                self._reply(f"${130 + i}={s.max_travel[i]:.3f}")
            return "ok"
        if line.startswith("$J="):
            return self._jog(line[3:])
        if line.startswith("$"):
            return "error:3"
        if re.match(r"^G[01]\b", line):
            return self._move_to(line)
        return "error:20"

    def _words(self, text: str) -> dict[str, float] | None:
        words = re.findall(r"([A-Z])(-?\d*\.?\d+)", text.replace(" ", ""))
        if "".join(f"{k}{v}" for k, v in words) != text.replace(" ", ""):
            return None
        return {k: float(v) for k, v in words}

    def _jog(self, text: str) -> str:
        if self.state == "Alarm":
            return "error:9"
        if not text.startswith("G91"):
            return "error:16"
        words = self._words(text[3:])
        if words is None or set(words) - set(AXES) - {"F"}:
            return "error:16"
        if "F" not in words:
            return "error:22"
        base = self._blocks[-1][0] if self._blocks else self.position
        target = [base[i] + words.get(axis, 0.0) for i, axis in enumerate(AXES)]
        if self.settings.soft_limits and not self._within_travel(target):
            return "error:15"
        self._blocks.append((target, words["F"]))
        self.state = "Jog"
        return "ok"

    def _move_to(self, line: str) -> str:
        if self.state == "Alarm":
            return "error:9"
        words = self._words(line[2:])
        if words is None:
            return "error:20"
        target = [words.get(axis, self.position[i]) for i, axis in enumerate(AXES)]
        if self.settings.soft_limits and not self._within_travel(target):
            self._blocks.clear()
            self.state = "Alarm"
            self._reply("ALARM:2")
            return "ok"
        self._blocks.append((target, words.get("F", self.settings.max_rate[0])))
        self.state = "Run"
        return "ok"

    def _within_travel(self, target: list[float]) -> bool:
        return all(0.0 <= target[i] <= self.settings.max_travel[i] for i in range(3))

    def _move(self, dt: float) -> None:
        """Advance the current block: toward its target at its feed, within rate and accel."""
        s = self.settings
        if not self._blocks:
            self._velocity = [0.0] * 4
            if self.state in ("Jog", "Run"):
                self.state = "Idle"
            return
        target, feed = self._blocks[0]
        remaining = [t - p for t, p in zip(target, self.position, strict=True)]
        distance = sum(d * d for d in remaining[:3]) ** 0.5 or abs(remaining[3])
        if distance < 1e-6:
            self._blocks.pop(0)
            return
        for i in range(4):
            direction = remaining[i] / distance
            wanted = 0.0 if self.hold else direction * min(feed, s.max_rate[i]) / 60.0
            change = max(
                -s.acceleration[i] * dt, min(s.acceleration[i] * dt, wanted - self._velocity[i])
            )
            self._velocity[i] += change
            step = self._velocity[i] * dt
            if abs(step) >= abs(remaining[i]):
                step = remaining[i]
            self.position[i] += step

    def status_report(self) -> str:
        """The report ``?`` gets: state, machine position, planner and RX space, feed."""
        state = "Hold:0" if self.hold and self.state in ("Jog", "Run") else self.state
        mpos = ",".join(f"{v:.3f}" for v in self.position)
        free = PLANNER_BLOCKS - len(self._blocks)
        rx_free = self.settings.rx_buffer - len(self._rx)
        speed = sum(v * v for v in self._velocity[:3]) ** 0.5 * 60.0
        return f"<{state}|MPos:{mpos}|Bf:{free},{rx_free}|FS:{speed:.0f},0>"
