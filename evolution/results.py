"""The reproduction's results: the paper's claims counted over the populations, with spreads
and intervals, and the Markdown table of them beside the paper's figures.

Each population's best has been scored (``reproduce.score_best``) on the same fresh trials; these
functions only count and write.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from sagabot.model.params import WALL_HEIGHT

#: Where the ablations' runs live within a reproduction, as ``ablations/NAME``.
ABLATIONS_DIR = "ablations"
#: Near-optimal: a best controller whose mean E over the fresh trials at height 15 is at least
#: this fraction of the pose oracle's median (the best a trial allows).
NEAR_OPTIMAL = 0.8
#: Holds up below 15: it works at 15 (a mean E of at least this fraction of the near-optimal
#: threshold), and at every wall height from 5 up to 15 its mean E is at least this fraction of
#: its mean at 15.
HOLDS_UP = 0.5
#: *paper*: which controllers held up below height 15.
PAPER_HOLDS_UP = "C1 no, C2 yes; the varying-height ones yes"
#: *paper*: the share of populations that reached near-optimal behaviour ("roughly half").
PAPER_SHARE = 0.5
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


def holds_up(heights: list[dict[str, float]], threshold: float) -> bool:
    """Whether a controller that works at height 15 (a mean E of at least HOLDS_UP of the
    near-optimal ``threshold``) keeps HOLDS_UP of its mean there at every lower height."""
    at_15 = next(h["mean"] for h in heights if h["wall_height"] == WALL_HEIGHT)
    lower = [h["mean"] for h in heights if h["wall_height"] <= WALL_HEIGHT]
    return at_15 >= HOLDS_UP * threshold and all(mean >= HOLDS_UP * at_15 for mean in lower)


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


def summarise(scored: dict[str, list[dict[str, object]]], oracle: float) -> dict[str, object]:
    """The paper's claims, counted over the populations."""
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
    return summary


def _counts(runs: list[dict[str, object]], threshold: float) -> dict[str, object]:
    """The claims counted over one experiment's populations."""
    n = len(runs)
    near = sum(r["mean"] >= threshold for r in runs)
    reached = [r["reached_level_at"] for r in runs if r.get("reached_level_at") is not None]
    by = sum(g <= REACHED_BY for g in reached)
    held = sum(holds_up(r["generalisation"], threshold) for r in runs)
    return {
        "populations": n,
        "generations": max((r.get("generations", 0) for r in runs), default=0),
        "near_optimal": near,
        "near_optimal_ci95": share_interval(near, n),
        "holds_up_below_15": held,
        "holds_up_below_15_ci95": share_interval(held, n),
        "reached_level_by": by,
        "reached_level_by_ci95": share_interval(by, n),
        "reached_level_at": _spread(reached),
        "mean": _spread([r["mean"] for r in runs]),
        "worst": _spread([r["worst"] for r in runs]),
        "best_trial": _spread([r["best_trial"] for r in runs]),
        "tactile_change": _spread([r["tactile_change"] for r in runs]),
    }


def _range(spread: dict[str, float], fmt: str = ".1f") -> str:
    if math.isnan(spread["median"]):
        return "none"
    return f"{spread['median']:{fmt}} ({spread['min']:{fmt}} to {spread['max']:{fmt}})"


def _share(s: dict[str, object], key: str) -> str:
    low, high = s[f"{key}_ci95"]
    return f"{s[key]} of {s['populations']} ({low:.0%} to {high:.0%})"


def _differences(summary: dict[str, object]) -> list[str]:
    """Where ours differs from the paper, said plainly from the numbers."""
    fixed, varying = summary["fixed"], summary["varying"]
    lines = []
    for name, s in (("fixed height", fixed), ("varying heights", varying)):
        low, high = s["near_optimal_ci95"]
        if not low <= PAPER_SHARE <= high:
            side = "more" if low > PAPER_SHARE else "fewer"
            lines.append(
                f"- {name}: {s['near_optimal']} of {s['populations']} populations near-optimal, "
                f"{side} than the paper's roughly half (95% interval {low:.0%} to {high:.0%})."
            )
    if fixed["populations"] and not fixed["holds_up_below_15"]:
        lines.append(
            f"- fixed height: none of the {fixed['populations']} best controllers holds up below "
            "15, where one of the paper's two (C2) did."
        )
    if varying["holds_up_below_15_ci95"][1] < PAPER_SHARE:
        lines.append(
            f"- varying heights: {_share(varying, 'holds_up_below_15')} best controllers hold "
            "up below 15, where the paper found its varying-height controllers height-invariant."
        )
    best = max(fixed["best_trial"]["max"], varying["best_trial"]["max"])
    if not 75 <= best <= 85:
        lines.append(f"- the best single trial scores {best:.1f}, outside the paper's 75-85.")
    for name, s in summary["ablations"].items():
        lines.append(
            f"- undoing our choice ({name}): {_share(s, 'reached_level_by')} populations reached "
            f"fitness {FITNESS_LEVEL:g} by generation {REACHED_BY}, against "
            f"{_share(fixed, 'reached_level_by')} with our defaults; near-optimal "
            f"{s['near_optimal']} of {s['populations']} after {s['generations']} generations."
        )
    return lines or ["- nowhere that these counts can tell."]


def markdown(
    summary: dict[str, object],
    scored: dict[str, list[dict[str, object]]],
    trials: int,
    ablation_settings: dict[str, dict[str, object]],
) -> str:
    """results.md: the claims beside the paper's figures, the ablations, every run."""
    fixed, varying = summary["fixed"], summary["varying"]

    def both(key: str, fmt: str = ".1f") -> str:
        return f"{_range(fixed[key], fmt)} | {_range(varying[key], fmt)}"

    def count(key: str) -> str:
        return " | ".join(f"{s[key]} of {s['populations']}" for s in (fixed, varying))

    oracle, threshold = summary["oracle_median"], summary["near_optimal_threshold"]
    lines = [
        "# The paper's results, reproduced",
        "",
        f"Near-optimal: a best controller whose mean E over {trials} fresh trials at height "
        f"15 is at least {NEAR_OPTIMAL:.0%} of the pose oracle's median ({oracle:.1f}): "
        f"{threshold:.1f}. Holds up below 15: a mean E of at least {HOLDS_UP * threshold:.1f} at "
        f"15, and at every height from 5 to 15 at least {HOLDS_UP:.0%} of its mean at 15. "
        "Spreads: median (min to max) over the populations; shares with Wilson's 95% interval.",
        "",
        "| claim | the paper | fixed height 15 | heights from [5, 40] |",
        "| --- | --- | --- | --- |",
        *(
            f"| {claim} | {paper} | {ours} |"
            for claim, paper, ours in (
                (
                    "populations near-optimal",
                    "roughly half",
                    f"{_share(fixed, 'near_optimal')} | {_share(varying, 'near_optimal')}",
                ),
                ("best single-trial E", "75-85", both("best_trial")),
                ("tactile lesion: change of mean E", "none", both("tactile_change", "+.2f")),
                ("hold up below height 15", PAPER_HOLDS_UP, count("holds_up_below_15")),
                (
                    f"first generation with fitness {FITNESS_LEVEL:g}",
                    "not given",
                    both("reached_level_at", ".0f"),
                ),
                ("mean E at height 15", "not given", both("mean")),
                ("worst trial at height 15", "not given", both("worst")),
            )
        ),
    ]
    if summary["ablations"]:
        lines += [
            "",
            "Ablations: the fixed-height experiment, the same seeds, one open choice undone.",
            "",
            f"| ablation | settings | generations | fitness {FITNESS_LEVEL:g} by generation "
            f"{REACHED_BY} | first generation with it | near-optimal | mean E at 15 |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        rows = [("none (ours)", "defaults", fixed)] + [
            (name, ", ".join(f"{k} = {v}" for k, v in ablation_settings[name].items()), s)
            for name, s in summary["ablations"].items()
        ]
        for name, settings, s in rows:
            lines.append(
                f"| {name} | {settings} | {s['generations']} | {_share(s, 'reached_level_by')} | "
                f"{_range(s['reached_level_at'], '.0f')} | {s['near_optimal']} of "
                f"{s['populations']} | {_range(s['mean'])} |"
            )
    lines += ["", "Where ours differs from the paper:", "", *_differences(summary)]
    lines += [
        "",
        "| run | evolved fitness | mean E at 15 | worst | best trial | tactile change | holds up |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, runs in scored.items():
        for r in runs:
            held = "yes" if holds_up(r["generalisation"], threshold) else "no"
            cells = [
                f"{name}/{Path(r['run']).name}",
                f"{r['evolved_fitness']:.1f}",
                f"{r['mean']:.1f}",
                f"{r['worst']:.1f}",
                f"{r['best_trial']:.1f}",
                f"{r['tactile_change']:+.2f}",
                held,
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
