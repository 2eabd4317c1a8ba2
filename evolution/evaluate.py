"""Evaluating genotypes: every individual's trials as one batch of robots behind the HAL.

A population of P individuals with T trials each is one sim backend of N = P x T robots: robot
p * T + t is individual p's trial t, set up by its draws (``Task.draw``: start pose, wall height,
noise seed), run by the one trial loop (``sagabot.evolution.trial.run_trial``) and scored by the
task. The scores depend only on the genotypes and those draws, never on how the population is
split into batches or workers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from sagabot.evolution.controller.batch import evolved
from sagabot.evolution.controller.genotype import Genotype
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.task import PAPER_TASK, Task, TrialDraws
from sagabot.evolution.trial import Observer, Progress, run_trial
from sagabot.hal.api import Backend
from sagabot.hal.sim import SimBackend
from sagabot.model.params import ACCEPT_RANGE

#: Groups the robots of an evaluation run in (``run_trial``): with more than one, a group's
#: physics steps in the background while the next group's sensors are read and its networks
#: step. One: on this project's two busy cores two groups measured some 5% slower than all the
#: robots stepped at once (docs/results/benchmarks.md); ``sagabot bench evaluation`` times both.
GROUPS = 1


def evaluate(
    genotypes: Sequence[Genotype],
    draws: TrialDraws,
    *,
    task: Task = PAPER_TASK,
    params: NetworkParams | None = None,
    backend: Backend | None = None,
    progress: Callable[[int, int], None] | None = None,
    observers: Sequence[Observer] = (),
    groups: int = GROUPS,
    max_accept: float = ACCEPT_RANGE[1],
) -> np.ndarray:
    """(P, T) trial scores E of P genotypes under their draws.

    Args:
      genotypes: the P individuals.
      draws: their trials, shaped (P, T, ...).
      task: the trial length, E's constants and the world (the run's ``[trials]``,
        ``[fitness]`` and ``[world]``).
      params: the network constants.
      backend: N = P x T robots to run on, in the task's world (made, and closed, here if
        None).
      progress: called as progress(t, steps) before each timestep.
      observers: watch the trial as well (a ``TraceRecorder`` keeps every step).
      groups: groups of robots pipelined in the trial loop; the scores do not depend on it.
      max_accept: the eyes' widest acceptance angle, radians (``genotype.max_accept``).
    """
    p, t = draws.shape
    if len(genotypes) != p:
        raise ValueError(f"{len(genotypes)} genotypes but draws for {p} individuals")
    controller = evolved(genotypes, draws.network_keys(), params, trials=t, max_accept=max_accept)
    if progress is not None:
        observers = (*observers, Progress(progress, task.steps))
    world = getattr(getattr(backend, "world", None), "config", task.world)
    if world != task.world:
        raise ValueError(
            f"the backend simulates another world ({world}) than the task's ({task.world})"
        )
    robots = SimBackend(p * t, config=task.world) if backend is None else backend
    try:
        trace = run_trial(
            robots, controller, task, draws, observers=observers, activity=False, groups=groups
        )
    finally:
        if backend is None:
            robots.close()
    return trace.score.reshape(p, t)
