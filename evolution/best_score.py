"""A run's best controller scored on fresh trials, and the score kept in its run directory.

``sagabot reproduce`` scores every population's best on the same fresh trials (common random
numbers): its fitness at height 15 and its best single trial, the tactile lesion, its fitness
over wall heights 5 to 40 and its eyes' sampling. A best takes about half a minute on one core,
so a reproduction's 64 are scored in parallel, each in a process of its own, and each score is
kept in its run as ``score.json``: a reproduction stopped while scoring keeps the scores it has,
and one scored again reuses a score whose best, configuration, trials and code are those it was
made from. What is read from the run's history (when it first reached the level, how long it
ran) is read afresh every time, so a run that goes on without a better best keeps its score.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import json
import os
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path

import numpy as np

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
from sagabot.evolution.config import config_to_dict
from sagabot.evolution.executors.local import process_pool
from sagabot.evolution.results import first_reaching
from sagabot.evolution.source import load_controller
from sagabot.files.atomic import write_text
from sagabot.model.params import WALL_HEIGHT

#: Fresh trials each best controller is scored on, and their seed.
SCORE_TRIALS = 32
SCORE_SEED = 1993
#: Where a run keeps its best's score.
SCORE_FILE = "score.json"
#: Raise when what ``measure`` measures changes, so that kept scores are made again.
SCORE_FORMAT = 1


def measure(directory: Path, trials: int) -> dict[str, object]:
    """What scoring a run's best measures: fitness at 15, tactile lesion, heights, sampling."""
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
    return {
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


def _made_from(directory: Path, trials: int) -> dict[str, object]:
    """What a kept score was made from: the best, the configuration but for the run's length,
    the trials and their seed, and the code."""
    saved = load_controller(directory)
    tables = {k: v for k, v in config_to_dict(saved.config).items() if k != "run"}
    best = (directory / "best.json").read_bytes()
    return {
        "format": SCORE_FORMAT,
        "sagabot": metadata.version("sagabot"),
        "trials": trials,
        "seed": SCORE_SEED,
        "best_sha256": hashlib.sha256(best).hexdigest(),
        "config_sha256": hashlib.sha256(json.dumps(tables, sort_keys=True).encode()).hexdigest(),
    }


def kept_score(directory: Path, trials: int) -> dict[str, object] | None:
    """The score kept in ``directory`` if it was made from what is there now, else None."""
    try:
        kept = json.loads((directory / SCORE_FILE).read_text())
        if kept["made_from"] == _made_from(directory, trials):
            return kept["score"]
    except (OSError, ValueError, KeyError, TypeError):
        pass  # none, unreadable or of another form: made again
    return None


def score_best(directory: str | os.PathLike[str], trials: int = SCORE_TRIALS) -> dict[str, object]:
    """A run's best on ``trials`` fresh trials: the kept score where it still holds, else
    measured and kept; with what the run's history says about it."""
    directory = Path(directory)
    score = kept_score(directory, trials)
    if score is None:
        score = measure(directory, trials)
        kept = {"made_from": _made_from(directory, trials), "score": score}
        write_text(directory / SCORE_FILE, json.dumps(kept, indent=1) + "\n")
    saved = load_controller(directory)
    best = json.loads((directory / "best.json").read_text())
    return {
        "run": str(directory),
        "evolved_fitness": best["fitness"],
        "generation": best["generation"],
        "generations": saved.config.run.generations,
        "reached_level_at": first_reaching(directory),
        **score,
    }


def score_bests(
    directories: Sequence[Path],
    trials: int = SCORE_TRIALS,
    *,
    workers: int = 1,
    report: Callable[[int, Path, dict[str, object]], None] | None = None,
) -> list[dict[str, object]]:
    """Every run's best scored (as ``score_best``), in ``workers`` processes (1: here), in the
    order given whatever the workers; ``report(done, directory, score)`` as each is done."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    todo = [d for d in directories if kept_score(d, trials) is None]
    scored: dict[Path, dict[str, object]] = {}

    def done(directory: Path, score: dict[str, object]) -> None:
        scored[directory] = score
        if report is not None:
            report(len(scored), directory, score)

    for directory in directories:
        if directory not in todo:
            done(directory, score_best(directory, trials))
    if workers == 1 or len(todo) < 2:
        for directory in todo:
            done(directory, score_best(directory, trials))
    else:
        with process_pool(min(workers, len(todo))) as pool:
            futures = {pool.submit(score_best, d, trials): d for d in todo}
            for future in concurrent.futures.as_completed(futures):
                done(futures[future], future.result())
    return [scored[d] for d in directories]
