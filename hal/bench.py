"""Throughput of the simulated world: robot control timesteps per second, physics only and with
full sensing (touch, 32 rays per robot, and the reading through the HAL), measured side by side."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np

from hal.sim import SimBackend

DEFAULT_SIZES = (1, 64, 480)
#: Control timesteps per timed round, and rounds per mode; the modes alternate round by round so
#: that both see the same machine load.
ROUND_STEPS = 20
ROUNDS = 7


@dataclasses.dataclass(frozen=True)
class WorldBench:
    n: int
    physics: float
    """Median robot control timesteps per second, physics only."""
    sensing: float
    """Median robot control timesteps per second with full sensing."""

    @property
    def ratio(self) -> float:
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
            radius = np.sqrt(rng.uniform(0, 16**2, n))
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
    return (
        f"N={result.n:<5d} physics {result.physics:9.0f} steps/s   "
        f"full sensing {result.sensing:9.0f} steps/s   ratio {result.ratio:.2f}"
    )
