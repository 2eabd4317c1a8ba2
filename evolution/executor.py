"""Where evaluation runs: in this process, or split across a local process pool.

Evaluation is the only heavy part of a generation. An executor takes the genotypes and their
trial draws and returns the (P, T) scores; since every robot's noise is its own and the draws
are made before the split, the scores are identical whatever the executor or worker count
(tests/test_executor.py). Workers are sent only genotypes (as JSON-able data) and draws; each
builds its own world.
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
from typing import Protocol

import numpy as np

from evolution.evaluate import TrialDraws, evaluate
from evolution.genotype import Genotype
from evolution.network import NetworkParams
from hal.sim import SimBackend


def _follow_parent(parent: int) -> None:
    """In a pool worker: die with the process that made the pool, even if it is SIGKILLed
    (otherwise orphaned workers would idle on forever)."""
    if sys.platform.startswith("linux"):
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    if os.getppid() != parent:  # it died before prctl took effect
        os._exit(1)


# A worker process keeps its worlds, one per batch size, from call to call.
_WORLDS: dict[int, SimBackend] = {}


def _evaluate_chunk(
    genotypes: list[dict[str, str]],
    draws: TrialDraws,
    steps: int,
    params: NetworkParams,
    score_kwargs: dict[str, object],
    nthread: int,
) -> np.ndarray:
    """A worker's part: rebuild the genotypes and evaluate them on a world of its own."""
    individuals = [Genotype.from_json(g) for g in genotypes]
    n = len(individuals) * draws.seeds.shape[1]
    if n not in _WORLDS:
        _WORLDS[n] = SimBackend(n, nthread=nthread)
    return evaluate(
        individuals, draws, steps=steps, params=params, backend=_WORLDS[n],
        score_kwargs=score_kwargs,
    )  # fmt: skip


class Executor(Protocol):
    """What evaluates a generation: ``evaluate`` as :meth:`LocalExecutor.evaluate`."""

    def evaluate(
        self,
        genotypes: Sequence[Genotype],
        draws: TrialDraws,
        *,
        steps: int,
        params: NetworkParams,
        score_kwargs: dict[str, object],
        progress: Callable[[int, int], None] | None = None,
    ) -> np.ndarray: ...

    def close(self) -> None: ...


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
        # In this process too, a world is built once per batch size, not every generation.
        self._worlds: dict[int, SimBackend] = {}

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
        steps: int,
        params: NetworkParams,
        score_kwargs: dict[str, object],
        progress: Callable[[int, int], None] | None = None,
    ) -> np.ndarray:
        """(P, T) scores of the genotypes under their draws."""
        if self.workers == 1:
            n = draws.seeds.size
            if n not in self._worlds:
                self._worlds[n] = SimBackend(n)
            return evaluate(
                genotypes, draws, steps=steps, params=params, backend=self._worlds[n],
                score_kwargs=score_kwargs, progress=progress,
            )  # fmt: skip
        if self._pool is None:
            # spawn: the workers start clean, without this process's MuJoCo threads, and are
            # its own children, so that they can follow it if it is killed.
            self._pool = concurrent.futures.ProcessPoolExecutor(
                self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_follow_parent,
                initargs=(os.getpid(),),
            )
        bounds = np.linspace(0, len(genotypes), self.workers + 1).round().astype(int)
        futures = [
            self._pool.submit(
                _evaluate_chunk,
                [g.to_json() for g in genotypes[start:stop]],
                draws.chunk(start, stop),
                steps,
                params,
                score_kwargs,
                1,
            )
            for start, stop in itertools.pairwise(bounds)
            if stop > start
        ]
        return np.concatenate([f.result() for f in futures])


#: Individuals per Ray task: 15 x 8 trials = 120 robots, about a second of work, far above
#: Ray's per-task overhead of about a millisecond.
RAY_CHUNK = 15


class RayExecutor:
    """Evaluation on a Ray cluster: the population in chunks of ``chunk`` individuals, each on
    an actor that built its world once. Only genotypes (as bit strings), trial draws and
    scores cross the wire.

    Args:
      address: a running cluster's address (``ray start --head`` prints it); None starts a
        local one.
      chunk: individuals per task.
    """

    def __init__(self, address: str | None = None, *, chunk: int = RAY_CHUNK) -> None:
        try:
            import ray
        except ImportError as error:
            raise RuntimeError("--executor ray needs Ray: pip install 'sagabot[ray]'") from error
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")
        self._ray = ray
        self.chunk = chunk
        self._owns_connection = not ray.is_initialized()
        if self._owns_connection:
            ray.init(address=address, include_dashboard=False, logging_level="ERROR")
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        worker = ray.remote(num_cpus=1)(_RayWorker)
        self._actors = [worker.remote() for _ in range(cpus)]

    def evaluate(
        self,
        genotypes: Sequence[Genotype],
        draws: TrialDraws,
        *,
        steps: int,
        params: NetworkParams,
        score_kwargs: dict[str, object],
        progress: Callable[[int, int], None] | None = None,
    ) -> np.ndarray:
        """(P, T) scores of the genotypes under their draws."""
        del progress  # the work happens elsewhere
        starts = range(0, len(genotypes), self.chunk)
        futures = [
            self._actors[i % len(self._actors)].evaluate.remote(
                [g.to_json() for g in genotypes[start : start + self.chunk]],
                draws.chunk(start, start + self.chunk),
                steps,
                params,
                score_kwargs,
            )
            for i, start in enumerate(starts)
        ]
        return np.concatenate(self._ray.get(futures))

    def close(self) -> None:
        for actor in self._actors:
            self._ray.kill(actor)
        self._actors = []
        if self._owns_connection and self._ray.is_initialized():
            self._ray.shutdown()


class _RayWorker:
    """A Ray actor: evaluates chunks on worlds it keeps."""

    def evaluate(self, *args: object) -> np.ndarray:
        return _evaluate_chunk(*args, nthread=1)
