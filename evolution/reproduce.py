"""``sagabot reproduce``: the paper's two experiments, and its results set beside ours.

The experiments: P populations evolved at the fixed wall height 15, and P with each trial's
height drawn from [5, 40]. Population k of either is its own run directory
(``OUT/fixed/pK``, ``OUT/varying/pK``) with run seed ``seed + k``, so the two experiments start
from the same generation 0; an interrupted reproduction resumes where it stopped, each run like
``sagabot evolve --resume``. Then every population's best controller is scored on the same fresh
trials (common random numbers): its fitness at height 15 and its best single trial, the tactile
lesion, and its fitness over wall heights 5 to 40; with the pose oracle's best attainable score
(``sagabot bench score``) as the yardstick. ``results.json`` holds every number, ``results.md``
the table.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from sagabot.evolution.ablations import Ablation
from sagabot.evolution.analysis.generalisation import generalisation, holds_down_to
from sagabot.evolution.analysis.lesions import lesion_variants
from sagabot.evolution.analysis.sampling import sampling
from sagabot.evolution.analysis.variants import (
    Variant,
    change_interval,
    fresh_task,
    run_variants,
    tile,
)
from sagabot.evolution.bench import best_attainable_scores
from sagabot.evolution.config import VARYING, ExperimentConfig, config_to_dict, load_config
from sagabot.evolution.executors.local import Executor
from sagabot.evolution.experiment import CHECKPOINT, Experiment
from sagabot.evolution.report import write_report
from sagabot.evolution.results import (
    ABLATIONS_DIR,
    CURVES_FIGURE,
    GEOMETRY_FIGURE,
    first_reaching,
    markdown,
    plot_curves,
    plot_geometry,
    summarise,
)
from sagabot.evolution.source import load_controller
from sagabot.files.atomic import write_text
from sagabot.model.params import WALL_HEIGHT

#: *paper*: eight populations in each experiment, the fixed height 15 and heights from [5, 40].
POPULATIONS = 8
EXPERIMENTS = {"fixed": WALL_HEIGHT, "varying": VARYING}
#: Fresh trials each best controller is scored on, and their seed.
SCORE_TRIALS = 32
SCORE_SEED = 1993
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


def score_best(directory: Path, trials: int) -> dict[str, object]:
    """A run's best controller on the fresh trials: fitness at 15, tactile lesion, heights."""
    saved = load_controller(directory)
    params = saved.config.network
    task = fresh_task(saved.config, trials, WALL_HEIGHT)
    draws = task.draw(np.random.default_rng(SCORE_SEED), 1)
    original = Variant("original", saved.eyes, saved.network)
    tactile = lesion_variants(original)[0]
    scores = run_variants([original, tactile], tile(draws, 2), task, params)
    change, low, high = change_interval(scores[0].scores, scores[1].scores)
    heights = generalisation(original, draws, task, params)
    seen = sampling(original, draws, task, params, curve=heights)
    best = json.loads((directory / "best.json").read_text())
    return {
        "run": str(directory),
        "evolved_fitness": best["fitness"],
        "generation": best["generation"],
        "generations": saved.config.run.generations,
        "reached_level_at": first_reaching(directory),
        "worst": scores[0].worst,
        "mean": scores[0].mean,
        "best_trial": float(scores[0].scores.max()),
        "tactile_change": change,
        "tactile_change_ci95": [low, high],
        "generalisation": heights,
        "holds_down_to": holds_down_to(heights),
        "eyes": {"mount": saved.eyes.mount, "accept": saved.eyes.accept},
        "sampling": {k: v for k, v in seen.items() if k not in ("curve", "holds_down_to")},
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
    report: Callable[[str], None] = print,
) -> dict[str, object]:
    """Evolve (or resume) both experiments into ``out`` (and each of ``ablations``: name -> an
    Ablation, or the overrides of the fixed-height experiment), score every population's best
    and write results.json, results.md and report.html."""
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
    report(f"scoring every population's best on {trials} fresh trials")
    scored = {name: [score_best(d, trials) for d in dirs] for name, dirs in runs.items()}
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
