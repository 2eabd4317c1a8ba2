"""Where evaluation runs: in this process, or split across a local process pool (on a Ray
cluster: ray_cluster.py).

Evaluation is the only heavy part of a generation. An executor takes the genotypes and their
trial draws and returns the (P, T) scores; since every robot's noise is its own and the draws
are made before the split, the scores are identical whatever the executor or worker count
(tests/test_executor.py). Workers are sent only genotypes (as JSON-able data), draws and the
network and fitness constants; each builds its own world.

Executors are context managers: leaving the ``with`` block, however it ends, closes them (their
worker processes, a Ray cluster they started).
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import itertools
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Protocol, Self

import numpy as np

from sagabot.evolution.controller.genotype import Genotype
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.task import Task, TrialDraws
from sagabot.hal.sim import SimBackend
from sagabot.model.params import ACCEPT_RANGE, WorldParams


def _follow_parent(parent: int) -> None:
    """In a pool worker: die with the process that made the pool, even if it is SIGKILLed
    (otherwise orphaned workers would idle on forever)."""
    if sys.platform.startswith("linux"):
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    if os.getppid() != parent:  # it died before prctl took effect
        os._exit(1)


def process_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """A pool of ``workers`` processes, started by spawn: they start clean, without this
    process's MuJoCo threads, and are its own children, so that they follow it if it is killed."""
    return concurrent.futures.ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_follow_parent,
        initargs=(os.getpid(),),
    )


# A worker process keeps its worlds, one per batch size and world, from call to call.
_WORLDS: dict[tuple[int, WorldParams], SimBackend] = {}


def evaluate_chunk(
    genotypes: list[dict[str, str]],
    draws: TrialDraws,
    task: Task,
    params: NetworkParams,
    nthread: int,
    *,
    max_accept: float = ACCEPT_RANGE[1],
) -> np.ndarray:
    """A worker's part: rebuild the genotypes and evaluate them on a world of its own."""
    individuals = [Genotype.from_dict(g) for g in genotypes]
    key = (len(individuals) * draws.seeds.shape[1], task.world)
    if key not in _WORLDS:
        _WORLDS[key] = SimBackend(key[0], config=task.world, nthread=nthread)
    return evaluate(
        individuals, draws, task=task, params=params, backend=_WORLDS[key], max_accept=max_accept
    )


class Executor(Protocol):
    """What evaluates a generation: ``evaluate`` as ``LocalExecutor.evaluate``."""

    def evaluate(
        self,
        genotypes: Sequence[Genotype],
        draws: TrialDraws,
        *,
        task: Task,
        params: NetworkParams,
        progress: Callable[[int, int], None] | None = None,
        max_accept: float = ACCEPT_RANGE[1],
    ) -> np.ndarray: ...

    def close(self) -> None:
        """Release what it holds (processes, a cluster it started); safe to call again."""

    def __enter__(self) -> Self: ...

    def __exit__(self, *exc: object) -> None:
        """Close, whatever ended the block."""


class LocalExecutor:
    """Evaluation here (``workers`` = 1: one batch on the simulator's thread pool) or in a pool
    of ``workers`` processes, each stepping its share of the population on one thread.

    Args:
      workers: processes; 0 means one per CPU.
    """

    def __init__(self, workers: int = 1) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise ValueError(f"workers must be an integer >= 0 (0: one per CPU), got {workers!r}")
        self.workers = workers or os.cpu_count() or 1
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        # In this process too, a world is built once per batch size and world, not every
        # generation.
        self._worlds: dict[tuple[int, WorldParams], SimBackend] = {}

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        for world in self._worlds.values():
            world.close()
        self._worlds.clear()

    def evaluate(
        self,
        genotypes: Sequence[Genotype],
        draws: TrialDraws,
        *,
        task: Task,
        params: NetworkParams,
        progress: Callable[[int, int], None] | None = None,
        max_accept: float = ACCEPT_RANGE[1],
    ) -> np.ndarray:
        """(P, T) scores of the genotypes under their draws (the eyes' acceptance angles at
        most ``max_accept``)."""
        if self.workers == 1:
            key = (draws.seeds.size, task.world)
            if key not in self._worlds:
                self._worlds[key] = SimBackend(key[0], config=task.world)
            robots = self._worlds[key]
            return evaluate(
                genotypes,
                draws,
                task=task,
                params=params,
                backend=robots,
                progress=progress,
                max_accept=max_accept,
            )
        if self._pool is None:
            self._pool = process_pool(self.workers)
        bounds = np.linspace(0, len(genotypes), self.workers + 1).round().astype(int)
        futures = [
            self._pool.submit(
                evaluate_chunk,
                [g.to_dict() for g in genotypes[start:stop]],
                draws.chunk(start, stop),
                task,
                params,
                1,
                max_accept=max_accept,
            )
            for start, stop in itertools.pairwise(bounds)
            if stop > start
        ]
        return np.concatenate([f.result() for f in futures])
