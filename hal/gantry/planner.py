"""The motion the device's planner holds, as far as the head's measured position tells: the
blocks of the jog lines it has planned (answered) and the head has not yet finished.

Why it is kept: GRBL 1.1 answers a line once it is planned, and a line that finds the planner
full waits inside the parser with its target already fixed (planned relative to the end of the
queue). Cancelled, the queue is flushed, but that line is then planned from where the head
stopped to its fixed target and runs the whole flushed distance again (gnea/grbl#95; grbl-sim at
a third to two thirds of real time fills its 15 blocks within a second). A stream that keeps the
queue below the planner's size never has a line waiting there, and a stop then ends within the
deceleration and the few lines in flight.

No I/O: the session feeds it what it sends, what the device answers and each reported position.
"""

from __future__ import annotations

import collections

import numpy as np


class PlannerQueue:
    """Blocks planned and not finished, found from the head's position along the targets.

    Each line sent is one block from the previous target to its own (machine X, Y and pan);
    the block the head is on is the one whose segment lies nearest to the reported position
    (the first of them, where two touch), and those before it are finished.

    Args:
      position: (3,) the machine position where the first block starts.
    """

    def __init__(self, position: np.ndarray) -> None:
        self._start = np.asarray(position, dtype=np.float64).copy()
        # Targets of lines planned and not finished (oldest first), then of lines in flight.
        self._planned: collections.deque[np.ndarray] = collections.deque()
        self._in_flight: collections.deque[np.ndarray | None] = collections.deque()

    @property
    def queued(self) -> int:
        """Blocks planned (answered) that the head has not finished, the one it is on included."""
        return len(self._planned)

    def sent(self, target: np.ndarray | None) -> None:
        """A line went out: a motion to ``target`` (3,), or None for a line that moves
        nothing."""
        if target is not None:
            target = np.asarray(target, dtype=np.float64).copy()
        self._in_flight.append(target)

    def answered(self) -> None:
        """The oldest line in flight was answered: planned (ok), or refused (its block never
        runs, which ``idle`` then settles)."""
        if self._in_flight:
            target = self._in_flight.popleft()
            if target is not None:
                self._planned.append(target)

    def measured(self, position: np.ndarray) -> None:
        """A status report put the head at ``position`` (3,): drop the blocks it has finished."""
        if not self._planned:
            return
        here = np.asarray(position, dtype=np.float64)
        starts = [self._start, *list(self._planned)[:-1]]
        distances = [
            _segment_distance(here, a, b) for a, b in zip(starts, self._planned, strict=True)
        ]
        on = int(np.argmin(distances))
        for _ in range(on):
            self._start = self._planned.popleft()

    def idle(self, position: np.ndarray, in_flight: int) -> None:
        """The device reports Idle (or Alarm) at ``position`` with ``in_flight`` lines still
        unanswered: its planner is empty (the queue ran dry, a cancel or a reset flushed it),
        and only the newest lines sent can still be answered (a reset voids the rest)."""
        self._start = np.asarray(position, dtype=np.float64).copy()
        self._planned.clear()
        while len(self._in_flight) > in_flight:
            self._in_flight.popleft()


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from ``point`` to the segment from ``a`` to ``b`` (machine units)."""
    along = b - a
    length = float(along @ along)
    share = 0.0 if length == 0 else float(np.clip((point - a) @ along / length, 0.0, 1.0))
    return float(np.linalg.norm(point - (a + share * along)))
