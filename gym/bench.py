"""The vector environment's throughput against the bare SimBackend it steps: the same robots,
episodes (starts, wall heights, noise seeds) and actions, so the same physics, with and without
Gymnasium's API around them; and, for scale, Gymnasium's SyncVectorEnv of single environments,
one SimBackend of one robot each, running those episodes too."""

from __future__ import annotations

import dataclasses
import time

import gymnasium
import numpy as np

from sagabot.evolution.task import STEPS, Task, TrialDraws, TrialParams
from sagabot.gym import ENV_ID
from sagabot.gym.options import ACCEPT, MOUNT
from sagabot.hal.sim import SimBackend

ROBOTS = 480
ROUNDS = 5


@dataclasses.dataclass(frozen=True)
class VectorBench:
    """Whole episodes (reset included) of each contender: medians over the rounds."""

    n: int
    steps: int
    rates: dict[str, float]
    """Robot control timesteps per second of wall-clock time, by contender: "bare" (the bare
    SimBackend: read, drive, step, pose and score, as a trial runs), "vector" (the vector
    environment's step: the same work, and the observations and infos) and, where timed, "sync"
    (SyncVectorEnv of n single environments)."""
    cpu_rates: dict[str, float]
    """The same per second of this process's CPU time (all its threads): the work each does,
    whatever else the machine is running."""

    def ratio(self, name: str, *, cpu: bool = False) -> float:
        """Contender ``name``'s throughput as a fraction of the bare SimBackend's."""
        rates = self.cpu_rates if cpu else self.rates
        return rates[name] / rates["bare"]


def bench_vector_env(
    n: int = ROBOTS,
    *,
    rounds: int = ROUNDS,
    steps: int = STEPS,
    seed: int = 0,
    sync: bool = False,
) -> VectorBench:
    """Time one episode of n robots under the same random actions, bare and as the vector
    environment (and SyncVectorEnv with ``sync``), taking turns round by round so that each sees
    the same machine load; the median of each."""
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, n, 2))
    task = Task(TrialParams(trials=1, steps=steps))
    envs = gymnasium.make_vec(
        ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", steps=steps
    )
    _, drawn = envs.reset(seed=seed)  # the episodes every contender runs
    draws = TrialDraws(
        drawn["start"].reshape(n, 1, 3),
        drawn["wall_height"].reshape(n, 1),
        drawn["noise_seed"].reshape(n, 1),
    )
    contenders = {}
    with SimBackend(n) as robots:

        def bare() -> None:
            robots.set_eyes(np.full(n, MOUNT), np.full(n, ACCEPT))
            robots.reset(
                draws.poses.reshape(n, 3),
                wall_heights=draws.wall_heights.reshape(n),
                seeds=draws.seeds.reshape(n),
            )
            for command in actions:
                robots.read()
                robots.drive(command)
                robots.step()
                task.pose_scores(robots.pose())

        def episode(vector: gymnasium.vector.VectorEnv) -> None:
            vector.reset(seed=seed)
            for command in actions:
                vector.step(command)

        contenders["bare"] = bare
        contenders["vector"] = lambda: episode(envs)
        if sync:
            synced = gymnasium.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync", steps=steps)
            contenders["sync"] = lambda: episode(synced)
        for run in contenders.values():
            run()  # warm-up: first calls allocate and register bound fields
        wall: dict[str, list[float]] = {name: [] for name in contenders}
        cpu: dict[str, list[float]] = {name: [] for name in contenders}
        for round_ in range(rounds):
            # The order turns round every round, so that no contender always runs first.
            order = list(contenders.items())
            for name, run in order if round_ % 2 == 0 else order[::-1]:
                start, start_cpu = time.perf_counter(), time.process_time()
                run()
                wall[name].append(time.perf_counter() - start)
                cpu[name].append(time.process_time() - start_cpu)
    envs.close()
    if sync:
        synced.close()
    return VectorBench(
        n=n,
        steps=steps,
        rates={name: n * steps / float(np.median(t)) for name, t in wall.items()},
        cpu_rates={name: n * steps / float(np.median(t)) for name, t in cpu.items()},
    )
