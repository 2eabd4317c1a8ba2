"""A run's best controller scored on fresh trials, and the score kept in its run directory.

``sagabot reproduce`` scores every population's best on the same fresh trials (common random
numbers): its fitness at height 15 and its best single trial, the tactile lesion, its fitness
over wall heights 5 to 40 and its eyes' sampling. A best takes about half a minute on one core,
so a reproduction's 64 are scored in parallel, each in a process of its own, and each score is
kept in its run as ``score.json``: a reproduction stopped while scoring keeps the scores it has,
and one scored again reuses a score whose best, configuration, trials and code (sagabot's
sources, MuJoCo's and NumPy's versions) are those it was made from. What is read from the run's
history (when it first reached the level, how long it ran) is read afresh every time, so a run
that goes on without a better best keeps its score.
"""

from __future__ import annotations

import concurrent.futures
import functools
import hashlib
import importlib
import json
import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import mujoco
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
#: Raise when what a score holds changes its form, so that kept scores are made again.
SCORE_FORMAT = 1
#: The packages a score is measured by: a change to any of their sources makes it again, but
#: for the sources that only run a reproduction and set its scores out (its table, figures and
#: report).
MEASURED_BY = ("evolution", "hal", "model", "files")
NOT_MEASURING = (
    "evolution/reproduce.py",
    "evolution/results/",
    "evolution/report.py",
    "evolution/figures.py",
)


def measure(directory: Path, trials: int, *, nthread: int = 0) -> dict[str, object]:
    """What scoring a run's best measures: fitness at 15, tactile lesion, heights, sampling
    (the simulators stepped by ``nthread`` threads, 0: all CPUs; the scores do not depend on
    it)."""
    saved = load_controller(directory)
    params = saved.config.network
    task = fresh_task(saved.config, trials, WALL_HEIGHT)
    draws = task.draw(np.random.default_rng(SCORE_SEED), 1)
    original = Variant("original", saved.eyes, saved.network)
    tactile = lesion_variants(original)[0]
    scores = run_variants([original, tactile], tile(draws, 2), task, params, nthread=nthread)
    change, low, high = change_interval(scores[0].scores, scores[1].scores)
    heights = generalisation(original, draws, task, params, nthread=nthread)
    seen = sampling(original, draws, task, params, curve=heights, nthread=nthread)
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


@functools.cache
def code_fingerprint() -> dict[str, str]:
    """What the code a score is measured by is: a digest of the sources of ``MEASURED_BY``
    (but ``NOT_MEASURING``), and the versions of MuJoCo and NumPy."""
    digest = hashlib.sha256()
    for name in MEASURED_BY:
        for folder in importlib.import_module(f"sagabot.{name}").__path__:
            for source in sorted(Path(folder).rglob("*.py")):
                path = f"{name}/{source.relative_to(folder).as_posix()}"
                if not path.startswith(NOT_MEASURING):
                    digest.update(f"{path}\0".encode())
                    digest.update(source.read_bytes())
    return {
        "sources_sha256": digest.hexdigest(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
    }


def _made_from(directory: Path, trials: int) -> dict[str, object]:
    """What a score of ``directory``'s best is made from: the best, the configuration but for
    the run's length, the trials and their seed, and the code."""
    saved = load_controller(directory)
    tables = {k: v for k, v in config_to_dict(saved.config).items() if k != "run"}
    best = (directory / "best.json").read_bytes()
    return {
        "format": SCORE_FORMAT,
        "trials": trials,
        "seed": SCORE_SEED,
        "best_sha256": hashlib.sha256(best).hexdigest(),
        "config_sha256": hashlib.sha256(json.dumps(tables, sort_keys=True).encode()).hexdigest(),
        **code_fingerprint(),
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


def score_best(
    directory: str | os.PathLike[str], trials: int = SCORE_TRIALS, *, nthread: int = 0
) -> dict[str, object]:
    """A run's best on ``trials`` fresh trials: the kept score where it still holds, else
    measured (``nthread`` as for ``measure``) and kept; with what the run's history says."""
    directory = Path(directory)
    score = kept_score(directory, trials)
    if score is None:
        made_from = _made_from(directory, trials)
        score = measure(directory, trials, nthread=nthread)
        if _made_from(directory, trials) != made_from:
            raise ValueError(
                f"{directory} changed while its best was scored (a run going on in it?): "
                "score it again when the run has stopped"
            )
        kept = {"made_from": made_from, "score": score}
        write_text(directory / SCORE_FILE, json.dumps(kept, indent=1) + "\n")
    return _with_history(directory, score)


def _with_history(directory: Path, score: dict[str, object]) -> dict[str, object]:
    """``score`` with what the run's history says of its best."""
    best = json.loads((directory / "best.json").read_text())
    saved = load_controller(directory)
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
    """Every run's best scored (as ``score_best``), in ``workers`` processes (1: here, on
    every CPU's thread), in the order given whatever the workers; ``report(done, directory,
    score)`` as each is done. A best that cannot be scored does not stop the others: their
    scores are kept, and one error then names every run that failed."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    directories = [Path(d) for d in directories]
    if len(set(directories)) != len(directories):
        raise ValueError("score_bests was given a run directory more than once")
    scored: dict[Path, dict[str, object]] = {}
    failed: dict[Path, Exception] = {}
    for directory, result in _scores(directories, trials, workers):
        if isinstance(result, Exception):
            failed[directory] = result
            continue
        scored[directory] = result
        if report is not None:
            report(len(scored), directory, result)
    if failed:
        names = "; ".join(f"{d}: {e}" for d, e in failed.items())
        error = ValueError(
            f"{len(failed)} of {len(directories)} bests could not be scored (the others' "
            f"scores are kept): {names}"
        )
        raise error from next(iter(failed.values()))
    return [scored[d] for d in directories]


def _scores(
    directories: list[Path], trials: int, workers: int
) -> Iterator[tuple[Path, dict[str, object] | Exception]]:
    """(directory, score or the exception it raised) of each best, kept scores first, the
    rest here or in ``workers`` processes (each stepping its simulators on one thread)."""
    kept = {d: kept_score(d, trials) for d in directories}
    todo = [d for d, score in kept.items() if score is None]
    for directory, score in kept.items():
        if score is not None:
            yield directory, _with_history(directory, score)
    if workers == 1 or len(todo) < 2:
        for directory in todo:
            try:
                yield directory, score_best(directory, trials)
            except Exception as error:  # named with its run, raised when the rest are done
                yield directory, error
        return
    pool = process_pool(min(workers, len(todo)))
    try:
        futures = {pool.submit(score_best, d, trials, nthread=1): d for d in todo}
        for future in concurrent.futures.as_completed(futures):
            error = future.exception()
            yield futures[future], future.result() if error is None else error
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)  # interrupted: the workers follow
        raise
    pool.shutdown()
