"""The planner queue the gantry session keeps (hal/gantry/planner.py): blocks planned and not
finished, found from the head's reported position along the jogs' targets. Pure: no device."""

import numpy as np
import pytest

from sagabot.hal.gantry.planner import PlannerQueue

START = np.array([200.0, 200.0, 0.0])


def queue_of(*targets):
    """A queue whose lines to ``targets`` have all been planned (answered)."""
    queue = PlannerQueue(START)
    for target in targets:
        queue.sent(np.array(target, dtype=float))
    for _ in targets:
        queue.answered()
    return queue


def test_only_answered_lines_are_planned():
    queue = PlannerQueue(START)
    queue.sent(np.array([201.0, 200.0, 0.0]))
    queue.sent(np.array([202.0, 200.0, 0.0]))
    assert queue.queued == 0  # in flight: parsed later, maybe after a cancel
    queue.answered()
    assert queue.queued == 1


@pytest.mark.parametrize(
    ("position", "queued"),
    [
        ([200.0, 200.0, 0.0], 4),  # not started: the first block is the one it is on
        ([200.5, 200.0, 0.0], 4),
        ([201.0, 200.0, 0.0], 4),  # at the first block's end: still counted (the earliest)
        ([201.4, 200.0, 0.0], 3),
        ([202.9, 200.0, 0.0], 2),
        ([203.5, 200.0, 0.0], 1),
        ([204.0, 200.0, 0.0], 1),  # at the end: the last block is kept until the device rests
    ],
)
def test_blocks_the_head_has_passed_are_finished(position, queued):
    queue = queue_of(*([200.0 + k, 200.0, 0.0] for k in range(1, 5)))
    queue.measured(np.array(position))
    assert queue.queued == queued


def test_a_path_that_turns_back_is_followed_block_by_block():
    """Out and back along X, then a pan turn: the head's position on the way back is nearest the
    way-back blocks only once the blocks of the way out are behind it."""
    queue = queue_of(
        [201.0, 200.0, 0.0], [202.0, 200.0, 0.0], [201.0, 200.0, 0.0], [201.0, 200.0, 9.0]
    )
    queue.measured(np.array([201.5, 200.0, 0.0]))
    assert queue.queued == 3  # on the second block (the first one it is nearest)
    queue.measured(np.array([201.8, 200.0, 0.0]))
    assert queue.queued == 3
    queue.measured(np.array([201.0, 200.0, 4.5]))
    assert queue.queued == 1


def test_the_queue_never_runs_backwards():
    queue = queue_of([201.0, 200.0, 0.0], [202.0, 200.0, 0.0], [203.0, 200.0, 0.0])
    queue.measured(np.array([202.5, 200.0, 0.0]))
    assert queue.queued == 1
    queue.measured(np.array([200.2, 200.0, 0.0]))  # a stale or garbled-looking report
    assert queue.queued == 1


def test_idle_empties_the_planner_and_keeps_only_the_lines_still_in_flight():
    queue = PlannerQueue(START)
    for k in range(1, 5):
        queue.sent(np.array([200.0 + k, 200.0, 0.0]))
    queue.answered()
    queue.answered()
    queue.idle(np.array([201.3, 200.0, 0.0]), in_flight=1)  # a reset voided one of the two
    assert queue.queued == 0
    queue.answered()  # the answer of the newest line: its block starts where the head rests
    assert queue.queued == 1
    queue.measured(np.array([203.9, 200.0, 0.0]))
    assert queue.queued == 1


def test_lines_that_move_nothing_are_answered_but_never_planned():
    queue = PlannerQueue(START)
    queue.sent(None)  # $$, $X: no block
    queue.sent(np.array([201.0, 200.0, 0.0]))
    queue.answered()
    assert queue.queued == 0
    queue.answered()
    assert queue.queued == 1
