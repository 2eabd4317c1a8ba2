"""One session with a GRBL 1.1 / grblHAL device: the link, the device's status, and the stop
sequence, as the firmware needs them (its sources: ../shared/peers/grbl, protocol.c and serial.c
above all; tests/firmware/ holds the session to them).

The stop sequence:

* **One jog cancel per stop.** A second ``0x85`` that reaches GRBL 1.1 while the first one's hold
  is finishing can leave it at rest, answering ``?``, and parsing no more lines
  (``protocol_exec_rt_suspend``: suspend left at HOLD_COMPLETE | MOTION_CANCEL). So a cancel goes
  out only when none is outstanding: one is outstanding until a status report shows the state
  out of Jog after it. A jog that GRBL runs as a cycle (Run) ignores a cancel and is held (``!``)
  instead, and the hold soft-reset once the head has stopped (no alarm, position kept).
* **Trailing lines run.** Lines still in the device's RX buffer at a cancel are parsed after it
  and run as new jogs (gnea/grbl#95). They are let finish; ``serial.lines_in_flight`` bounds them,
  and the planner's queue is kept below the planner's size (planner.py), so that no line waits
  in the parser with a target fixed at the end of a queue the cancel flushes.
* **At rest** means a status report received after the last line was answered shows Idle (or
  Alarm), no line in flight: a report is made when ``?`` is handled, which can be before lines
  ahead of it are parsed.
* **A device that takes no lines** (at rest, answering ``?``, a line unanswered for
  answer_timeout) gets a cycle start (``~``) first, which clears the suspend above and lets the
  waiting line run; where its answer may have been a line that could not be read, the line is
  taken as answered; only then a soft reset (the fault recorded).
* **Silence and alarms.** A device in ALARM:1 or 2 (it answers nothing, not even ``?``) is
  soft-reset after the firmware's alarm pause, in which a reset is discarded (link.py); one that
  sends nothing for SILENT_RESET answer timeouts likewise. A stopping head that reports motion
  but has not moved for STOP_TIMEOUT gets a cancel of its own (where the first one's hold is
  over), then a soft reset (the fault recorded: the position may be lost).

The watchdog (watchdog.py's rule, this module's thread) cancels the jog when no new step's jogs
follow the last ones for ``motion.watchdog`` seconds, and never inside a step; it then asks for
status reports until the head is at rest, so that the stop is recorded.

State and its writers: the link's fields are the reader thread's, under ``link.cond``; the
cancel's and the stops' state are written under ``link.cond`` too (by the reader's status
callback and by whoever stops); the counts are one ``Tally`` under its own lock.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import threading
import time

import numpy as np

from sagabot.hal.api import HalFault, HalTimeout
from sagabot.hal.gantry import protocol
from sagabot.hal.gantry.bringup import bring_up
from sagabot.hal.gantry.config import GantryConfig
from sagabot.hal.gantry.link import GrblLink
from sagabot.hal.gantry.planner import PlannerQueue
from sagabot.hal.gantry.stats import GantryStats, StopRecord
from sagabot.hal.gantry.watchdog import Watchdog

log = logging.getLogger(__name__)

#: How often the watchdog's thread looks at the clock, seconds.
_POLL = 0.01
#: Seconds a stop waits for a status report at a time.
_STOP_POLL = 0.1
#: Seconds a stopping head may report motion without moving before the stop escalates, and as
#: long again before it gives up.
STOP_TIMEOUT = 1.0
#: Silence, in answer_timeouts, after which a stop soft-resets a device that raised no alarm.
SILENT_RESET = 3
#: Seconds a stream may wait for the planner's queue to move before HalTimeout, and for a status
#: report at a time while it waits.
QUEUE_STALL = 2.0
_QUEUE_POLL = 0.1
#: How long a cycle start is given to wake a device that takes no lines, in answer_timeouts.
_WAKE_SHARE = 0.5
#: Seconds close() waits for the watchdog's thread to end (it wakes every _POLL).
_JOIN_TIMEOUT = 1.0
#: The states in which the head is at rest.
_AT_REST = ("Idle", "Alarm")


class Tally:
    """Counts written by several threads, under one lock."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}

    def add(self, name: str, count: int = 1) -> None:
        with self._lock:
            self._counts[name] = self._counts.get(name, 0) + count

    def __getitem__(self, name: str) -> int:
        with self._lock:
            return self._counts.get(name, 0)


class GrblSession:
    """The session with the device on ``port``: connected on construction, until ``close``.

    Args:
      port: a device path or any pyserial URL.
      config: the gantry's configuration (serial link, mapping, motion).

    Raises:
      HalFault, HalTimeout: the device cannot be brought up as configured; nothing is left open.
    """

    def __init__(self, port: str, config: GantryConfig) -> None:
        self.port = port
        self.config = config
        self.tally = Tally()
        self.watchdog = Watchdog(config.motion.watchdog)
        self.pan_index = config.mapping.pan_index
        #: Where the last line went out, and when.
        self.last_sent: float | None = None
        # The stop under way (under link.cond): its record, whether its cancel is outstanding
        # (no report out of Jog since), and the lines answered after it.
        self._stop: StopRecord | None = None
        self._cancel_outstanding = False
        self._cancel_resets = 0
        self._stops: list[StopRecord] = []
        self._planner = PlannerQueue(np.zeros(3))
        self._halted = threading.Event()
        self._threads_stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.link = GrblLink(
            port,
            config.serial,
            on_fault=lambda: self.halt("fault"),
            on_status=self._status_seen,
            on_answer=self._answered,
        )
        try:
            self.pan_index = bring_up(self.link, config)
        except BaseException:
            self.link.close()
            raise

    def connected(self) -> None:
        """The connection is up: the watchdog watches from now on."""
        self.link.connected()
        self._thread = threading.Thread(target=self._watch, name="gantry-watchdog", daemon=True)
        self._thread.start()

    @property
    def machine_settings(self) -> dict[int, float]:
        return self.link.machine_settings

    def stats(self, **backend: object) -> GantryStats:
        """The session's counts as one value, with the backend's own (``backend``)."""
        with self.link.cond:
            stops = tuple(self._stops) + ((self._stop,) if self._stop is not None else ())
            skipped = (self.link.skipped_reports, self.link.skipped_lines)
        return GantryStats(
            watchdog_trips=self.tally["watchdog_trips"],
            refused_jogs=self.tally["refused_jogs"],
            skipped_reports=skipped[0],
            skipped_lines=skipped[1],
            lost_answers=self.tally["lost_answers"],
            deaf_recoveries=self.tally["deaf_recoveries"],
            stops=stops,
            **backend,
        )

    # Faults.
    def raise_fault(self) -> None:
        self.link.raise_fault()

    @property
    def fault(self) -> Exception | None:
        return self.link.fault

    def fail(self, error: HalFault) -> None:
        self.link.fail(error)

    # Motion.
    @property
    def queue_limit(self) -> int:
        """Blocks planned, not finished, and in flight, at most: a timestep queued ahead of the
        one running (twice motion.jogs_per_step), and always fewer than the device's planner
        holds, so that no line waits in its parser for room (planner.py)."""
        limit = 2 * self.config.motion.jogs_per_step
        blocks = self.link.build.planner_blocks
        return max(1, min(limit, blocks - 1)) if blocks else limit

    def send(self, line: bytes, target: np.ndarray | None) -> None:
        """Send a line (a motion to machine ``target``, or None) once the planner's queue has
        room (``queue_limit``) and the line fits the device's buffer; where the oldest line
        waits longer than answer_timeout, find out why first (``check_answers``)."""
        self._wait_for_queue()
        link = self.link
        try:
            with link.cond:
                link.send(line)
                self._planner.sent(target)
        except HalTimeout:
            self.check_answers()  # a deaf device is woken or named; a busy one waited for
            with link.cond:
                link.send(line)
                self._planner.sent(target)
        self.last_sent = time.monotonic()

    def _wait_for_queue(self) -> None:
        """Until the planner's queue and the lines in flight leave room for one more line,
        asking for status reports (they tell how far the head has got); HalTimeout where the
        queue goes QUEUE_STALL seconds without a block finished."""
        link, limit = self.link, self.queue_limit
        progress, queued = time.monotonic(), math.inf
        while True:
            with link.cond:
                link.raise_fault()
                now_queued = self._planner.queued + len(link.pending)
                if now_queued < limit:
                    return
                if now_queued < queued:
                    progress, queued = time.monotonic(), now_queued
                state = link.status.state if link.status is not None else "unknown"
            if time.monotonic() - progress > QUEUE_STALL:
                raise HalTimeout(
                    f"the gantry on {self.port} finished none of its {now_queued} queued jogs in "
                    f"{QUEUE_STALL:g} s (state {state}): is an axis stalled?"
                )
            with contextlib.suppress(HalTimeout):
                link.poll(_QUEUE_POLL)

    def take_halted(self) -> bool:
        """Whether the head was stopped (a watchdog trip, a fault, a refused jog) since the last
        call: the next step starts from where it is."""
        halted = self._halted.is_set()
        self._halted.clear()
        return halted

    def halt(self, reason: str = "fault") -> None:
        """Stop the motion now (a real-time byte skips the line queue); never raises."""
        self._halted.set()
        self.watchdog.disarm()
        self._cancel(reason)

    def _cancel(self, reason: str) -> None:
        """One jog cancel per stop: none while one is outstanding (a second can deafen GRBL
        1.1). A jog that GRBL runs as a cycle (Run) ignores a cancel: it gets a feed hold. A head
        known to be at rest, with nothing in flight, needs neither. Never raises."""
        link = self.link
        if link.lost:
            return
        with link.cond:
            if link.resetting:
                return
            if self._cancel_resets != link.resets:
                self._cancel_outstanding = False  # a soft reset since has stopped everything
            if self._cancel_outstanding:
                return
            status, now = link.status, time.monotonic()
            if self.last_sent is None or self._at_rest():
                return  # no motion of ours since connect, or the head is at rest
            run = status is not None and status.state == "Run"
            self._cancel_outstanding = not run
            self._cancel_resets = link.resets
            if self._stop is None:
                self._stop = StopRecord(reason, self.last_sent, now)
        log.debug("gantry: %s for a stop (%s)", "feed hold" if run else "jog cancel", reason)
        with contextlib.suppress(HalFault):
            link.write(protocol.FEED_HOLD if run else protocol.JOG_CANCEL)

    def _at_rest(self) -> bool:
        """Whether the last status report, received after the last answer, shows the head at
        rest with no line in flight. The caller holds link.cond."""
        link = self.link
        status = link.status
        return (
            status is not None
            and status.state in _AT_REST
            and not link.pending
            and link.status_time > link.answer_time
        )

    # What the reader tells.
    def _status_seen(self, status: protocol.Status) -> None:
        """Each status report, as the reader takes it in (under link.cond)."""
        mpos = status.mpos
        if mpos is not None and len(mpos) > self.pan_index:
            position = np.array([mpos[0], mpos[1], mpos[self.pan_index]])
            if status.state in _AT_REST:
                self._planner.idle(position, len(self.link.pending))
            else:
                self._planner.measured(position)
        if status.state != "Jog":
            self._cancel_outstanding = False  # the cancel's hold, if any, is over
        if self._stop is not None and self._at_rest():
            self._stops.append(dataclasses.replace(self._stop, rest=self.link.status_time))
            self._stop = None

    def _answered(self, sent: bytes, line: protocol.Line) -> bool:
        """Each answer, as the reader takes it in (under link.cond); whether an error is dealt
        with here. GRBL that started the jog before as a cycle (the planner ran dry while it was
        planned) refuses a step's jogs ($J=G91; a reset's move is G53) with error:8 until that
        ends: nothing moved that was not commanded, and the next step stops the cycle and
        carries on from where the head is."""
        self._planner.answered()
        if self._stop is not None:
            self._stop = dataclasses.replace(self._stop, lines_after=self._stop.lines_after + 1)
        if not (line.kind == "error" and line.code == 8 and sent.startswith(b"$J=G91")):
            return False
        self.tally.add("refused_jogs")
        self._halted.set()
        log.info("gantry: jog refused while a cycle ran (error:8): %s", sent)
        return True

    def _end_stop(self) -> None:
        """The stop under way ends unseen at rest (a soft reset, a lost link)."""
        with self.link.cond:
            if self._stop is not None:
                self._stops.append(self._stop)
                self._stop = None

    # Status.
    def measured(self, max_age: float) -> np.ndarray:
        """(3,) machine X, Y and pan from a status report at most ``max_age`` s old."""
        link = self.link
        status = link.status
        if status is None or time.monotonic() - link.status_time > max_age:
            status = link.poll()
        mpos = status.mpos
        return np.array([mpos[0], mpos[1], mpos[self.pan_index]])

    # Lines that get no answer.
    def check_answers(self) -> None:
        """If the oldest unanswered line has waited longer than answer_timeout (with the link
        drained since): HalTimeout where the device answers no status query either; where it
        is moving, the line waits for room in the planner and gets one more answer_timeout; at
        rest, the device is woken (``_unstick``)."""
        link, timeout = self.link, self.config.serial.answer_timeout
        with link.cond:
            if not link.pending:
                return
            since = link.pending[0][1]
            message = link.no_answer_message()
        if not link.overdue(since, timeout):
            return
        try:
            status = link.poll()
        except HalTimeout:
            raise HalTimeout(message) from None
        if status.state in ("Jog", "Run", "Hold"):
            if time.monotonic() < since + 2 * timeout:
                return
            raise HalTimeout(f"{message}, while the device is in {status.state}")
        self._unstick()
        self.raise_fault()

    def _unstick(self) -> bool:
        """The oldest line has gone unanswered for answer_timeout with the device at rest and
        answering status queries. A cycle start first (it wakes GRBL 1.1 left deaf by a jog
        cancel; the waiting line then runs); where no answer comes and as many lines that may
        have been answers could not be read since the last time every line was answered
        (link.answers_unread), their answers were those: the lines in flight are taken as
        answered; else a soft reset, and the fault recorded. Whether it was settled without a
        reset."""
        link, timeout = self.link, self.config.serial.answer_timeout
        with link.cond:
            if not link.pending:
                return True
            sent, since = link.pending[0]
        log.warning("gantry: no answer to %r while at rest: a cycle start (~)", sent)
        with contextlib.suppress(HalFault):
            link.write(protocol.CYCLE_START)
        with contextlib.suppress(HalTimeout):
            link.wait(
                lambda: not link.pending or link.pending[0][1] != since,
                _WAKE_SHARE * timeout,
                "no answer",
                faults=False,
            )
        with link.cond:
            woken = not link.pending or link.pending[0][1] != since
        if woken:
            self.tally.add("deaf_recoveries")
            log.warning("gantry: the device took lines again after a cycle start")
            return True
        with link.cond:
            owed = len(link.pending)
        if 0 < owed <= link.answers_unread():
            count = link.give_up_answers()
            self.tally.add("lost_answers", count)
            log.warning(
                "gantry: %d line(s) taken as answered: their answers could not be read", count
            )
            return True
        reset = link.soft_reset(f"no answer to {sent.decode().strip()!r} while stopped")
        self._end_stop()
        self.fail(
            HalFault(
                f"no answer from the gantry on {self.port} within {timeout:g} s to "
                f"{sent.decode().strip()!r}, though it "
                "answers status queries and is not moving, and a cycle start did not wake it: "
                "the line was lost on the way; it was soft-reset"
                + ("" if reset else " but sent no banner after it")
                + ": motion is stopped and the machine position kept"
            )
        )
        return False

    # The stop sequence.
    def stop_and_wait(self, reason: str = "stop") -> None:
        """Stop the motion and wait until the head is at rest (``_at_rest``), or the device
        has been soft-reset (which stops the steppers at once and voids every line in flight).

        One cancel (``_cancel``); trailing lines run out. A held cycle (Hold:0) is soft-reset
        once stopped. A device in ALARM:1 or 2 is soft-reset after the firmware's alarm pause; one
        silent for SILENT_RESET answer_timeouts likewise (it cannot be confirmed stopped; what it
        holds ends within the queue limit anyway, and a device merely slow to answer would raise
        ALARM:3 at a reset). One at rest that takes no lines is woken (``_unstick``). A head
        whose reported position has not changed for STOP_TIMEOUT while it still reports motion
        gets a cancel of its own, where the last one's hold is over, then after as long again a
        soft reset, the fault recorded (a stalled axis: the position may be lost). HalTimeout
        where not even that gets an answer."""
        link, serial = self.link, self.config.serial
        self._cancel(reason)
        started = time.monotonic()
        moved, where, escalated = started, None, False
        while True:
            status = None
            with contextlib.suppress(HalTimeout):
                status = link.poll(_STOP_POLL, faults=False)
            now = time.monotonic()
            if status is None:
                quiet = now - max(link.last_line, started) >= SILENT_RESET * serial.answer_timeout
                if link.critical_since is not None or quiet:
                    self._reset_to_stop("it sends nothing, not even a status report")
                    return
                continue
            state = status.state if status.substate is None else f"{status.state}:{status.substate}"
            with link.cond:
                rest, pending = self._at_rest(), bool(link.pending)
            if rest:
                return
            if status.state in _AT_REST and pending:
                with link.cond:
                    since = link.pending[0][1] if link.pending else now
                if link.overdue(since, serial.answer_timeout) and not self._unstick():
                    return  # soft-reset, and the fault recorded
                continue
            if state == "Hold:0":
                self._reset_to_stop("a held cycle is flushed so (stopped: no alarm)")
                return
            if status.state == "Run":
                self._cancel(reason)  # a feed hold: a jog cancel does nothing to a cycle
            if status.mpos != where:
                moved, where = now, status.mpos
            if now - moved > STOP_TIMEOUT:
                if not escalated:
                    escalated, moved = True, now
                    self._cancel(reason)  # only if the last cancel's hold is over
                    continue
                stalled = 2 * STOP_TIMEOUT
                self._reset_to_stop(f"the head reports {state} but has not moved for {stalled:g} s")
                self.fail(
                    HalFault(
                        f"the gantry on {self.port} reports {state} but its head has not moved for "
                        f"{stalled:g} s after a jog cancel (a stalled axis?); it was soft-reset, "
                        "which stops the steppers at once: its position may be lost, home it ($H)"
                    )
                )
                return

    def _reset_to_stop(self, why: str) -> None:
        """Soft-reset the device to stop it; HalTimeout if not even that gets an answer."""
        reset = self.link.soft_reset(why)
        self._end_stop()
        if not reset:
            raise HalTimeout(
                f"the gantry on {self.port} sent no banner within "
                f"{self.config.serial.banner_timeout:g} s of a soft reset ({why}): it may still "
                "be moving, use its emergency stop"
            )

    # The watchdog.
    def _watch(self) -> None:
        """The watchdog's thread: no new step's jogs for ``motion.watchdog`` seconds after the
        last ones were sent cancels the jog; then, until the head is at rest or a step takes
        over, status reports are asked for (the reader records the stop)."""
        settling = False
        while not self._threads_stop.wait(_POLL):
            if self.watchdog.check(lambda: self.halt("watchdog")):
                self.tally.add("watchdog_trips")
                settling = True
                log.info(
                    "gantry watchdog: no new jogs %.2f s after the last step's, jog cancelled",
                    self.watchdog.limit,
                )
            if not settling:
                continue
            link = self.link
            with link.cond:
                over = self._stop is None or link.fault is not None or link.resetting
            if over or self.watchdog.in_step:
                settling = False  # at rest, or the step (or the fault's handling) takes over
                continue
            with contextlib.suppress(HalFault):
                link.ask_status()

    # Closing.
    def close(self) -> None:
        """Stop the head (``stop_and_wait``), then the watchdog and the link. A stop that
        cannot be confirmed over a broken link is said with the fault."""
        try:
            self.stop_and_wait("stop")
        except HalFault:
            if not self.link.lost:
                self.release()
                raise
        except HalTimeout as error:
            self.release()
            if self.link.fault is None:
                raise
            raise HalTimeout(f"{error}; this after the fault: {self.link.fault}") from error
        if self.link.lost:
            log.error(
                "gantry link lost: motion could not be stopped from here; the device stops "
                "when its planner runs dry (at most two control timesteps of jogs)"
            )
        self.release()

    def release(self) -> None:
        """End the watchdog's thread and close the link; never raises."""
        self._end_stop()
        self._threads_stop.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=_JOIN_TIMEOUT)
        self.link.close()
