"""Every benchmark of sagabot: the simulated world's throughput (robot control timesteps per
second, physics only and with full sensing through the HAL, side by side), the camera-rendered
photoreceptors against the ray-traced ones, a generation's evaluation against its physics alone,
SAGA crossover against the plain LCS dynamic programme it replaces, and the best score a trial
allows (a pose oracle)."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import time
from collections.abc import Callable, Sequence

import numpy as np

from sagabot.evolution.controller.batch import Controller
from sagabot.evolution.controller.genotype import random_genotype
from sagabot.evolution.controller.handwritten import pose_oracle
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.saga.crossover import saga_crossover, tokenize
from sagabot.evolution.saga.lcs import lcs_table_reference
from sagabot.evolution.task import PAPER_FITNESS, STEPS, FitnessParams, Task, TrialParams
from sagabot.evolution.trial import TraceRecorder, drive_open_loop, run_trial
from sagabot.hal.sim import SimBackend
from sagabot.model.params import (
    ACCEPT_RANGE,
    DRIVES,
    MAX_CENTRE_DISTANCE,
    MOUNT_RANGE,
    WALL_HEIGHT,
    WALL_HEIGHT_RANGE,
    WorldParams,
)

BENCH_TOKEN_BITS = (1, 4, 8, 16)
BENCH_LENGTH = 1000
BENCH_CROSSOVERS = 200
# The reference is pure-Python O(n * m); a few runs at one token size make the comparison.
REFERENCE_TOKEN_BITS = 8
REFERENCE_RUNS = 3


def _median_ms(run: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def bench_crossover(
    n: int = BENCH_CROSSOVERS,
    length: int = BENCH_LENGTH,
    token_bits: tuple[int, ...] = BENCH_TOKEN_BITS,
    seed: int = 0,
    *,
    reference_token_bits: int = REFERENCE_TOKEN_BITS,
    reference_runs: int = REFERENCE_RUNS,
) -> dict:
    """Median wall time of one SAGA crossover of two random ``length``-bit parents.

    Args:
      n: crossovers timed per token size.
      length: bits in each parent.
      token_bits: token sizes to time.
      seed: seeds the parents and the crossovers.
      reference_token_bits: token size at which to time the reference DP.
      reference_runs: runs of the reference DP (it is slow).

    Returns:
      ``{"length": length, "crossover_ms": {k: median ms for k in token_bits},
      "reference_ms": median ms of lcs_table_reference over the parents' tokens,
      "reference_token_bits": reference_token_bits}``. The reference fills the same n * m
      cells as the two LCS rows of one crossover do, so it is the crossover's cost without
      the bit-parallel algorithm.
    """
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 2, length, dtype=np.uint8)
    b = rng.integers(0, 2, length, dtype=np.uint8)
    crossover_ms = {
        k: _median_ms(lambda k=k: saga_crossover(a, b, rng, token_bits=k), n) for k in token_bits
    }
    a_tokens = tokenize(a, reference_token_bits)
    b_tokens = tokenize(b, reference_token_bits)
    reference_ms = _median_ms(lambda: lcs_table_reference(a_tokens, b_tokens), reference_runs)
    return {
        "length": length,
        "crossover_ms": crossover_ms,
        "reference_ms": reference_ms,
        "reference_token_bits": reference_token_bits,
    }


#: Groups of the pipelined evaluation that ``bench_evaluation`` times beside the default.
PIPELINED_GROUPS = 2


@dataclasses.dataclass(frozen=True)
class EvaluationBench:
    """Evaluation of one generation against the physics alone, on the same batch."""

    robots: int
    physics_seconds: float
    """The evaluation's own motor commands replayed open loop: the same physics, bit for bit."""
    evaluation_seconds: float
    """With the default groups (``evaluate.GROUPS``)."""
    pipelined_seconds: float
    """In ``pipelined_groups`` groups, pipelined."""
    random_seconds: float
    """The physics under random motor commands (uniform in [-1, 1] every timestep): robots that
    jitter rather than drive into walls, so fewer contacts to solve than in the evaluation."""
    pipelined_groups: int = PIPELINED_GROUPS

    @property
    def ratio(self) -> float:
        """Evaluation throughput as a fraction of physics-only throughput."""
        return self.physics_seconds / self.evaluation_seconds

    @property
    def pipelined_ratio(self) -> float:
        """The same for the pipelined evaluation."""
        return self.physics_seconds / self.pipelined_seconds

    @property
    def random_ratio(self) -> float:
        """Evaluation throughput as a fraction of the random-command physics' throughput."""
        return self.random_seconds / self.evaluation_seconds


def bench_evaluation(
    population: int = 60,
    *,
    rounds: int = 5,
    seed: int = 0,
    steps: int = 100,
    drives: Sequence[str] = DRIVES,
) -> dict[str, EvaluationBench]:
    """Median seconds of one generation's evaluation (sensing, networks, physics, scores), in
    the default groups and pipelined in PIPELINED_GROUPS, and of the same batch's physics alone:
    the evaluation's own motor commands (recorded in a warm-up evaluation) replayed open loop,
    which steps exactly the evaluation's physics, and random commands; on each of ``drives``
    (``WorldParams.drive``, its own physics). Every (drive, mode) interleaved, their order
    rotated round by round, so that the drives see the same machine load."""
    rng = np.random.default_rng(seed)
    genotypes = [random_genotype(rng) for _ in range(population)]
    trials = TrialParams(steps=steps)
    draws = Task(trials).draw(rng, population)
    n = population * trials.trials
    heights = None if draws.wall_heights is None else draws.wall_heights.reshape(n)
    random_motors = rng.uniform(-1, 1, (steps, n, 2))
    runs: dict[tuple[str, str], Callable[[], object]] = {}
    with contextlib.ExitStack() as stack:
        for drive in drives:
            task = Task(trials, world=WorldParams(drive=drive))
            robots = stack.enter_context(SimBackend(n, config=task.world))
            recorder = TraceRecorder(activity=False)
            evaluate(genotypes, draws, task=task, backend=robots, observers=[recorder])  # warm-up
            trace = recorder.trace()

            def physics(motors: np.ndarray, robots: SimBackend = robots) -> np.ndarray:
                robots.reset(
                    draws.poses.reshape(n, 3), wall_heights=heights, seeds=draws.seeds.reshape(n)
                )
                drive_open_loop(robots, motors)
                return robots.pose()

            if not np.array_equal(physics(trace.motors), trace.poses[-1]):
                raise RuntimeError(
                    "replaying the evaluation's commands did not step the same physics"
                )
            runs[drive, "physics"] = functools.partial(physics, trace.motors)
            runs[drive, "evaluation"] = functools.partial(
                evaluate, genotypes, draws, task=task, backend=robots
            )
            runs[drive, "pipelined"] = functools.partial(
                evaluate, genotypes, draws, task=task, backend=robots, groups=PIPELINED_GROUPS
            )
            runs[drive, "random"] = functools.partial(physics, random_motors)
        names = list(runs)
        times: dict[tuple[str, str], list[float]] = {name: [] for name in runs}
        for r in range(rounds):
            k = r % len(names)
            for name in names[k:] + names[:k]:  # each first in turn
                start = time.perf_counter()
                runs[name]()
                times[name].append(time.perf_counter() - start)
    median = {name: float(np.median(seconds)) for name, seconds in times.items()}
    return {
        drive: EvaluationBench(
            robots=n,
            physics_seconds=median[drive, "physics"],
            evaluation_seconds=median[drive, "evaluation"],
            pipelined_seconds=median[drive, "pipelined"],
            random_seconds=median[drive, "random"],
        )
        for drive in drives
    }


DEFAULT_SIZES = (1, 64, 480)
#: Control timesteps per timed round, and rounds per mode; the modes alternate round by round so
#: that both see the same machine load.
ROUND_STEPS = 20
ROUNDS = 7
#: Robots start anywhere within this distance of the centre (uniform over the disc), so that
#: some of them meet the wall during a round.
BENCH_RADIUS = 16.0


@dataclasses.dataclass(frozen=True)
class WorldBench:
    """Throughput of one batch size."""

    n: int
    physics: float
    """Median robot control timesteps per second, physics only."""
    sensing: float
    """Median robot control timesteps per second with full sensing."""
    drive: str = "wheels"
    """``WorldParams.drive``, with its own physics."""

    @property
    def ratio(self) -> float:
        """Full-sensing throughput as a fraction of physics-only throughput."""
        return self.sensing / self.physics


def bench_world(
    sizes: Sequence[int] = DEFAULT_SIZES,
    *,
    rounds: int = ROUNDS,
    round_steps: int = ROUND_STEPS,
    nthread: int = 0,
    seed: int = 0,
    drives: Sequence[str] = DRIVES,
    report: Callable[[str], None] | None = None,
) -> list[WorldBench]:
    """Time both modes at each batch size on each of ``drives``, all of a size interleaved
    round by round; return the medians."""
    results = []
    for n in sizes:
        rng = np.random.default_rng(seed)
        radius = np.sqrt(rng.uniform(0, BENCH_RADIUS**2, n))
        angle = rng.uniform(-np.pi, np.pi, n)
        poses = np.column_stack(
            [radius * np.cos(angle), radius * np.sin(angle), rng.uniform(-np.pi, np.pi, n)]
        )
        motors = rng.uniform(-1, 1, (round_steps, n, 2))
        runs: dict[tuple[str, str], Callable[[], None]] = {}
        with contextlib.ExitStack() as stack:
            for drive in drives:
                robots = stack.enter_context(
                    SimBackend(n, nthread=nthread, config=WorldParams(drive=drive))
                )
                robots.reset(poses, seeds=seed)

                def physics(robots: SimBackend = robots, motors: np.ndarray = motors) -> None:
                    drive_open_loop(robots, motors)

                def sensing(robots: SimBackend = robots, motors: np.ndarray = motors) -> None:
                    for command in motors:
                        robots.read()
                        robots.drive(command)
                        robots.step()
                        robots.pose()

                sensing()  # warm-up: first calls register bound fields and allocate
                runs[drive, "physics"], runs[drive, "sensing"] = physics, sensing
            times: dict[tuple[str, str], list[float]] = {name: [] for name in runs}
            for _ in range(rounds):
                for name, run in runs.items():
                    start = time.perf_counter()
                    run()
                    times[name].append(time.perf_counter() - start)
        rate = {k: n * round_steps / float(np.median(v)) for k, v in times.items()}
        for drive in drives:
            result = WorldBench(
                n=n, physics=rate[drive, "physics"], sensing=rate[drive, "sensing"], drive=drive
            )
            results.append(result)
            if report is not None:
                report(format_row(result))
    return results


def format_row(result: WorldBench) -> str:
    """One line of the benchmark's table."""
    return (
        f"{result.drive:<7s} N={result.n:<5d} physics {result.physics:9.0f} steps/s   "
        f"full sensing {result.sensing:9.0f} steps/s   ratio {result.ratio:.2f}"
    )


@dataclasses.dataclass(frozen=True)
class EyesBench:
    """Camera mode against ray mode over the same robots."""

    readings: int
    within_one_level: float
    """Fraction of readings where camera and ray mode differ by at most 1/16."""
    exact: float
    largest_difference: int
    """In levels (sixteenths)."""
    rays_seconds: float
    camera_seconds: float


def bench_eyes(n: int = 200, *, seed: int = 1993) -> EyesBench:
    """Camera-rendered against ray-traced photoreceptors at n random poses (|r| <= 18, wall
    heights 5-40) with random eye settings: agreement and the time each mode takes."""
    rng = np.random.default_rng(seed)
    radius = MAX_CENTRE_DISTANCE * np.sqrt(rng.uniform(0.0, 1.0, n))
    angle = rng.uniform(-np.pi, np.pi, n)
    poses = np.column_stack(
        [radius * np.cos(angle), radius * np.sin(angle), rng.uniform(-np.pi, np.pi, n)]
    )
    heights = rng.uniform(*WALL_HEIGHT_RANGE, n)
    mount, accept = rng.uniform(*MOUNT_RANGE, n), rng.uniform(*ACCEPT_RANGE, n)
    photo, seconds = {}, {}
    for mode in ("rays", "camera"):
        with SimBackend(n, photo_mode=mode) as robots:
            robots.set_eyes(mount, accept)
            robots.reset(poses, wall_heights=heights, seeds=seed)
            start = time.perf_counter()
            photo[mode] = robots.read().photo
            seconds[mode] = time.perf_counter() - start
    levels = np.abs(np.round((photo["camera"] - photo["rays"]) * 16)).astype(int)
    return EyesBench(
        readings=levels.size,
        within_one_level=float((levels <= 1).mean()),
        exact=float((levels == 0).mean()),
        largest_difference=int(levels.max()),
        rays_seconds=seconds["rays"],
        camera_seconds=seconds["camera"],
    )


def best_attainable_scores(
    n: int = 480,
    *,
    steps: int = STEPS,
    seed: int = 0,
    wall_height: float = WALL_HEIGHT,
    fitness: FitnessParams = PAPER_FITNESS,
) -> np.ndarray:
    """(n,) E of the pose oracle (``handwritten.pose_oracle``) from near-wall starts: what the
    drive, the noise and the start distribution let the best controller score."""
    task = Task(TrialParams(trials=1, steps=steps, wall_height=wall_height), fitness)
    draws = task.draw(np.random.default_rng(seed), n)
    with SimBackend(n) as robots:
        oracle = Controller(act=lambda _sensors: pose_oracle(robots.pose()))
        trace = run_trial(robots, oracle, task, draws)
    return trace.score
