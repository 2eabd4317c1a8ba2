"""``sagabot reproduce``: the paper's two experiments, and its results set beside ours.

The experiments: P populations evolved at the fixed wall height 15, and P with each trial's
height drawn from [5, 40]. Population k of either is its own run directory
(``OUT/fixed/pK``, ``OUT/varying/pK``) with run seed ``seed + k``, so the two experiments start
from the same generation 0; an interrupted reproduction resumes where it stopped, each run like
``sagabot evolve --resume``. Then every population's best controller is scored on the same fresh
trials (common random numbers; best_score.py, which keeps each score in its run): its fitness at
height 15 and its best single trial, the tactile lesion, and its fitness over wall heights 5 to
40; with the pose oracle's best attainable score (``sagabot bench score``) as the yardstick.
``results.json`` holds every number, ``results.md`` the table.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from sagabot.evolution.ablations import Ablation
from sagabot.evolution.bench import best_attainable_scores
from sagabot.evolution.best_score import SCORE_SEED, SCORE_TRIALS, score_bests
from sagabot.evolution.config import VARYING, ExperimentConfig, config_to_dict, load_config
from sagabot.evolution.executors.local import Executor
from sagabot.evolution.experiment import CHECKPOINT, Experiment
from sagabot.evolution.report import write_report
from sagabot.evolution.results import (
    ABLATIONS_DIR,
    CURVES_FIGURE,
    GEOMETRY_FIGURE,
    markdown,
    plot_curves,
    plot_geometry,
    summarise,
)
from sagabot.files.atomic import write_text
from sagabot.model.params import WALL_HEIGHT

#: *paper*: eight populations in each experiment, the fixed height 15 and heights from [5, 40].
POPULATIONS = 8
EXPERIMENTS = {"fixed": WALL_HEIGHT, "varying": VARYING}
#: Trials of the pose oracle, whose median is the best a trial allows (``sagabot bench score``).
ORACLE_TRIALS = 480


def _run_config(
    base: ExperimentConfig, height: float | str, k: int, generations: int
) -> ExperimentConfig:
    run = dataclasses.replace(
        base.run, populations=1, seed=base.run.seed + k, generations=generations
    )
    trials = dataclasses.replace(
        base.trials, wall_height=None if height == VARYING else float(height)
    )
    return dataclasses.replace(base, run=run, trials=trials)


def _evolve_set(
    out: Path,
    name: str,
    config_of: Callable[[int], ExperimentConfig],
    populations: int,
    executor: Executor | None,
    report: Callable[[str], None],
    continues: str | None = None,
) -> list[Path]:
    """Populations 0..P-1 of one experiment (``config_of(k)``), evolved or resumed; where
    ``continues`` names the set whose runs these lengthen, each starts as a copy of its run."""
    directories = []
    for k in range(populations):
        directory = out / name / f"p{k}"
        config = config_of(k)
        line = lambda text, where=f"{name}/p{k}": report(f"{where}: {text}")  # noqa: E731
        source = None if continues is None else out / continues / f"p{k}"
        if not (directory / CHECKPOINT).is_file() and source and (source / CHECKPOINT).is_file():
            _continue_run(source, directory, config)
            report(f"{name}/p{k}: continues {continues}/p{k}")
        if (directory / CHECKPOINT).is_file():
            experiment = Experiment(directory, executor=executor, report=line)
            if experiment.config != config:
                raise ValueError(
                    f"{directory} holds a run of another configuration than this "
                    "reproduction's: give another --out, or the same settings as before"
                )
        else:
            experiment = Experiment(directory, config, executor=executor, report=line)
        if not experiment.done:
            report(f"{name}/p{k}: generation {experiment.generation} of {config.run.generations}")
            experiment.run()
        directories.append(directory)
    return directories


def _continue_run(source: Path, directory: Path, config: ExperimentConfig) -> None:
    """``directory`` as a copy of the run in ``source`` lengthened to ``config``'s generations:
    copied and lengthened beside it, then renamed into place, so that an interruption leaves
    either nothing or the whole copy."""
    partial = directory.with_name(f"{directory.name}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(source, partial)
    experiment = Experiment(partial, report=lambda _line: None)
    experiment.lengthen(config.run.generations)
    if experiment.config != config:
        shutil.rmtree(partial)
        raise ValueError(f"{source} is not the run that {directory} continues")
    partial.rename(directory)


def evolve_all(
    out: Path,
    base: ExperimentConfig,
    populations: int,
    generations: int,
    *,
    ablations: Mapping[str, Ablation | Mapping[str, object]] | None = None,
    ablation_generations: int | None = None,
    ablation_populations: int | None = None,
    executor: Executor | None = None,
    report: Callable[[str], None] = print,
) -> dict[str, list[Path]]:
    """Every population of both experiments, evolved or resumed to ``generations``; then each
    ablation's (its experiment under its overrides, the same seeds: ``sagabot.evolution.
    ablations``) for its length (``ablation_generations``, default ``generations``, where it
    takes the ablations' length) and ``ablation_populations`` (default: ``populations``), in
    ``out``/ablations/NAME."""
    plan: dict[str, Callable[[int], ExperimentConfig]] = {
        name: lambda k, h=height: _run_config(base, h, k, generations)
        for name, height in EXPERIMENTS.items()
    }
    # An ablation that changes nothing but the length goes on from its experiment's runs.
    continues: dict[str, str] = {}
    for name, ablation in _ablations(ablations).items():
        ablated = load_config(None, {**_flat(base), **ablation.overrides})
        length = ablation.generations(generations, ablation_generations)
        height = EXPERIMENTS[ablation.experiment]
        key = f"{ABLATIONS_DIR}/{name}"
        plan[key] = lambda k, c=ablated, h=height, g=length: _run_config(c, h, k, g)
        same = _run_config(ablated, height, 0, generations) == plan[ablation.experiment](0)
        if same and length >= generations:
            continues[key] = ablation.experiment
    counts = {name: populations for name in EXPERIMENTS}
    return {
        name: _evolve_set(
            out,
            name,
            config_of,
            counts.get(name, ablation_populations or populations),
            executor,
            report,
            continues.get(name),
        )
        for name, config_of in plan.items()
    }


def _ablations(
    ablations: Mapping[str, Ablation | Mapping[str, object]] | None,
) -> dict[str, Ablation]:
    """Each ablation as an Ablation (a mapping of overrides alone changes the fixed-height
    experiment)."""
    return {
        name: a if isinstance(a, Ablation) else Ablation.from_settings(a)
        for name, a in (ablations or {}).items()
    }


def _flat(config: ExperimentConfig) -> dict[str, object]:
    """``config`` as ``table.key`` overrides (the form ``load_config`` takes)."""
    return {
        f"{table}.{key}": value
        for table, values in config_to_dict(config).items()
        for key, value in values.items()
    }


def reproduce(
    out: str | os.PathLike[str],
    *,
    populations: int = POPULATIONS,
    generations: int | None = None,
    config: ExperimentConfig | None = None,
    ablations: Mapping[str, Ablation | Mapping[str, object]] | None = None,
    ablation_generations: int | None = None,
    ablation_populations: int | None = None,
    trials: int = SCORE_TRIALS,
    oracle_trials: int = ORACLE_TRIALS,
    executor: Executor | None = None,
    workers: int | None = None,
    report: Callable[[str], None] = print,
) -> dict[str, object]:
    """Evolve (or resume) both experiments into ``out`` (and each of ``ablations``: name -> an
    Ablation, or the overrides of the fixed-height experiment), score every population's best
    (in ``workers`` processes, None: one per CPU; each score kept in its run) and write
    results.json, results.md and report.html."""
    out = Path(out)
    base = config or load_config()
    generations = generations or base.run.generations
    runs = evolve_all(
        out,
        base,
        populations,
        generations,
        ablations=ablations,
        ablation_generations=ablation_generations,
        ablation_populations=ablation_populations,
        executor=executor,
        report=report,
    )
    every = [d for dirs in runs.values() for d in dirs]
    workers = workers or os.cpu_count() or 1
    processes = f"{workers} process{'es' if workers > 1 else ''}"
    report(f"scoring {len(every)} bests on {trials} fresh trials in {processes}")
    start = time.monotonic()

    def scored_one(done: int, directory: Path, score: dict[str, object]) -> None:
        name = directory.relative_to(out).as_posix()
        elapsed = f"{time.monotonic() - start:.0f} s"
        report(
            f"scored {name} ({done} of {len(every)}, {elapsed}): mean E at 15 {score['mean']:.1f}"
        )

    scores = iter(score_bests(every, trials, workers=workers, report=scored_one))
    scored = {name: [next(scores) for _ in dirs] for name, dirs in runs.items()}
    # The yardstick under the run's trial length and E.
    steps, fitness = base.trials.steps, base.fitness
    best = best_attainable_scores(oracle_trials, steps=steps, seed=SCORE_SEED, fitness=fitness)
    oracle = float(np.median(best))
    settings = {name: a.settings() for name, a in _ablations(ablations).items()}
    summary = summarise(scored, oracle, settings)
    results = {"summary": summary, "runs": scored, "trials": trials, "ablations": settings}
    write_text(out / "results.json", json.dumps(results, indent=1) + "\n")
    write_text(out / "results.md", markdown(summary, scored, trials, settings))
    plot_curves(out / CURVES_FIGURE, scored, summary)
    plot_geometry(out / GEOMETRY_FIGURE, scored, summary)
    write_report(out)
    return results
