"""A motion watchdog's rule, apart from any thread or clock: motion commanded and then no new
command for ``limit`` seconds means the controller has stopped, and the motion must stop too.

The clock starts when a step's commands have all been sent, and the watchdog never fires while a
step is still being given: a step that waits for room in the device's receive buffer, or for the
end of its timestep, is still commanding. The backend's thread calls ``Watchdog.check``
every few milliseconds; tests drive the rule on a clock of their own.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable


class Watchdog:
    """Whether commanded motion has gone without a new command for longer than ``limit``.

    A step calls ``begin`` as it starts, ``sent`` once its commands are out (the clock
    starts) and ``end`` as it returns.

    Args:
      limit: seconds, > 0.
      clock: seconds, monotonic (``time.monotonic`` unless a test gives its own).
    """

    def __init__(self, limit: float, *, clock: Callable[[], float] = time.monotonic) -> None:
        number = isinstance(limit, int | float) and not isinstance(limit, bool)
        if not (number and math.isfinite(limit) and limit > 0):
            raise ValueError(f"the watchdog limit must be a number of seconds > 0, got {limit!r}")
        self.limit = float(limit)
        self._clock = clock
        self._since: float | None = None
        self._in_step = False
        # Held while the motion is being stopped, so that a step that begins meanwhile follows
        # the stop instead of being cut by it. Reentrant: stop() may disarm.
        self._lock = threading.RLock()

    @property
    def armed(self) -> bool:
        """Whether commanded motion is being watched."""
        return self._since is not None

    @property
    def in_step(self) -> bool:
        """Whether a step is under way (between ``begin`` and ``end``)."""
        return self._in_step

    def begin(self) -> None:
        """A step begins: nothing is watched until its commands are out. If the watchdog is
        stopping the motion at this moment, this waits until it has."""
        with self._lock:
            self._since = None
            self._in_step = True

    def sent(self) -> None:
        """The step's commands are out and their motion is under way: the clock starts."""
        with self._lock:
            self._since = self._clock()

    def end(self) -> None:
        """The step returns to the controller: from now on the watchdog may fire."""
        with self._lock:
            self._in_step = False

    def disarm(self) -> None:
        """The motion has been stopped: nothing to watch."""
        with self._lock:
            self._since = None

    def check(self, stop: Callable[[], None]) -> bool:
        """If armed motion has gone ``limit`` seconds without a new command and no step is
        under way, call ``stop()`` (once: the watchdog disarms) and return True."""
        with self._lock:
            since = self._since
            if since is None or self._in_step or self._clock() - since <= self.limit:
                return False
            self._since = None
            stop()
            return True
