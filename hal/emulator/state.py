"""The emulated GRBL's real-time state (``SystemState``): what 1.1h keeps in ``sys`` (the
state, the suspend flags) and where its main loop is (reading, parsing, blocked on the planner,
stopped by an alarm or a reset), changed as protocol.c's protocol_exec_rt_system changes them on
a feed hold, a cycle start, a jog cancel, an alarm and a reset. The machine (machine.py) does
what follows: it prints, halts the planner, restarts.

States Idle, Run, Jog, Hold:0/1, Alarm. A jog cancel (0x85, or ``!`` in Jog) decelerates in Jog
with no line parsed meanwhile (``?`` is answered), then flushes the planner (not the RX buffer)
and goes Idle; 0x85 outside Jog does nothing, and a second one while decelerating leaves the
device deaf (``deaf_on_repeated_cancel``, on by default) until ``~`` or 0x18. A jog being planned
(the last ``plan_time`` of its line's time) as the previous jog runs dry starts through auto cycle
start as Run: ``$J=`` then gets error:8 and 0x85 is ignored until that block ends. A jog line in
flight at a cancel runs after it with the target it was parsed with (gnea/grbl#95).
"""

from __future__ import annotations

import math
from typing import Literal

from sagabot.hal.gantry.protocol import CRITICAL_ALARMS

# What the main loop is doing.
READY = "ready"  # reading lines
PARSING = "parsing"  # a line taken up, answered at due
BLOCKED = "blocked"  # a parsed motion line waits for room in the planner or the end of a suspend
DELAY = "delay"  # the delay after an ALARM:N line, until due
CRITICAL = "critical"  # ALARM:1/2: nothing but 0x18
RESTART = "restart"  # a soft reset: the banner at due
#: Alarms GRBL raises through a reset of its own (reset while moving, homing failures): the
#: banner and the unlock message follow.
RESET_ALARMS = frozenset({3, 6, 7, 8, 9, 10})
#: What the machine does when it comes to rest: flush the planner at the end of a jog cancel,
#: or raise ALARM:2 at the end of a soft limit's hold.
Rest = Literal["cancelled", "soft limit"]


class SystemState:
    """GRBL's ``sys.state`` and ``sys.suspend``, and the main loop's phase, on the machine's
    clock (times in seconds).

    Args:
      name: the state at power-up (Idle, or Alarm on a device with homing enabled).
    """

    def __init__(self, name: str) -> None:
        #: Idle, Run, Jog, Hold or Alarm.
        self.name = name
        #: A feed hold has brought the machine to a stop (SUSPEND_HOLD_COMPLETE): Hold:0.
        self.hold_complete = False
        #: A jog cancel is decelerating (SUSPEND_JOG_CANCEL).
        self.cancelling = False
        #: When the last hold or jog cancel began.
        self.hold_at = -math.inf
        #: A G-code move beyond travel waits for the machine to stop (then ALARM:2).
        self.soft_limit = False
        #: A second jog cancel came while one decelerated: deaf once it has stopped.
        self.deaf_pending = False
        #: The deaf_on_repeated_cancel fault struck: no line is parsed until ~ or 0x18.
        self.deaf = False
        #: Times the deaf fault struck since power-up.
        self.deafened = 0
        #: When the planner last ran dry (EXEC_CYCLE_STOP).
        self.ran_dry_at = -math.inf
        #: What the main loop is doing: READY, PARSING, BLOCKED, DELAY, CRITICAL or RESTART.
        self.phase = READY
        #: When the phase ends: a line's answer (PARSING), an alarm's delay, a restart's banner.
        self.due = math.inf
        self._after_delay = READY  # the phase an alarm's delay ends in
        self._aborted = False  # a line in flight at an alarm or reset, answered ok later

    @property
    def looping(self) -> bool:
        """Whether the main loop runs: not in an alarm's delay, a critical alarm or a restart."""
        return self.phase not in (DELAY, CRITICAL, RESTART)

    @property
    def suspended(self) -> bool:
        """Whether the main loop sits in GRBL's suspend loop: a jog cancel decelerating, a
        completed feed hold, or the suspend a repeated jog cancel leaves (deaf)."""
        return self.cancelling or self.deaf or (self.name == "Hold" and self.hold_complete)

    @property
    def moving(self) -> bool:
        """Whether motion runs: Run, Jog, or a feed hold still decelerating."""
        return self.name in ("Run", "Jog") or (self.name == "Hold" and not self.hold_complete)

    @property
    def holding(self) -> bool:
        """Whether a feed hold or a jog cancel is in effect: motion brakes to a stop."""
        return self.cancelling or self.name == "Hold"

    def feed_hold(self, now: float) -> None:
        """``!``: a jog cancelled, a run held, an idle machine put in a completed hold."""
        if self.name == "Jog":
            self._cancel(now, deafens=False)  # a feed hold cancels a jog
        elif self.name == "Run":
            self.begin_hold(now)
        elif self.name == "Idle":
            self.name, self.hold_complete = "Hold", True

    def begin_hold(self, now: float) -> None:
        """A feed hold on a running machine: Hold:1 until it has stopped."""
        self.name, self.hold_complete = "Hold", False
        self.hold_at = now

    def jog_cancel(self, now: float, *, deaf_fault: bool) -> None:
        """0x85: a jog decelerates to a stop; a second one meanwhile leaves the device deaf
        where ``deaf_fault`` (deaf_on_repeated_cancel) is on. Nothing outside Jog."""
        if self.name == "Jog":
            self._cancel(now, deafens=deaf_fault)

    def _cancel(self, now: float, *, deafens: bool) -> None:
        if not self.cancelling:
            self.cancelling = True
            self.hold_at = now
        elif deafens:
            self.deaf_pending = True
        # Otherwise GRBL's "already holding" guard: nothing.

    def cycle_start(self, *, queued: bool) -> None:
        """``~``: the deaf suspend cleared (a line that was waiting runs), else a completed hold
        resumed, as Run if blocks are ``queued``."""
        if self.deaf:
            self.deaf = False
        elif self.name == "Hold" and self.hold_complete:
            self.hold_complete = False
            self.name = "Run" if queued else "Idle"

    def auto_cycle_start(self, *, queued: bool) -> bool:
        """A queued block and nothing running it: Run (protocol_auto_cycle_start). Whether it
        started."""
        if self.name == "Idle" and queued and not self.cancelling:
            self.name = "Run"
            return True
        return False

    def start_jog(self, planning_since: float) -> None:
        """A jog's block queued: jog_execute starts it from Idle. If the previous jog ran dry
        after ``planning_since`` (while this one was being planned), GRBL saw Jog there and left
        the block to auto cycle start, which runs it as Run."""
        if self.name == "Idle":
            self.name = "Run" if self.ran_dry_at > planning_since else "Jog"

    def soft_limit_hit(self, now: float) -> bool:
        """A G-code target beyond travel (limits_soft_check): a run is held to a stop, then
        ALARM:2. Whether ALARM:2 comes at once (nothing is decelerating)."""
        self.soft_limit = True
        if self.name == "Run":
            self.begin_hold(now)
            return False
        return not (self.name == "Hold" and not self.hold_complete)

    def came_to_rest(self, when: float, *, dry: bool) -> Rest | None:
        """The machine came to rest at ``when``: a jog cancel ends in Idle (deaf if a second
        one came: a line waiting for the cancel to end waits on, until ~ or 0x18), a feed hold
        completes (a soft limit's hold ends in ALARM:2), or the planner ran dry (``dry``,
        EXEC_CYCLE_STOP): a run or jog ends in Idle. What the machine is to do, if anything."""
        if self.cancelling:
            self.name = "Idle"
            if self.deaf_pending and not self.deaf:
                self.deaf, self.deafened = True, self.deafened + 1
            return "cancelled"
        if self.name == "Hold":
            if self.soft_limit:
                return "soft limit"
            self.hold_complete = True
        elif dry:
            self.ran_dry_at = when
            if self.name in ("Run", "Jog"):
                self.name = "Idle"
        return None

    def halted(self) -> None:
        """Motion stopped at once (a reset, an alarm, the end of a jog cancel): no cancel or
        pending soft limit left, a hold complete."""
        self.cancelling = self.soft_limit = self.deaf_pending = False
        if self.name == "Hold":
            self.hold_complete = True

    def alarm(self, code: int, due: float) -> None:
        """ALARM:code, motion halted: Alarm, a line in flight aborted (answered ok later), the
        main loop stopped until ``due``. The delay ends in the wait for 0x18 (ALARM:1 and 2 are
        critical), a restart (RESET_ALARMS) or, locked, in reading lines again."""
        self._aborted = self._aborted or self.phase in (PARSING, BLOCKED)
        self.name = "Alarm"
        self.phase, self.due = DELAY, due
        if code in CRITICAL_ALARMS:
            self._after_delay = CRITICAL
        elif code in RESET_ALARMS:
            self._after_delay = RESTART
        else:
            self._after_delay = READY

    def soft_reset(self, due: float) -> bool:
        """0x18 (mc_reset): the restart at ``due``. Whether ALARM:3 must come first (the machine
        was moving)."""
        if self.phase == RESTART:
            return False
        if self.phase == DELAY:
            # An alarm's reset flag is still set (a critical alarm clears it after the delay,
            # losing this one); a locking alarm's delay ends in the restart instead.
            if self._after_delay == READY:
                self._after_delay = RESTART
            return False
        if self.moving:
            return True
        self._aborted = self._aborted or self.phase in (PARSING, BLOCKED)
        self.phase, self.due = RESTART, due
        return False

    def end_delay(self) -> str:
        """An alarm's delay over: the phase it ends in (CRITICAL, RESTART or READY)."""
        self.phase = self._after_delay
        return self.phase

    def answer_aborted(self) -> bool:
        """Whether a line aborted by an alarm or a reset is yet to be answered ok (as it is
        now)."""
        aborted, self._aborted = self._aborted, False
        return aborted

    def reset(self) -> None:
        """GRBL's main() after a reset: not deaf, Idle unless in Alarm (which a reset keeps), the
        main loop reading lines."""
        self.deaf = False
        if self.name != "Alarm":
            self.name, self.hold_complete = "Idle", False
        self.phase = READY
