"""The emulated GRBL gantry on a pseudo-terminal: a client opens ``emulator.port`` with pyserial
exactly as it would a real device (any baud).

``GrblEmulator`` owns a ``hal.emulator.machine.GrblMachine`` and a thread that feeds it
the bytes the client writes, advances it by the wall clock and writes back what it says. The
faults of the link live here, on the wall clock: bytes dropped (either way) or garbled (what the
device sends), latency added before everything the device sends, and the port vanishing (a USB
cable pulled). The firmware's own faults act in the machine.
"""

from __future__ import annotations

import collections
import contextlib
import os
import random
import select
import threading
import time
import tty

from sagabot.hal.emulator.faults import Faults
from sagabot.hal.emulator.machine import LOG_LENGTH, GrblMachine
from sagabot.hal.emulator.settings import MachineSettings

#: The longest the thread sleeps between advancing the machine, seconds: what waits on motion
#: (an answer held back by a full planner, the end of a jog cancel) comes at most this late.
TICK = 0.005
#: Seconds close() waits for the thread to end (it wakes every TICK).
_JOIN_TIMEOUT = 2.0


class GrblEmulator:
    """A GRBL device on a pseudo-terminal, running in a thread until ``close``.

    Args:
      settings: the machine (axes, travel, rates, buffers, timing).
      start_alarmed: start in Alarm state, as a device with homing enabled does after power-up.
      faults: faults to inject; change ``emulator.faults`` while it runs.
      seed: the machine's reply times and the link faults' draws.

    Times it gives (``realtime``, ``last_moving``, ``run_started``) are ``time.monotonic()``.
    """

    def __init__(
        self,
        settings: MachineSettings | None = None,
        *,
        start_alarmed: bool = False,
        faults: Faults | None = None,
        seed: int = 0,
    ) -> None:
        self.faults = faults or Faults()
        self.faults.check()
        self.machine = GrblMachine(
            settings, start_alarmed=start_alarmed, faults=self.faults, seed=seed
        )
        self.settings = self.machine.settings
        self._random = random.Random(f"link {seed}")
        self._master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(self._master, False)  # a client that stops reading loses what is sent
        self.port = os.ttyname(slave)
        self._slave = slave
        self._lock = threading.Lock()
        self.vanished = False
        self._outbox: collections.deque[tuple[float, bytes]] = collections.deque()
        self._said: collections.deque[tuple[float, str]] = collections.deque(maxlen=LOG_LENGTH)
        self._track: collections.deque[tuple[float, ...]] = collections.deque(maxlen=LOG_LENGTH)
        self._saying = b""
        self._error: BaseException | None = None
        self._running = True
        self._epoch = time.monotonic()  # the machine's time 0
        # The power-up banner goes out before anyone can open the port, as a real one's would.
        self._outbox.append((self._epoch, self.machine.take_output()))
        self._flush(self._epoch)
        self._thread = threading.Thread(target=self._run, name="grbl-emulator", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the device and close the terminal; RuntimeError if its thread had failed."""
        self._running = False
        self._thread.join(timeout=_JOIN_TIMEOUT)
        self._close_fds()
        if self._error is not None:
            raise RuntimeError(f"the GRBL emulator's thread failed: {self._error!r}") from (
                self._error
            )

    def vanish(self) -> None:
        """The port disappears (a USB cable pulled): the terminal closes under the client, and
        the machine runs out what its planner holds, as a real controller left alone would."""
        with self._lock:
            self.vanished = True
            self._close_fds()

    def alarm(self, code: int) -> None:
        """Raise ALARM:N now (a limit switch, an e-stop...): see GrblMachine.alarm."""
        with self._lock:
            self._catch_up()
            self.machine.alarm(code)

    def receive(self, data: bytes) -> None:
        """Bytes from a second sender on the device's line (an operator's terminal beside the
        client), arriving now."""
        with self._lock:
            self._catch_up()
            self.machine.receive(data)

    def reset_button(self) -> None:
        """The device resets on its own (its reset button, a brown-out): the banner, and
        ALARM:3 if it was moving."""
        with self._lock:
            self._catch_up()
            self.machine.reset_button()

    def status_report(self) -> str:
        """The report ``?`` would get now."""
        with self._lock:
            return self.machine.status_report()

    @property
    def position(self) -> list[float]:
        """The machine position now, one value per axis (a copy)."""
        with self._lock:
            return self.machine.position

    @property
    def state(self) -> str:
        return self.machine.state

    @property
    def hold(self) -> bool:
        return self.machine.hold

    @property
    def moving(self) -> bool:
        """Whether the machine is moving or has motion queued."""
        with self._lock:
            return self.machine.moving

    @property
    def deafened(self) -> int:
        """Times the machine went deaf after a repeated jog cancel (GrblMachine.deafened)."""
        with self._lock:
            return self.machine.deafened

    @property
    def overflows(self) -> int:
        """Bytes lost because the device's RX buffer was full."""
        return self.machine.overflows

    @property
    def lines(self) -> list[str]:
        """The newest lines received (stripped, upper case), oldest first; a copy taken under
        the device's lock."""
        with self._lock:
            return self.machine.lines

    @property
    def realtime(self) -> list[tuple[float, bytes]]:
        """(time.monotonic(), byte) of the newest real-time bytes received, oldest first."""
        with self._lock:
            return [(self._epoch + t, b) for t, b in self.machine.realtime]

    @property
    def track(self) -> list[tuple[float, ...]]:
        """(time.monotonic(), position...) each time the emulator's thread found the position
        changed (every TICK at most), oldest first."""
        with self._lock:
            return list(self._track)

    @property
    def said(self) -> list[tuple[float, str]]:
        """(time.monotonic(), line) of the newest lines the device sent, as sent (faults and
        all), oldest first."""
        with self._lock:
            return list(self._said)

    @property
    def last_moving(self) -> float | None:
        """When the machine last moved (time.monotonic()), or None."""
        t = self.machine.last_moving
        return None if t is None else self._epoch + t

    @property
    def run_started(self) -> float | None:
        """When the run began, the first jog accepted (time.monotonic()), or None."""
        t = self.machine.run_started
        return None if t is None else self._epoch + t

    def __enter__(self) -> GrblEmulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._master = self._slave = -1

    # The thread: read, advance, write.
    def _run(self) -> None:
        try:
            while self._running:
                self._wait_for_input()
                data = b""
                if not self.vanished:
                    with contextlib.suppress(OSError):  # BlockingIOError when nothing came
                        data = os.read(self._master, 4096)
                now = time.monotonic()
                with self._lock:
                    self._catch_up(now)
                    self._note_position(now)
                    if data:
                        self.machine.receive(self._lossy(data))
                    out = self.machine.take_output()
                    if out:
                        self._outbox.append((now + self.faults.latency, out))
                    self._vanish_when_due(now)
                self._flush(now)
        except BaseException as error:
            self._error = error
            raise

    def _wait_for_input(self) -> None:
        """Sleep until the client writes, the machine has something due, or a tick passes."""
        with self._lock:
            now = time.monotonic()
            timeout = TICK
            event = self.machine.next_event()
            if event is not None:
                timeout = min(timeout, self._epoch + event - now)
            if self._outbox:
                timeout = min(timeout, self._outbox[0][0] - now)
            timeout = max(timeout, 0.0)
            master = self._master
        if self.vanished or master < 0:
            time.sleep(timeout)
            return
        try:
            select.select([master], [], [], timeout)
        except (OSError, ValueError):  # closed under us by vanish() or close()
            time.sleep(timeout)

    def _catch_up(self, now: float | None = None) -> None:
        """Advance the machine to the wall clock (the caller holds the lock)."""
        now = time.monotonic() if now is None else now
        behind = now - self._epoch - self.machine.now
        if behind > 0:
            self.machine.advance(behind)

    def _note_position(self, now: float) -> None:
        """Add the position to the track where it changed (the caller holds the lock)."""
        position = tuple(self.machine.position)
        if not self._track or self._track[-1][1:] != position:
            self._track.append((now, *position))

    def _lossy(self, data: bytes) -> bytes:
        if not self.faults.drop:
            return data
        return bytes(b for b in data if self._random.random() >= self.faults.drop)

    def _vanish_when_due(self, now: float) -> None:
        started, after = self.run_started, self.faults.vanish_after
        if (
            after is not None
            and started is not None
            and not self.vanished
            and now - started >= after
        ):
            self.vanished = True
            self._close_fds()

    def _flush(self, now: float) -> None:
        """Write what is due, through the drop and garble faults; nothing once vanished."""
        data = bytearray()
        with self._lock:
            while self._outbox and self._outbox[0][0] <= now:
                data += self._outbox.popleft()[1]
            if not data or self.vanished:
                return
            f = self.faults
            if f.drop or f.garble:
                out = bytearray()
                for byte in data:
                    if self._random.random() < f.drop:
                        continue
                    if self._random.random() < f.garble:
                        byte = self._random.randrange(32, 127)
                    out.append(byte)
                data = out
            master = self._master
            *lines, self._saying = (self._saying + bytes(data)).split(b"\n")
            for line in lines:
                if line.strip():
                    self._said.append((now, line.strip().decode("ascii", errors="replace")))
        with contextlib.suppress(OSError):  # a real device's bytes go nowhere too
            os.write(master, data)
