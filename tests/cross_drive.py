"""Evolved under one drive, scored under the other (docs/results/benchmarks.md): each run's best
controller on the same fresh trials at wall height 15 (common random numbers: the same starts,
robot noise and network noise) on the wheels and on the planar drive, its mean and worst E on
each, and the paired change of E from wheels to planar with a bootstrap 95% interval.

    .venv/bin/python -m tests.cross_drive RUN [RUN ...] [--trials 32]

A RUN is a run directory (its best.json and config.toml) or a reproduction's population.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from sagabot.evolution.analysis.variants import Variant, change_interval, fresh_task, run_variants
from sagabot.evolution.source import load_controller
from sagabot.model.params import DRIVES, WALL_HEIGHT, WorldParams

TRIALS = 32
SEED = 1993


def score(run: str, trials: int = TRIALS) -> dict[str, object]:
    """The run's best on each drive: its scores on the same trials."""
    saved = load_controller(run)
    task = fresh_task(saved.config, trials, WALL_HEIGHT)
    draws = task.draw(np.random.default_rng(SEED), 1)
    original = Variant("original", saved.eyes, saved.network)
    scores = {}
    for drive in DRIVES:
        on = dataclasses.replace(task, world=WorldParams(drive=drive))
        scores[drive] = run_variants([original], draws, on, saved.config.network)[0].scores
    change, low, high = change_interval(scores["wheels"], scores["planar"])
    return {
        "run": run,
        "evolved_on": saved.config.world.drive,
        "scores": scores,
        "change": (change, low, high),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--trials", type=int, default=TRIALS)
    args = parser.parse_args(argv)
    print(f"each best on {args.trials} fresh trials at height {WALL_HEIGHT:g}, seed {SEED}")
    print(
        "| run | evolved on | mean E on wheels (worst) | mean E on planar (worst) | "
        "planar - wheels, 95% interval |"
    )
    print("| --- | --- | ---: | ---: | ---: |")
    for run in args.runs:
        found = score(run, args.trials)
        wheels, planar = found["scores"]["wheels"], found["scores"]["planar"]
        change, low, high = found["change"]
        interval = (
            f"{change:+.1f} ({low:+.1f} to {high:+.1f})" if low is not None else f"{change:+.1f}"
        )
        print(
            f"| {run} | {found['evolved_on']} | {wheels.mean():.1f} ({wheels.min():.1f}) | "
            f"{planar.mean():.1f} ({planar.min():.1f}) | {interval} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
