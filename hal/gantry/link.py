"""The serial link to a GRBL-family controller: one reader thread that takes in every line the
device sends, lines streamed with character counting, status polls, soft resets, and waits that
hold on a busy computer.

What the device says is recorded here (its status, its $-settings, the alarms it raised, what
``$I`` told); a fault it shows (``error:N``, ``ALARM:N``, a reset of its own, a broken link) is
recorded as the link's fault, the owner's ``on_fault`` stops the motion at once, and every waiter
wakes and raises it. The owner (hal/gantry/session.py) decides what a motion is and how to stop
it; ``on_status`` and ``on_answer`` let it see each report and answer as the reader takes them in.

A noisy line is not a fault: a real serial line corrupts a byte now and then (USB, electrical
noise; grbl-sim's own output does, about one report in 300 to 2000), and GRBL senders such as UGS
and cncjs skip what they cannot read. A status report that does not parse, and any other line
that is neither ``ok``, ``error:N``, ``ALARM:N``, a ``[...]`` message, a banner nor a setting, is
logged, counted and skipped; only ``GARBLED_IN_A_ROW`` reports in a row that cannot be read are a
fault, and silence is one only once ``?`` has been asked again (``GrblLink.poll``). An
unreadable line is never taken for an ``ok``: where one may have been an answer, the owner finds
out when the device is at rest (``GrblLink.answers_unread``).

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
import re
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
#: Seconds past a deadline that a wait gives the reader thread to take in what the device has
#: sent; a reader that stays behind for longer is an error of its own.
READER_GRACE = 5.0
#: Soft resets sent, banner_timeout / RESET_TRIES apart, before a device is given up as silent.
RESET_TRIES = 3
#: Status reports that cannot be read, in a row, that make a fault: one is line noise.
GARBLED_IN_A_ROW = 3
#: The least time between two status queries, seconds: GRBL's interface documents ask for at most
#: 5 to 10 Hz in a stream; a stop asks at this rate at most.
STATUS_INTERVAL = 0.05
#: A status query unanswered for this long is asked again, seconds (grbl-sim's output can sit
#: for up to a second; a USB adapter can hiccup).
ASK_AGAIN = 0.25
#: GRBL 1.1's pause after ALARM:1 or 2 (report.c's delay_ms(500): 0.6 s on grbl-sim), before
#: which a soft reset is discarded, seconds; a reset waits for its [MSG:Reset to continue], or
#: twice this where the message does not come.
ALARM_PAUSE = 0.5
#: The message GRBL 1.1 prints when its critical-alarm pause is over and it waits for a reset.
RESET_TO_CONTINUE = "[MSG:Reset to continue]"
#: A wait sleeps at most this long between looks at its deadline and the reader's progress,
#: and at least _WAIT_FLOOR (no spinning while a reader past the deadline drains), seconds.
_WAIT_SLICE = 0.05
_WAIT_FLOOR = 0.005
#: Seconds close() waits for the reader thread to end (it wakes every POLL).
_JOIN_TIMEOUT = 1.0
#: An unreadable line may have been an answer (error:NN with a byte replaced, or added) only
#: if it is this short and has none of these characters.
ANSWER_LIKE = 9
_REPORT_CHARS = frozenset("<>|,[]")
#: GRBL ends its lines with \r\n: either one ends a line (a garbled \n leaves the \r).
_LINE_END = re.compile(rb"[\r\n]")


class GrblLink:
    """The link to the GRBL device on ``port``, open and read until ``close``.

    Args:
      port: a device path or any pyserial URL.
      settings: baud, RX buffer (until ``$I`` says otherwise), lines in flight, timeouts.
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
        #: Lines sent and not yet answered, oldest first, with when each went out.
        self.pending: collections.deque[tuple[bytes, float]] = collections.deque()
        self._counter = protocol.CharacterCounter(settings.rx_buffer)
        self.status: protocol.Status | None = None
        self.status_time = -math.inf
        #: When the last ok or error:N arrived.
        self.answer_time = -math.inf
        self.fault: HalError | None = None
        self.lost = False
        self._banners = 0
        #: Soft resets of ours that got their banner.
        self.resets = 0
        #: A soft reset of ours is under way: its banner, and what the device says before it,
        #: are expected.
        self.resetting = False
        #: When the device raised ALARM:1 or 2, after which it answers nothing, not even ``?``,
        #: until reset (None: it has not); and when it said it waits for that reset.
        self.critical_since: float | None = None
        self._reset_invited: float | None = None
        #: The device's $N settings as read at connect ($$), and what ``$I`` told.
        self.machine_settings: dict[int, float] = {}
        self.build = protocol.BuildInfo()
        #: How many axes the device's status reports give, learnt at connect.
        self.axes = 0
        self.alarms: list[int] = []
        self.last_line = time.monotonic()
        #: Status reports and other lines that could not be read and were skipped, and when
        #: each one that may have been an answer came (``answer_like_since``).
        self.skipped_reports = 0
        self.skipped_lines = 0
        self._answer_like_at: collections.deque[float] = collections.deque(maxlen=64)
        #: When the last line in flight was answered (or voided).
        self._all_answered_at = -math.inf
        self._garbled_run = 0
        #: Answers that arrived with no line in flight, taken as the answers of lines given up
        #: as answered by an unreadable line (``give_up_answers``).
        self._owed = 0
        self._asked = -math.inf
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

    # Bringing the device up (bringup.py).
    @property
    def banners(self) -> int:
        """Banners the device has sent since the link opened."""
        return self._banners

    def messages(self) -> list[str]:
        """The ``[...]`` lines the device sent while connecting, since the last call: a copy."""
        with self.cond:
            taken = list(self._messages)
            self._messages.clear()
            return taken

    def void_lines(self) -> None:
        """No line is in flight (what the device answers for lines sent before we came is not
        ours)."""
        with self.cond:
            self._void_lines()

    def use_rx_buffer(self, size: int) -> None:
        """Count characters against an RX buffer of ``size`` bytes (what ``$I`` told)."""
        with self.cond:
            self._counter = protocol.CharacterCounter(size)

    def connected(self) -> None:
        """The connection is up: from now on a banner and an answer with no line in flight are
        faults, and unreadable lines are counted."""
        self._connecting = False
        self.raise_fault()

    # The reader.
    def _read_loop(self) -> None:
        buffer = b""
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
            *lines, buffer = _LINE_END.split(buffer + data)
            for raw in lines:
                if raw:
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
        """Act on one line from the device; the fault it shows, if any. Until the connection
        is up, what the device says before our reset's banner is ignored."""
        now = self.last_line = time.monotonic()
        try:
            text = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            text = raw.decode("ascii", errors="replace").strip()
            if not text.startswith("<"):
                with self.cond:
                    return self._skip(text, now)
        if not text:
            return None
        log.debug("gantry <- %s", text)
        line = protocol.classify(text)
        with self.cond:
            self.cond.notify_all()
            if line.kind == "banner":
                return self._banner(text)
            if line.kind == "alarm" and (self._connecting or self.resetting):
                self.alarms.append(line.code)  # GRBL reports ALARM:3 before its banner
                return None
            if self._connecting and self._banners == 0:
                return None  # boot noise or the end of someone else's session
            if line.kind in ("ok", "error"):
                return self._answer(text, line, now)
            if line.kind == "status":
                return self._report(text, now)
            if line.kind == "alarm":
                return self._alarm(line.code, now)
            if line.kind in ("message", "startup"):
                log.info("gantry: %s", text)
                if text == RESET_TO_CONTINUE:
                    self._reset_invited = now
                if self._connecting and line.kind == "message":
                    self._messages.append(text)
            elif line.kind == "setting":
                key, _, value = text[1:].partition("=")
                with contextlib.suppress(ValueError):
                    self.machine_settings[int(key)] = float(value)
            elif not self._connecting:
                return self._skip(text, now)
        return None

    def _banner(self, text: str) -> HalError | None:
        """The caller holds the lock."""
        self._banners += 1
        if self.resetting:
            return None  # ours: soft_reset() takes it from here
        if self._connecting:
            return None
        # Whatever was in flight is gone with the device's buffers.
        self._void_lines()
        self.critical_since = self._reset_invited = None
        return HalFault(
            f"the device reset itself ({text!r}): queued motion was dropped and its position "
            "may be lost"
        )

    def _answer(self, text: str, line: protocol.Line, now: float) -> HalError | None:
        """The caller holds the lock."""
        if not self.pending:
            if self._connecting or self.resetting:
                return None  # the answer to a line our reset has voided
            if self._owed:
                self._owed -= 1  # the answer of a line given up as answered: it came after all
                log.info("gantry: a late %r for a line given up as answered", text)
                return None
            return HalFault(f"{text!r} arrived with no line in flight: stream lost")
        sent, _ = self.pending.popleft()
        self._counter.answered()
        self.answer_time = now
        if not self.pending:
            self._all_answered_at = now
        if self._on_answer(sent, line) or line.kind == "ok":
            return None
        return HalFault(
            f"the device answered error:{line.code} ({protocol.error_meaning(line.code)}) to "
            f"{sent.decode().strip()!r}"
        )

    def _report(self, text: str, now: float) -> HalError | None:
        """The caller holds the lock."""
        try:
            status = protocol.parse_status(text, wco=self._wco)
            if self.axes and (status.mpos is None or len(status.mpos) != self.axes):
                raise ValueError(f"{text!r} gives no machine position of {self.axes} axes")
        except ValueError as error:
            self.skipped_reports += 1
            self._garbled_run += 1
            log.info("gantry: skipped a status report that cannot be read: %s", error)
            if self._garbled_run >= GARBLED_IN_A_ROW:
                return HalFault(
                    f"{self._garbled_run} status reports in a row from the device cannot be "
                    f"read, the last: {error}"
                )
            return None
        self._garbled_run = 0
        if "WCO" in status.fields:
            self._wco = tuple(float(v) for v in status.fields["WCO"].split(","))
        self.status = status
        self.status_time = now
        self._on_status(status)
        return None

    def _alarm(self, code: int, now: float) -> HalError:
        """The caller holds the lock."""
        self.alarms.append(code)
        if code in protocol.CRITICAL_ALARMS:
            self.critical_since = now
        return HalFault(
            f"the device raised ALARM:{code} ({protocol.alarm_meaning(code)}); it is locked "
            "until an operator unlocks ($X) or homes ($H) it - never done automatically"
        )

    def _skip(self, text: str, now: float) -> None:
        """A line that cannot be read, after connect: logged, counted, skipped. The caller
        holds the lock."""
        if self._connecting:
            return None
        self.skipped_lines += 1
        if len(text) <= ANSWER_LIKE and not _REPORT_CHARS.intersection(text):
            self._answer_like_at.append(now)
        log.info("gantry: skipped a line that cannot be read: %r", text)
        return None

    def _void_lines(self) -> None:
        """A reset has emptied the device's buffers (or the lines in flight are given up): no
        line is in flight. The caller holds the lock."""
        self.pending.clear()
        self._counter.reset()
        self._all_answered_at = time.monotonic()

    def answers_unread(self) -> int:
        """How many unreadable lines that may have been an answer (``ok`` or ``error:N`` with a
        byte replaced: short, and without a report's or a message's characters) arrived since
        the last time no line was in flight: answers are taken in order, so one lost to noise
        leaves the newest line in flight owed, however long after it came."""
        with self.cond:
            return sum(1 for t in self._answer_like_at if t > self._all_answered_at)

    def give_up_answers(self) -> int:
        """Take every line in flight as answered (their answers were lines that could not be
        read: see the caller); how many. An answer that still comes for one is then no fault."""
        with self.cond:
            count = len(self.pending)
            self._owed += count
            self._void_lines()
            self.answer_time = time.monotonic()
            self.cond.notify_all()
            return count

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
        log.debug("gantry -> %r", data)
        with self._write_lock:
            try:
                self._serial.write(data)
            except (serial.SerialException, OSError) as error:
                self.lost = True
                raise HalFault(f"the serial link to {self.port} broke: {error}") from error

    def wait(self, ready, timeout: float, message: str, *, faults: bool = True) -> None:
        """Wait until ``ready()`` (under the lock), the timeout (HalTimeout), or, with
        ``faults``, a fault (raised). The timeout holds only once the reader has taken in what
        the device sent before it (``_overdue``)."""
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

    def overdue(self, since: float, timeout: float) -> bool:
        """Whether ``timeout`` seconds have passed since ``since`` with the link drained since
        (``_overdue``, without the reader's grace)."""
        with self.cond:
            return time.monotonic() >= since + timeout and (
                self._drained_at >= since + timeout or self.lost
            )

    def _fits(self, line: bytes) -> bool:
        """Whether ``line`` may go out now: room in the device's RX buffer (character counting)
        and fewer than ``lines_in_flight`` lines unanswered. The caller holds the lock."""
        return self._counter.fits(line) and len(self.pending) < self.settings.lines_in_flight

    def send(self, line: bytes, timeout: float | None = None) -> None:
        """Send one line once it fits (``_fits``); HalTimeout after ``timeout`` seconds
        (answer_timeout) without room."""
        timeout = self.settings.answer_timeout if timeout is None else timeout
        with self.cond:
            # Under the lock, so that no line follows a fault the reader has just seen.
            self.wait(lambda: self._fits(line), timeout, self.no_answer_message())
            self._counter.sent(line)
            self.pending.append((line, time.monotonic()))
            self.write(line)

    def no_answer_message(self) -> str:
        oldest = self.pending[0][0].decode().strip() if self.pending else "?"
        return (
            f"no answer from the gantry on {self.port} within "
            f"{self.settings.answer_timeout:g} s to {oldest!r}"
        )

    def wait_answered(self, timeout: float) -> None:
        self.wait(lambda: not self.pending, timeout, self.no_answer_message())

    def ask_status(self) -> float:
        """Send ``?`` unless one went out less than STATUS_INTERVAL ago; when the last one went
        out."""
        with self._write_lock:
            now = time.monotonic()
            if now - self._asked >= STATUS_INTERVAL:
                try:
                    self._serial.write(protocol.STATUS_QUERY)
                except (serial.SerialException, OSError) as error:
                    self.lost = True
                    raise HalFault(f"the serial link to {self.port} broke: {error}") from error
                self._asked = now
            return self._asked

    def poll(self, timeout: float | None = None, *, faults: bool = True) -> protocol.Status:
        """A status report received after this call began, or HalTimeout after ``timeout``
        (answer_timeout) without one. ``?`` goes out at most every STATUS_INTERVAL, and again
        every ASK_AGAIN while one goes unanswered."""
        timeout = self.settings.answer_timeout if timeout is None else timeout
        begun = time.monotonic()
        deadline = begun + timeout
        message = f"no status report from the gantry on {self.port} within {timeout:g} s"
        while True:
            asked = self.ask_status()
            with self.cond:
                answered = self.status_time >= asked
            due = asked + (STATUS_INTERVAL if answered else ASK_AGAIN)
            slice_end = min(due, deadline)
            try:
                self.wait(
                    lambda: self.status_time >= begun,
                    max(slice_end - time.monotonic(), 0.0),
                    message,
                    faults=faults,
                )
                return self.status
            except HalTimeout:
                if time.monotonic() >= deadline:
                    raise HalTimeout(message) from None

    # Resets.
    def soft_reset(self, why: str) -> bool:
        """Soft-reset the device (0x18) and wait for its banner; whether it came. The reset
        voids the device's RX buffer, its planner and every line in flight; it keeps the machine
        position, and raises ALARM:3 only if the head was moving. After ALARM:1 or 2 the reset
        waits for the firmware's pause to end (it discards a reset that comes during it)."""
        log.warning("gantry on %s: soft reset: %s", self.port, why)
        self._wait_alarm_pause()
        with self.cond:
            banners = self._banners
            self.resetting = True
            self._void_lines()
        timeout = self.settings.banner_timeout / RESET_TRIES
        tries = 0
        while tries < RESET_TRIES:  # the byte, or the banner, may be lost on the way
            tries += 1
            try:
                self.write(protocol.SOFT_RESET)
                self.wait(lambda: self._banners > banners, timeout, "no banner", faults=False)
                break
            except HalTimeout:
                continue
            except HalFault:
                break
        if tries > 1 and self._banners > banners:
            self.settle()  # the banner of an earlier try may follow: it is ours too
        with self.cond:
            self.resetting = False
            if self._banners == banners:
                return False
            self.critical_since = self._reset_invited = None
            self.resets += 1
            return True

    def _wait_alarm_pause(self) -> None:
        """After ALARM:1 or 2, until the firmware waits for a reset: its [MSG:Reset to
        continue], or twice ALARM_PAUSE after the alarm where the message is not seen."""
        with self.cond:
            since = self.critical_since
            if since is None:
                return
            until = since + 2 * ALARM_PAUSE
            while self._reset_invited is None and not self.lost:
                left = until - time.monotonic()
                if left <= 0:
                    return
                self.cond.wait(min(left, _WAIT_SLICE))

    def settle(self) -> None:
        """Until the device has said nothing for QUIET seconds (banner_timeout at most)."""
        deadline = time.monotonic() + self.settings.banner_timeout
        while time.monotonic() - self.last_line < QUIET and time.monotonic() < deadline:
            time.sleep(POLL)
