"""Benchmarks of the simulated world: throughput (robot control timesteps per second, physics
only and with full sensing through the HAL, side by side) and the camera-rendered photoreceptors
against the ray-traced ones."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np

from sagabot.hal.sim import SimBackend
from sagabot.model.params import ACCEPT_RANGE, MAX_CENTRE_DISTANCE, MOUNT_RANGE, WALL_HEIGHT_RANGE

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
    report: Callable[[str], None] | None = None,
) -> list[WorldBench]:
    """Time both modes at each batch size; return the medians."""
    results = []
    for n in sizes:
        rng = np.random.default_rng(seed)
        with SimBackend(n, nthread=nthread) as robots:
            radius = np.sqrt(rng.uniform(0, BENCH_RADIUS**2, n))
            angle = rng.uniform(-np.pi, np.pi, n)
            poses = np.column_stack(
                [radius * np.cos(angle), radius * np.sin(angle), rng.uniform(-np.pi, np.pi, n)]
            )
            robots.reset(poses, seeds=seed)
            motors = rng.uniform(-1, 1, (round_steps, n, 2))

            def physics(robots: SimBackend = robots, motors: np.ndarray = motors) -> None:
                for command in motors:
                    robots.drive(command)
                    robots.step()

            def sensing(robots: SimBackend = robots, motors: np.ndarray = motors) -> None:
                for command in motors:
                    robots.read()
                    robots.drive(command)
                    robots.step()
                    robots.pose()

            sensing()  # warm-up: first calls register bound fields and allocate
            times: dict[str, list[float]] = {"physics": [], "sensing": []}
            for _ in range(rounds):
                for name, run in (("physics", physics), ("sensing", sensing)):
                    start = time.perf_counter()
                    run()
                    times[name].append(time.perf_counter() - start)
        rate = {k: n * round_steps / float(np.median(v)) for k, v in times.items()}
        result = WorldBench(n=n, physics=rate["physics"], sensing=rate["sensing"])
        results.append(result)
        if report is not None:
            report(format_row(result))
    return results


def format_row(result: WorldBench) -> str:
    """One line of the benchmark's table."""
    return (
        f"N={result.n:<5d} physics {result.physics:9.0f} steps/s   "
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
