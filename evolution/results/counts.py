"""The reproduction's claims counted over the populations: shares with Wilson's intervals,
spreads, how far each best holds over wall heights, the tests of each ablation against its
experiment, and the search for a C2.

Each population's best has been scored (``best_score.score_best``) on the same fresh trials; these
functions only count.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from sagabot.evolution.ablations import Ablation
from sagabot.evolution.analysis.generalisation import HOLD_FROM, holds_down_to
from sagabot.evolution.significance import fisher_exact, mcnemar_exact, rank_sum
from sagabot.model.params import WALL_HEIGHT, WALL_HEIGHT_RANGE

#: Where the ablations' runs live within a reproduction, as ``ablations/NAME``.
ABLATIONS_DIR = "ablations"
#: Near-optimal: a best controller whose mean E over the fresh trials at height 15 is at least
#: this fraction of the pose oracle's median (the best a trial allows).
NEAR_OPTIMAL = 0.8
#: Works at 15: a mean E there of at least this fraction of the near-optimal threshold. Only a
#: controller that works at 15 is counted as holding at other heights (one that scores nothing
#: anywhere would hold trivially).
WORKS = 0.5
#: A run's progress, comparable across runs of different lengths: the first generation whose
#: best fitness (the worst of its 8 trials) reached FITNESS_LEVEL, counted by REACHED_BY.
FITNESS_LEVEL = 50.0
REACHED_BY = 60
#: z of a two-sided 95% interval.
Z95 = 1.959964


def first_reaching(directory: str | Path, level: float = FITNESS_LEVEL) -> int | None:
    """The first generation of a run whose best fitness reached ``level`` (generations.csv),
    or None if none did."""
    with open(Path(directory) / "generations.csv", newline="") as file:
        for row in csv.DictReader(file):
            if float(row["best"]) >= level:
                return int(row["generation"])
    return None


def share_interval(k: int, n: int) -> tuple[float, float]:
    """Wilson's 95% score interval for a share of k successes in n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    z2 = Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def held_down_to(heights: list[dict[str, float]], threshold: float) -> float | None:
    """The lowest wall height a controller holds down to (``holds_down_to``: every height from
    there to 40 at least HOLD_SHARE of its mean E at 15), if it works at 15 (a mean E of at
    least WORKS of the near-optimal ``threshold``); None otherwise."""
    at_15 = next(h["mean"] for h in heights if h["wall_height"] == WALL_HEIGHT)
    return holds_down_to(heights) if at_15 >= WORKS * threshold else None


def _holds(lowest: float | None, height: float) -> bool:
    return lowest is not None and lowest <= height


def _spread(values: list[float]) -> dict[str, float]:
    array = np.asarray(values, dtype=np.float64)
    if array.size == 0:
        nan = float("nan")
        return {"median": nan, "min": nan, "max": nan}
    return {
        "median": float(np.median(array)),
        "min": float(array.min()),
        "max": float(array.max()),
    }


def summarise(
    scored: dict[str, list[dict[str, object]]],
    oracle: float,
    settings: dict[str, dict[str, object]] | None = None,
) -> dict[str, object]:
    """The paper's claims, counted over the populations; ``settings`` (each ablation's, as
    results.json keeps them) tell which ablations the search for a C2 takes in."""
    threshold = NEAR_OPTIMAL * oracle
    summary: dict[str, object] = {"oracle_median": oracle, "near_optimal_threshold": threshold}
    for name, runs in scored.items():
        if name.startswith(f"{ABLATIONS_DIR}/"):
            continue
        summary[name] = _counts(runs, threshold)
    summary["ablations"] = {
        name.split("/", 1)[1]: _counts(runs, threshold)
        for name, runs in scored.items()
        if name.startswith(f"{ABLATIONS_DIR}/")
    }
    summary["c2_search"] = c2_search(scored, threshold, settings or {})
    return summary


def _experiment_of(name: str, settings: dict[str, dict[str, object]]) -> str | None:
    """The experiment a set of runs belongs to: its own name, or its ablation's experiment
    (None for an ablation whose settings are not given)."""
    if not name.startswith(f"{ABLATIONS_DIR}/"):
        return name
    ablation = settings.get(name.split("/", 1)[1])
    return None if ablation is None else Ablation.from_settings(ablation).experiment


#: The near-optimal bests the C2 search lists, those that hold lowest first.
NEAREST = 5


def c2_search(
    scored: dict[str, list[dict[str, object]]],
    threshold: float,
    settings: dict[str, dict[str, object]],
) -> dict[str, object]:
    """The paper's C2 searched for: the bests evolved at height 15 alone (the fixed experiment
    and each ablation of it) that are near-optimal at 15 (``threshold``) and hold down to 5;
    per set, how many were tried and found, with Wilson's interval for the share of its runs
    that give one (the sets' settings differ, so the shares are not pooled); and the
    near-optimal ones that hold lowest (the nearest to a C2 first: of those that hold lowest,
    the highest mean E at 15)."""
    fixed = [name for name in scored if _experiment_of(name, settings) == "fixed"]
    sets, found, near = {}, [], []
    for name in fixed:
        mine = []
        for r in scored[name]:
            if r["mean"] < threshold:
                continue
            lowest = held_down_to(r["generalisation"], threshold)
            label = f"{name}/{Path(str(r['run'])).name}"
            near.append({"run": label, "mean": r["mean"], "holds_down_to": lowest})
            if _holds(lowest, WALL_HEIGHT_RANGE[0]):
                mine.append(label)
        n = len(scored[name])
        sets[name] = {
            "tried": n,
            "generations": max((r.get("generations", 0) for r in scored[name]), default=0),
            "near_optimal": sum(r["mean"] >= threshold for r in scored[name]),
            "found": len(mine),
            "found_ci95": share_interval(len(mine), n),
        }
        found += mine
    # Those that hold lowest first (None last); among them, the highest mean E at 15.
    near.sort(key=lambda r: (r["holds_down_to"] is None, r["holds_down_to"] or 0.0, -r["mean"]))
    return {
        "sets": sets,
        "tried": sum(s["tried"] for s in sets.values()),
        "near_optimal": len(near),
        "found": found,
        "nearest": near[:NEAREST],
    }


def _counts(runs: list[dict[str, object]], threshold: float) -> dict[str, object]:
    """The claims counted over one experiment's populations."""
    n = len(runs)
    near = sum(r["mean"] >= threshold for r in runs)
    reached = [r["reached_level_at"] for r in runs if r.get("reached_level_at") is not None]
    by = sum(g <= REACHED_BY for g in reached)
    lowest = [held_down_to(r["generalisation"], threshold) for r in runs]
    held = sum(_holds(h, WALL_HEIGHT_RANGE[0]) for h in lowest)
    held_from = sum(_holds(h, HOLD_FROM) for h in lowest)
    counts = {
        "populations": n,
        "generations": max((r.get("generations", 0) for r in runs), default=0),
        "near_optimal": near,
        "near_optimal_ci95": share_interval(near, n),
        "holds_down_to": lowest,
        "holds_from_5": held,
        "holds_from_5_ci95": share_interval(held, n),
        "holds_from_7_5": held_from,
        "holds_from_7_5_ci95": share_interval(held_from, n),
        "mean_over_heights": [
            float(np.mean([h["mean"] for h in r["generalisation"]])) for r in runs
        ],
        "reached_level_by": by,
        "reached_level_by_ci95": share_interval(by, n),
        "reached_level_at": _spread(reached),
        "mean": _spread([r["mean"] for r in runs]),
        "worst": _spread([r["worst"] for r in runs]),
        "best_trial": _spread([r["best_trial"] for r in runs]),
        "tactile_change": _spread([r["tactile_change"] for r in runs]),
    }
    if runs and all("sampling" in r for r in runs):
        counts["fine"] = _fine_counts(runs, lowest, threshold)
    return counts


def _fine_counts(
    runs: list[dict[str, object]], lowest: list[float | None], threshold: float
) -> dict[str, object]:
    """The same bests scored under 8 x 8 samples: how many hold from 5 and from 7.5, and
    McNemar's exact test of each change from the paper's 4 x 4 (the same controllers)."""
    fine = [held_down_to(r["sampling"]["fine_curve"], threshold) for r in runs]
    counts: dict[str, object] = {"holds_down_to": fine}
    for key, height in (("holds_from_5", WALL_HEIGHT_RANGE[0]), ("holds_from_7_5", HOLD_FROM)):
        coarse = [_holds(h, height) for h in lowest]
        finer = [_holds(h, height) for h in fine]
        gained = sum(f and not c for c, f in zip(coarse, finer, strict=True))
        lost = sum(c and not f for c, f in zip(coarse, finer, strict=True))
        counts[key] = sum(finer)
        counts[f"{key}_change"] = {"gained": gained, "lost": lost}
        counts[f"{key}_p"] = mcnemar_exact(gained, lost)
    return counts


#: The shares each ablation is tested on against its experiment (Fisher), and the measures
#: (rank-sum): each best's mean E over the heights, and the height it holds down to (a best
#: that holds nowhere, or does not work at 15, ranked above every height).
SHARES = ("reached_level_by", "near_optimal", "holds_from_5", "holds_from_7_5")
RANKED = ("mean_over_heights", "holds_down_to")
TESTED = SHARES + RANKED
#: The test that compares runs of any length alike (the first generations of each).
SAME_FOR_ANY_LENGTH = ("reached_level_by",)
#: A difference is reported as one where its test's p is below this.
SIGNIFICANCE = 0.05


def ablation_tests(ablation: dict[str, object], base: dict[str, object]) -> dict[str, float]:
    """Two-sided p of each difference between an ablation's counts and its experiment's:
    Fisher's exact test for the shares, the rank-sum test for the curves' levels and for the
    heights held down to."""
    tests = {
        key: fisher_exact(ablation[key], ablation["populations"], base[key], base["populations"])
        for key in SHARES
    }
    for key in RANKED:
        tests[key] = rank_sum(ranked(ablation[key]), ranked(base[key]))
    return tests


def ranked(values: list[float | None]) -> list[float]:
    """A measure as the rank-sum test takes it: a height held down to of None (holds nowhere)
    above every height."""
    return [math.inf if v is None else float(v) for v in values]
