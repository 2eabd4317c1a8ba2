"""The serial link to a GRBL-family controller: one reader thread that takes in and acts on every
line the device sends, lines streamed with character counting, status polls, soft resets, and
waits that hold on a busy computer.

What the device says is recorded here (its status, its $-settings, the alarms it raised, what
``$I`` told); a fault it shows (``error:N``, ``ALARM:N``, a line that cannot be read, a reset of
its own, a broken link) is recorded as the link's fault, the motion is stopped at once through
the owner's ``on_fault``, and every waiter wakes and raises it. The owner decides what a motion
is and how to stop it (hal/gantry/backend.py); ``on_status`` and ``on_answer`` let it see each
report and answer as the reader takes them in.

Timeouts on a busy computer: a wait for the device (an answer, a status report, room in its RX
buffer) times out only once the reader has taken in everything the device sent before the
deadline, so a reader that the operating system did not run for a while is not mistaken for a
silent device.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable

import serial

from sagabot.hal.api import HalError, HalFault, HalTimeout
from sagabot.hal.gantry import protocol
from sagabot.hal.gantry.config import SerialParams

log = logging.getLogger(__name__)

#: How often the reader thread wakes without data, seconds.
POLL = 0.01
#: Seconds without a line from the device after its reset banner before going on.
QUIET = 0.1
#: Seconds a homing cycle at connect may take.
HOMING_TIMEOUT = 60.0
#: Seconds past a deadline that a wait gives the reader thread to take in what the device has
#: sent; a reader that stays behind for longer is an error of its own.
READER_GRACE = 5.0
#: Alarms after which the machine's position is lost: only homing makes it trustworthy again.
POSITION_LOST_ALARMS = frozenset({1, 3, 6, 7, 8, 9, 10, 11})
#: Soft resets sent, banner_timeout / RESET_TRIES apart, before a device is given up as silent.
RESET_TRIES = 3
#: Seconds a check of a stuck line waits for a status report.
_CHECK_POLL = 0.2
#: A wait sleeps at most this long between looks at its deadline and the reader's progress,
#: and at least _WAIT_FLOOR (no spinning while a reader past the deadline drains), seconds.
_WAIT_SLICE = 0.05
_WAIT_FLOOR = 0.005
#: Seconds close() waits for the reader thread to end (it wakes every POLL).
_JOIN_TIMEOUT = 1.0


class GrblLink:
    """The link to the GRBL device on ``port``, open and read until :meth:`close`.

    Args:
      port: a device path or any pyserial URL.
      settings: baud, RX buffer (until ``$I`` says otherwise), timeouts.
      on_fault: called (from any thread, never raising) as soon as a fault is recorded: stop
        the motion.
      on_status: called by the reader, under the link's lock, with each status report.
      on_answer: called by the reader, under the link's lock, with each line answered and its
        answer; returns True where it has dealt with an ``error:N`` that is then no fault.

    Raises:
      HalFault: the port cannot be opened.
    """

    def __init__(
        self,
        port: str,
        settings: SerialParams,
        *,
        on_fault: Callable[[], None],
        on_status: Callable[[protocol.Status], None] = lambda status: None,
        on_answer: Callable[[bytes, protocol.Line], bool] = lambda sent, line: False,
    ) -> None:
        self.port = port
        self.settings = settings
        self._on_fault, self._on_status, self._on_answer = on_fault, on_status, on_answer
        #: The lock of everything below, and the condition every wait waits on.
        self.cond = threading.Condition()
        self._write_lock = threading.Lock()
        self.pending: collections.deque[tuple[bytes, float]] = collections.deque()
        self._counter = protocol.CharacterCounter(settings.rx_buffer)
        self.status: protocol.Status | None = None
        self.status_time = -math.inf
        self.fault: HalError | None = None
        self.lost = False
        self._banners = 0
        #: Soft resets of ours that got their banner.
        self.resets = 0
        #: A soft reset of ours is under way: its banner, and what the device says before it,
        #: are expected.
        self.resetting = False
        #: The device raised ALARM:1 or 2 and answers nothing, not even ``?``, until reset.
        self.critical = False
        #: The device's $N settings as read at connect ($$), and what ``$I`` told.
        self.machine_settings: dict[int, float] = {}
        self.build = protocol.BuildInfo()
        #: How many axes the device's status reports give, learnt at connect.
        self.axes = 0
        self.alarms: list[int] = []
        self.last_line = time.monotonic()
        #: When the reader last found nothing more to take in: everything the device sent
        #: before then has been read and acted on.
        self._drained_at = -math.inf
        self._wco: tuple[float, ...] | None = None
        self._messages: list[str] = []  # the [...] lines while connecting
        self._connecting = True
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None
        try:
            self._serial = serial.serial_for_url(port, settings.baud, timeout=POLL)
            # A device that stops reading must not block a write (a stop included) for ever.
            self._serial.write_timeout = settings.answer_timeout
        except (serial.SerialException, OSError, ValueError) as error:
            raise HalFault(f"cannot open the gantry's serial port {port!r}: {error}") from error
        self._serial.reset_input_buffer()  # what the device said before we came is stale
        self._reader = threading.Thread(target=self._read_loop, name="gantry-reader", daemon=True)
        self._reader.start()

    def close(self) -> None:
        """Stop the reader and close the port; never raises."""
        self._stop.set()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(timeout=_JOIN_TIMEOUT)
        with contextlib.suppress(serial.SerialException, OSError):
            self._serial.close()

    # Bringing the device up.
    def start(self) -> protocol.Status:
        """Soft-reset the device to learn its state; its first status report."""
        s = self.settings
        self.write(protocol.SOFT_RESET)
        self.wait(
            lambda: self._banners > 0,
            s.banner_timeout,
            f"no GRBL banner from {self.port} within {s.banner_timeout:g} s of a soft "
            f"reset: is a GRBL device at {s.baud} baud on this port?",
        )
        # Let the reset's output (ALARM:3, messages, a banner that crossed our reset) settle.
        self._settle()
        with self.cond:  # answers to lines sent before we came are not ours
            self.pending.clear()
            self._counter.reset()
        status = self.poll()
        if status.mpos is None:
            raise HalFault(
                "the device reports work positions (WPos) without a work offset: set $10=1 "
                "so that its status reports give machine positions (MPos)"
            )
        self.axes = len(status.mpos)
        return status

    def leave_start_alarm(self) -> None:
        """Out of the Alarm state found at connect, only as ``on_alarm_at_start`` says: a lost
        position or a lock of unknown cause needs homing; "unlock" unlocks only the latter, with
        a warning."""
        action = self.settings.on_alarm_at_start
        seen = ", ".join(f"ALARM:{c} ({protocol.alarm_meaning(c)})" for c in self.alarms) or (
            "no ALARM line since we connected: locked at power-up with homing enabled, or by an "
            "alarm before a reset (GRBL does not repeat an alarm's cause after a reset: an "
            "ALARM:3 of an earlier session loses the position too)"
        )
        lost = POSITION_LOST_ALARMS.intersection(self.alarms)
        if action == "refuse" or (action == "unlock" and lost):
            if lost:
                why = "its position is lost, so it must be homed"
            else:
                why = "its position is unknown, so it needs homing; nothing is unlocked"
            raise HalFault(
                f"the gantry on {self.port} is in Alarm at connect: {seen}; {why} unless "
                "configured. Check the machine, then home ($H) it yourself, or set "
                'serial.on_alarm_at_start = "home" in the gantry config (sagabot transfer '
                "--on-alarm home)"
                + ("." if lost else '; "unlock" ($X, --on-alarm unlock) if you know where it is.')
            )
        log.warning("gantry in Alarm at connect (%s): %s as configured", seen, action)
        if action == "unlock" and not self.alarms:
            log.warning(
                "gantry: unlocking a lock of unknown cause: the machine position is unknown, "
                "and the soft limits are only as good as where the head really is; home it if "
                "unsure"
            )
        if action == "home":
            self.send(b"$H\n")
            try:
                self.wait_answered(timeout=HOMING_TIMEOUT)
            except BaseException:
                self.write(protocol.SOFT_RESET)  # a feed hold does not stop a homing cycle
                raise
        else:
            self.send(b"$X\n")
            self.wait_answered(timeout=self.settings.answer_timeout)
        if self.poll().state == "Alarm":
            codes = ", ".join(f"ALARM:{c}" for c in self.alarms) or "no alarm code"
            raise HalFault(f"the gantry stayed in Alarm after {action} ({codes} seen)")

    def read_settings(self) -> None:
        """``$$`` and ``$I``: the device's settings, and its RX buffer, planner and axes, which
        character counting then uses."""
        timeout = self.settings.answer_timeout
        self.send(b"$$\n")
        self.wait_answered(timeout=timeout)
        with self.cond:
            self._messages.clear()
        self.send(b"$I\n")
        self.wait_answered(timeout=timeout)
        try:
            self.build = protocol.parse_build_info(self._messages)
        except ValueError as error:
            raise HalFault(f"the gantry on {self.port}: {error}") from error
        rx = self.build.rx_buffer
        if rx is not None and rx != self.settings.rx_buffer:
            log.info(
                f"gantry: the device's RX buffer is {rx} bytes ($I), not serial.rx_buffer = "
                f"{self.settings.rx_buffer}: using the device's"
            )
        if rx is not None:
            with self.cond:
                self._counter = protocol.CharacterCounter(rx)

    def connected(self) -> None:
        """The connection is up: from now on a banner, a garbled line and an answer with no line
        in flight are faults."""
        self._connecting = False
        self.raise_fault()

    # The reader.
    def _read_loop(self) -> None:
        buffer = bytearray()
        while not self._stop.is_set():
            try:
                data = self._serial.read(max(1, self._serial.in_waiting))
                checked = time.monotonic()
                drained = not self._serial.in_waiting
            except (serial.SerialException, OSError, TypeError, AttributeError) as error:
                if not self._stop.is_set():
                    self.lost = True
                    self.fail(HalFault(f"the serial link to {self.port} broke: {error}"))
                return
            buffer += data
            while b"\n" in buffer:
                raw, _, rest = bytes(buffer).partition(b"\n")
                buffer = bytearray(rest)
                self.take_line(raw)
            if drained:
                with self.cond:
                    self._drained_at = checked
                    self.cond.notify_all()

    def take_line(self, raw: bytes) -> None:
        """Act on one line from the device, as the reader does."""
        problem = self._classify_line(raw)
        if problem is not None:
            self.fail(problem)

    def _classify_line(self, raw: bytes) -> HalError | None:
        """Act on one line from the device; what is wrong with it, if anything. Until the
        connection is up, what the device says before our reset's banner is ignored."""
        self.last_line = time.monotonic()
        try:
            text = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            text = None
        if not text:
            if text is None and not self._connecting:
                return HalFault(f"garbled bytes from the device: {raw!r}")
            return None
        line = protocol.classify(text)
        with self.cond:
            self.cond.notify_all()
            if line.kind == "banner":
                self._banners += 1
                if self.resetting:
                    self.resetting = False
                    self.critical = False
                    self.resets += 1
                    return None
                if not self._connecting:
                    return HalFault(
                        f"the device reset itself ({text!r}): queued motion was dropped and its "
                        "position may be lost"
                    )
                return None
            if line.kind == "alarm" and (self._connecting or self.resetting):
                self.alarms.append(line.code)  # GRBL reports ALARM:3 before its banner
                return None
            if self._connecting and self._banners == 0:
                return None  # boot noise or the end of someone else's session
            if line.kind in ("ok", "error"):
                if not self.pending:
                    if self._connecting or self.resetting:
                        return None  # the answer to a line our reset has voided
                    return HalFault(f"{text!r} arrived with no line in flight: stream lost")
                sent, _ = self.pending.popleft()
                self._counter.answered()
                if self._on_answer(sent, line) or line.kind == "ok":
                    return None
                return HalFault(
                    f"the device answered error:{line.code} "
                    f"({protocol.error_meaning(line.code)}) to {sent.decode().strip()!r}"
                )
            if line.kind == "status":
                try:
                    status = protocol.parse_status(text, wco=self._wco)
                except ValueError as error:
                    return HalFault(f"garbled status report from the device: {error}")
                if "WCO" in status.fields:
                    self._wco = tuple(float(v) for v in status.fields["WCO"].split(","))
                if self.axes and (status.mpos is None or len(status.mpos) != self.axes):
                    return HalFault(
                        f"garbled status report from the device: {text!r} gives no machine "
                        f"position of {self.axes} axes"
                    )
                self.status = status
                self.status_time = time.monotonic()
                self._on_status(status)
            elif line.kind == "alarm":
                self.alarms.append(line.code)
                self.critical = line.code in protocol.CRITICAL_ALARMS
                return HalFault(
                    f"the device raised ALARM:{line.code} ({protocol.alarm_meaning(line.code)}); "
                    "it is locked until an operator unlocks ($X) or homes ($H) it - never "
                    "done automatically"
                )
            elif line.kind in ("message", "startup"):
                log.info("gantry: %s", text)
                if self._connecting and line.kind == "message":
                    self._messages.append(text)
            elif line.kind == "setting":
                key, _, value = text[1:].partition("=")
                with contextlib.suppress(ValueError):
                    self.machine_settings[int(key)] = float(value)
            elif not self._connecting:
                return HalFault(f"unexpected line from the device (garbled?): {text!r}")
        return None

    # Faults.
    def fail(self, error: HalError) -> None:
        """Record the first fault, stop the motion at once, wake every waiter."""
        with self.cond:
            if self.fault is None:
                self.fault = error
                log.info("gantry fault: %s", error)  # the next call raises it
            self.cond.notify_all()
        self._on_fault()

    def raise_fault(self) -> None:
        if self.fault is not None:
            raise self.fault

    # Sending and waiting.
    def write(self, data: bytes) -> None:
        """Write bytes now (a real-time byte skips the device's line queue)."""
        with self._write_lock:
            try:
                self._serial.write(data)
            except (serial.SerialException, OSError) as error:
                self.lost = True
                raise HalFault(f"the serial link to {self.port} broke: {error}") from error

    def wait(self, ready, timeout: float, message: str, *, faults: bool = True) -> None:
        """Wait until ``ready()`` (under the lock), the timeout (HalTimeout), or, with
        ``faults``, a fault (raised). The timeout holds only once the reader has taken in what
        the device sent before it (:meth:`_overdue`)."""
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                if self.fault is not None and (faults or self.lost):
                    raise self.fault
                if ready():
                    return
                if self._overdue(deadline, message):
                    raise HalTimeout(message)
                self.cond.wait(min(max(deadline - time.monotonic(), _WAIT_FLOOR), _WAIT_SLICE))

    def _overdue(self, deadline: float, message: str) -> bool:
        """Whether a wait with this deadline has timed out: the deadline has passed and the
        reader has drained the link since, so nothing the device said in time is still unread.
        HalTimeout (naming the reader) if the reader stays behind for ``READER_GRACE``. The
        caller holds the lock."""
        now = time.monotonic()
        if now < deadline:
            return False
        if self._drained_at >= deadline or self.lost:
            return True
        if now >= deadline + READER_GRACE:
            raise HalTimeout(
                f"{message}; the gantry's reader thread has not taken in what the device sent for "
                f"{now - max(self._drained_at, deadline - READER_GRACE):.1f} s: is this computer "
                "overloaded?"
            )
        return False

    def send(self, line: bytes) -> None:
        """Send one line once the device's RX buffer has room for it (character counting)."""
        timeout = self.settings.answer_timeout
        for attempt in range(2):
            try:
                with self.cond:
                    # Under the lock, so that no line follows a fault the reader has just seen.
                    self.wait(lambda: self._counter.fits(line), timeout, self.no_answer_message())
                    self._counter.sent(line)
                    self.pending.append((line, time.monotonic()))
                    self.write(line)
                    return
            except HalTimeout:
                if attempt:
                    raise
                self.check_answers()  # a deaf device is reset and named; a busy one waited for

    def no_answer_message(self) -> str:
        oldest = self.pending[0][0].decode().strip() if self.pending else "?"
        return (
            f"no answer from the gantry on {self.port} within "
            f"{self.settings.answer_timeout:g} s to {oldest!r}"
        )

    def check_answers(self) -> None:
        """If the oldest unanswered line has waited longer than answer_timeout (and the reader
        has drained the link since): HalTimeout where the device answers no status query
        either; where it does and is moving, the line waits for room in the planner and gets
        one more answer_timeout; a stopped device that takes no lines is soft-reset and the
        fault raised."""
        timeout = self.settings.answer_timeout
        with self.cond:
            if not self.pending:
                return
            since = self.pending[0][1]
            message = self.no_answer_message()
            if not self._overdue(since + timeout, message):
                return
        try:
            status = self.poll(min(_CHECK_POLL, timeout))
        except HalTimeout:
            raise HalTimeout(message) from None
        if status.state in ("Jog", "Run", "Hold"):
            if time.monotonic() < since + 2 * timeout:
                return
            raise HalTimeout(f"{message}, while the device is in {status.state}")
        if self.deafened():
            self.raise_fault()

    def wait_answered(self, timeout: float) -> None:
        self.wait(lambda: not self.pending, timeout, self.no_answer_message())

    def poll(self, timeout: float | None = None, *, faults: bool = True) -> protocol.Status:
        """A fresh status report (``?``), or HalTimeout after ``timeout`` (answer_timeout)."""
        asked = time.monotonic()
        self.write(protocol.STATUS_QUERY)
        timeout = self.settings.answer_timeout if timeout is None else timeout
        self.wait(
            lambda: self.status_time >= asked,
            timeout,
            f"no status report from the gantry on {self.port} within {timeout:g} s",
            faults=faults,
        )
        return self.status

    # Resets.
    def soft_reset(self, why: str) -> bool:
        """Soft-reset the device (0x18) and wait for its banner; whether it came. The reset
        voids the device's RX buffer, its planner and every line in flight; it keeps the machine
        position, and raises ALARM:3 only if the head was moving."""
        log.warning("gantry on %s: soft reset: %s", self.port, why)
        with self.cond:
            banners = self._banners
            self.resetting = True
            self.pending.clear()
            self._counter.reset()
        timeout = self.settings.banner_timeout / RESET_TRIES
        for _ in range(RESET_TRIES):  # the byte, or the banner, may be lost on the way
            try:
                self.write(protocol.SOFT_RESET)
                self.wait(lambda: self._banners > banners, timeout, "no banner", faults=False)
                break
            except HalTimeout:
                continue
            except HalFault:
                break
        if self._banners == banners:
            with self.cond:
                self.resetting = False
            return False
        self._settle()  # what follows the banner: the unlock message, startup blocks
        return True

    def _settle(self) -> None:
        deadline = time.monotonic() + self.settings.banner_timeout
        while time.monotonic() - self.last_line < QUIET and time.monotonic() < deadline:
            time.sleep(POLL)

    def deafened(self) -> bool:
        """If the oldest line in flight has gone unanswered for ``answer_timeout`` while the
        device is stopped and answers status queries, soft-reset it and record the fault;
        whether it was."""
        with self.cond:
            if not self.pending:
                return False
            sent, since = self.pending[0]
            message = self.no_answer_message()
            if not self._overdue(since + self.settings.answer_timeout, message):
                return False
        reset = self.soft_reset(f"no answer to {sent.decode().strip()!r} while stopped")
        self.fail(
            HalFault(
                f"{message}, though it answers status queries and is not moving: the line was "
                "lost on the way, or the device stopped taking lines (GRBL 1.1 has been seen to "
                "after jog cancels); it was soft-reset"
                + ("" if reset else " but sent no banner after it")
                + ": motion is stopped and the machine position kept"
            )
        )
        return True
