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

from sagabot.evolution.ablations import Ablation
from sagabot.evolution.analysis.generalisation import HOLD_FROM, HOLD_SHARE, holds_down_to
from sagabot.evolution.analysis.sampling import CENTRE_DISTANCE, meets_down_to, row_angles
from sagabot.evolution.figures import plot_generalisation_by_experiment, plot_sampling_geometry
from sagabot.evolution.significance import fisher_exact, mcnemar_exact, rank_sum
from sagabot.model.params import EYE_HEIGHT, WALL_HEIGHT, WALL_HEIGHT_RANGE

#: Where the ablations' runs live within a reproduction, as ``ablations/NAME``.
ABLATIONS_DIR = "ablations"
#: Near-optimal: a best controller whose mean E over the fresh trials at height 15 is at least
#: this fraction of the pose oracle's median (the best a trial allows).
NEAR_OPTIMAL = 0.8
#: Works at 15: a mean E there of at least this fraction of the near-optimal threshold. Only a
#: controller that works at 15 is counted as holding at other heights (one that scores nothing
#: anywhere would hold trivially).
WORKS = 0.5
#: *paper*: which controllers held at every height from 5 to 40.
PAPER_HOLDS = "C1 no, C2 yes; the varying-height ones yes"
#: *paper*: the share of populations that reached near-optimal behaviour ("roughly half").
PAPER_SHARE = 0.5
#: A run's progress, comparable across runs of different lengths: the first generation whose
#: best fitness (the worst of its 8 trials) reached FITNESS_LEVEL, counted by REACHED_BY.
FITNESS_LEVEL = 50.0
REACHED_BY = 60
#: The figure of every population's curve, beside results.md.
CURVES_FIGURE = "generalisation.png"
#: The figure of the eyes' sampling against the wall, beside results.md.
GEOMETRY_FIGURE = "sampling.png"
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


def plot_geometry(path: str | Path, scored: dict[str, list[dict[str, object]]]) -> Path | None:
    """Every best's holds_down_to against its acceptance angle, beside the heights down to
    which its nearest and its top sample rows meet the wall from the centre (the runs scored
    with their sampling), or None where none was."""
    bests = {
        name: [(r["sampling"]["accept_deg"], r.get("holds_down_to")) for r in runs]
        for name, runs in scored.items()
        if runs and all("sampling" in r for r in runs)
    }
    if not bests:
        return None
    angles = np.linspace(5.0, 90.0, 200)
    rows = np.array([row_angles(math.radians(a)) for a in angles])
    limits = {
        "nearest rows (a/8) meet the wall down to": (
            angles,
            np.array([meets_down_to(d) for d in rows[:, 0]]),
        ),
        "top rows (3a/8) meet the wall down to": (
            angles,
            np.array([meets_down_to(d) for d in rows[:, -1]]),
        ),
    }
    return plot_sampling_geometry(path, limits, bests)


def plot_curves(
    path: str | Path, scored: dict[str, list[dict[str, object]]], summary: dict[str, object]
) -> Path:
    """Every population's mean E over wall heights, one panel per experiment and ablation."""
    curves, holds = {}, {}
    for name, runs in scored.items():
        counts = summary["ablations"].get(name.split("/", 1)[-1]) if "/" in name else summary[name]
        labels = [Path(str(r["run"])).name for r in runs]
        curves[name] = {label: r["generalisation"] for label, r in zip(labels, runs, strict=True)}
        holds[name] = dict(zip(labels, counts["holds_down_to"], strict=True))
    return plot_generalisation_by_experiment(
        path, curves, holds, trained=WALL_HEIGHT, share=HOLD_SHARE
    )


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


def c2_search(
    scored: dict[str, list[dict[str, object]]],
    threshold: float,
    settings: dict[str, dict[str, object]],
) -> dict[str, object]:
    """The paper's C2 searched for: the bests evolved at height 15 alone (the fixed experiment
    and each ablation of it) that are near-optimal at 15 (``threshold``) and hold down to 5;
    how many were tried, in which sets, and the near-optimal ones that hold lowest."""
    fixed = [
        name
        for name in scored
        if name == "fixed"
        or (
            name.startswith(f"{ABLATIONS_DIR}/")
            and name.split("/", 1)[1] in settings
            and Ablation.from_settings(settings[name.split("/", 1)[1]]).experiment == "fixed"
        )
    ]
    found, near = [], []
    for name in fixed:
        for r in scored[name]:
            if r["mean"] < threshold:
                continue
            lowest = held_down_to(r["generalisation"], threshold)
            label = f"{name}/{Path(str(r['run'])).name}"
            near.append({"run": label, "mean": r["mean"], "holds_down_to": lowest})
            if _holds(lowest, WALL_HEIGHT_RANGE[0]):
                found.append(label)
    near.sort(key=lambda r: (r["holds_down_to"] is None, r["holds_down_to"] or 0.0))
    tried = sum(len(scored[name]) for name in fixed)
    return {
        "sets": {name: len(scored[name]) for name in fixed},
        "tried": tried,
        "near_optimal": len(near),
        "found": found,
        "found_ci95": share_interval(len(found), tried),
        "nearest": near[:NEAREST],
    }


#: The near-optimal bests the C2 search lists, those that hold lowest first.
NEAREST = 5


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


def _range(spread: dict[str, float], fmt: str = ".1f") -> str:
    if math.isnan(spread["median"]):
        return "none"
    return f"{spread['median']:{fmt}} ({spread['min']:{fmt}} to {spread['max']:{fmt}})"


def _share(s: dict[str, object], key: str) -> str:
    low, high = s[f"{key}_ci95"]
    return f"{s[key]} of {s['populations']} ({low:.0%} to {high:.0%})"


def _ablation_tables(
    summary: dict[str, object], settings: dict[str, dict[str, object]]
) -> list[str]:
    """Each ablation beside the experiment it changes, and the tests of each difference."""
    if not summary["ablations"]:
        return []
    ablations = {name: Ablation.from_settings(settings[name]) for name in summary["ablations"]}
    lines = [
        "",
        "Ablations: one of the experiments, the same seeds, some settings changed.",
        "",
        f"| ablation | experiment | settings | generations | fitness {FITNESS_LEVEL:g} by "
        f"generation {REACHED_BY} | first generation with it | near-optimal | mean E at 15 | "
        f"hold from 5 | hold from {HOLD_FROM:g} |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    rows = [(f"none ({name})", name, "defaults", summary[name]) for name in ("fixed", "varying")]
    rows += [
        (name, a.experiment, a.describe(), summary["ablations"][name])
        for name, a in ablations.items()
    ]
    for name, experiment, described, s in rows:
        lines.append(
            f"| {name} | {experiment} | {described} | {s['generations']} | "
            f"{_share(s, 'reached_level_by')} | {_range(s['reached_level_at'], '.0f')} | "
            f"{s['near_optimal']} of {s['populations']} | {_range(s['mean'])} | "
            f"{s['holds_from_5']} of {s['populations']} | "
            f"{s['holds_from_7_5']} of {s['populations']} |"
        )
    lines += [
        "",
        "Each ablation against its experiment: two-sided p of Fisher's exact test for each share, "
        "and of the Wilcoxon-Mann-Whitney rank-sum test for each population's mean E over every "
        "wall height scored (its curve's level). Where the generations differ, the shares "
        "compare runs of different lengths.",
        "",
        f"| ablation | against | fitness {FITNESS_LEVEL:g} by generation {REACHED_BY} | "
        f"near-optimal | hold from 5 | hold from {HOLD_FROM:g} | mean E over the heights |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, a in ablations.items():
        tests = ablation_tests(summary["ablations"][name], summary[a.experiment])
        cells = [f"p = {tests[key]:.3f}" for key in TESTED]
        lines.append(f"| {name} | {a.experiment} | " + " | ".join(cells) + " |")
    return lines


#: The shares and the measure each ablation is tested on against its experiment.
TESTED = ("reached_level_by", "near_optimal", "holds_from_5", "holds_from_7_5", "mean_over_heights")
#: The test that compares runs of any length alike (the first generations of each).
SAME_FOR_ANY_LENGTH = ("reached_level_by",)
#: A difference is reported as one where its test's p is below this.
SIGNIFICANCE = 0.05


def ablation_tests(ablation: dict[str, object], base: dict[str, object]) -> dict[str, float]:
    """Two-sided p of each difference between an ablation's counts and its experiment's:
    Fisher's exact test for the shares, the rank-sum test for the curves' levels."""
    tests = {
        key: fisher_exact(ablation[key], ablation["populations"], base[key], base["populations"])
        for key in TESTED[:-1]
    }
    tests["mean_over_heights"] = rank_sum(ablation["mean_over_heights"], base["mean_over_heights"])
    return tests


def _sampling_table(scored: dict[str, list[dict[str, object]]]) -> list[str]:
    """Each best's eyes beside what they read at the centre and its E at the table's heights,
    under the paper's 4 x 4 sampling and under 8 x 8 (the scoring only); runs scored without it
    are left out."""
    rows = [(name, r) for name, runs in scored.items() for r in runs if "sampling" in r]
    if not rows:
        return []
    heights = rows[0][1]["sampling"]["heights"]
    extents = rows[0][1]["sampling"]["wall_extent_deg"]
    at = ", ".join(f"{h:g}" for h in heights)
    geometry = "; ".join(
        f"{h:g}: {-below:.1f}° to +{above:.1f}°"
        for h, (below, above) in zip(heights, extents, strict=True)
    )
    lines = [
        "",
        "Sampling: each best's eyes, the angle of its sample rows nearest the optical axis "
        "(a/8 of its acceptance angle a under 4 x 4, a/16 under 8 x 8), the left eye's reading "
        f"at the arena's centre and its mean E at heights {at}, under the paper's 4 x 4 "
        "sampling and under 8 x 8 (the scoring only: the controllers evolved under 4 x 4). "
        f"From the centre the wall spans, by height, {geometry} about an eye's axis: where a/8 "
        "exceeds both, no row of 4 x 4 meets the wall. A row at angle b above the axis meets "
        f"the wall from the centre down to the height {EYE_HEIGHT:g} + {CENTRE_DISTANCE:g} tan b "
        "and leaves it below: the rows column gives that height for the nearest rows (a/8) "
        "and the top ones (3a/8), beside the height the best holds down to.",
        "",
        f"![Each best's holds_down_to against where its rows leave the wall]({GEOMETRY_FIGURE})",
        "",
        "| run | mount | accept | a/8 | rows on the wall down to, a/8 / 3a/8 | "
        "centre reading 4 x 4 | centre reading 8 x 8 | mean E, 4 x 4 | mean E, 8 x 8 | "
        "holds down to, 4 x 4 / 8 x 8 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, r in rows:
        seen = r["sampling"]
        coarse = {p["wall_height"]: p["mean"] for p in r["generalisation"]}
        fine = {p["wall_height"]: p["mean"] for p in seen["fine_curve"]}

        cells = [
            f"{name}/{Path(str(r['run'])).name}",
            f"{seen['mount_deg']:.0f}°",
            f"{seen['accept_deg']:.0f}°",
            f"{seen['nearest_row_deg']:.1f}°",
            " / ".join(
                f"{meets_down_to(b):.1f}" for b in row_angles(math.radians(seen["accept_deg"]))
            ),
            ", ".join(f"{v * 16:.0f}/16" for v in seen["centre"]),
            ", ".join(f"{v * 64:.0f}/64" for v in seen["fine_centre"]),
            ", ".join(f"{coarse[h]:.1f}" for h in heights),
            ", ".join(f"{fine[h]:.1f}" for h in heights),
            f"{_height(r.get('holds_down_to'))} / {_height(seen['fine_holds_down_to'])}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _fine_lines(summary: dict[str, object]) -> list[str]:
    """Per experiment and ablation, how many bests hold under 8 x 8 against 4 x 4, tested."""
    sets = {name: summary[name] for name in ("fixed", "varying") if name in summary}
    sets.update(summary["ablations"])
    lines = []
    for name, s in sets.items():
        fine = s.get("fine")
        if fine is None:
            continue
        said = []
        for key, height in (("holds_from_5", "5"), ("holds_from_7_5", f"{HOLD_FROM:g}")):
            change = fine[f"{key}_change"]
            said.append(
                f"{fine[key]} of {s['populations']} hold from {height} (4 x 4: {s[key]}; "
                f"{change['gained']} gained, {change['lost']} lost, McNemar's exact "
                f"p = {fine[f'{key}_p']:.3f})"
            )
        told = any(fine[f"{key}_p"] < SIGNIFICANCE for key in ("holds_from_5", "holds_from_7_5"))
        reading = (
            "a change the test supports"
            if told
            else f"no change the test can tell at p < {SIGNIFICANCE:g}"
        )
        lines.append(f"- {name}: " + "; ".join(said) + f": {reading}.")
    if not lines:
        return []
    return [
        "",
        "The same bests scored under 8 x 8 samples an eye (the scoring only), against the "
        "paper's 4 x 4 (McNemar's exact test, two-sided, on the bests that changed):",
        "",
        *lines,
    ]


#: Falls below 15 (C1): holds down to no height of this or lower.
FALLS_ABOVE = 10.0


def _claims(summary: dict[str, object]) -> list[str]:
    """Each of the paper's generalisation claims, reproduced or not, from the counts."""
    fixed, varying = summary["fixed"], summary["varying"]
    n_fixed, n_varying = fixed["populations"], varying["populations"]
    falls = sum(h is None or h > FALLS_ABOVE for h in fixed["holds_down_to"])
    c1 = "reproduced" if falls else "not reproduced"
    c2 = "reproduced" if fixed["holds_from_5"] else "not reproduced"
    invariant = "reproduced" if 2 * varying["holds_from_5"] >= n_varying else "not reproduced"
    lines = [
        f'- C1, evolved at 15, "rapidly deteriorated as the wall height was reduced below 15": '
        f"{c1}. {falls} of {n_fixed} fixed-height bests hold at no height of {FALLS_ABOVE:g} or "
        f"below (`holds_down_to` above {FALLS_ABOVE:g}, or none).",
        f"- C2, evolved at 15 alone, works at every height from 5 to 40: {c2}. "
        f"{_share(fixed, 'holds_from_5')} fixed-height bests hold at every height from 5 to 40; "
        f"{_share(fixed, 'holds_from_7_5')} from {HOLD_FROM:g}.",
        f"- Controllers evolved with varying heights are height-invariant: {invariant}. "
        f"{_share(varying, 'holds_from_5')} varying-height bests hold at every height from 5 to "
        f"40; {_share(varying, 'holds_from_7_5')} from {HOLD_FROM:g}.",
    ]
    for name, s in summary["ablations"].items():
        if s["holds_from_5"] or s["holds_from_7_5"]:
            lines.append(
                f"- With {name}: {s['holds_from_5']} of {s['populations']} hold from 5, "
                f"{s['holds_from_7_5']} of {s['populations']} from {HOLD_FROM:g}."
            )
    return lines


def _c2_lines(summary: dict[str, object]) -> list[str]:
    """The search for a C2, said from its counts: what was found, or what finding none bounds."""
    search = summary.get("c2_search")
    if not search or not search["tried"]:
        return []
    sets = ", ".join(f"{name} {n}" for name, n in search["sets"].items())
    low, high = search["found_ci95"]
    head = (
        f"- A C2 searched for: a best evolved at 15 alone that is near-optimal at 15 and holds "
        f"down to 5. Tried: {search['tried']} bests ({sets}), {search['near_optimal']} of them "
        "near-optimal."
    )
    if search["found"]:
        body = (
            f" Found {len(search['found'])} ({low:.0%} to {high:.0%} of such runs): "
            f"{', '.join(search['found'])}."
        )
    else:
        body = (
            f" None found: 0 of {search['tried']} puts the share of such runs that give a C2 "
            f"at {high:.0%} or less (Wilson's 95% upper bound); a rarer C2 is not ruled out."
        )
    nearest = "; ".join(f"{r['run']} {_height(r['holds_down_to'])}" for r in search["nearest"])
    tail = f" The near-optimal ones that hold lowest (holds down to): {nearest}." if nearest else ""
    return [head + body + tail]


def _height(h: float | None) -> str:
    """A height, or "none"."""
    return "none" if h is None else f"{h:g}"


def _lowest(*experiments: dict[str, object]) -> str:
    """Each experiment's ``holds_down_to`` values, lowest first ("none": does not hold at 40
    or does not work at 15)."""
    cells = []
    for s in experiments:
        values = sorted(s["holds_down_to"], key=lambda h: (h is None, h or 0.0))
        cells.append(", ".join(_height(h) for h in values) or "none")
    return " | ".join(cells)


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
    if fixed["populations"] and not fixed["holds_from_5"]:
        lines.append(
            f"- fixed height: none of the {fixed['populations']} best controllers holds at every "
            f"height from 5 to 40, where one of the paper's two (C2) did; "
            f"{_share(fixed, 'holds_from_7_5')} hold from {HOLD_FROM:g} to 40."
        )
    if varying["holds_from_5_ci95"][1] < PAPER_SHARE:
        lines.append(
            f"- varying heights: {_share(varying, 'holds_from_5')} best controllers hold at every "
            f"height from 5 to 40, where the paper found its varying-height controllers "
            f"height-invariant; {_share(varying, 'holds_from_7_5')} hold from {HOLD_FROM:g} to 40."
        )
    best = max(fixed["best_trial"]["max"], varying["best_trial"]["max"])
    if not 75 <= best <= 85:
        lines.append(f"- the best single trial scores {best:.1f}, outside the paper's 75-85.")
    return lines or ["- nowhere that these counts can tell."]


def _ablation_readings(
    summary: dict[str, object], settings: dict[str, dict[str, object]]
) -> list[str]:
    """What each ablation changed, said only where a test supports it."""
    lines = []
    for name, s in summary["ablations"].items():
        a = Ablation.from_settings(settings[name])
        base = summary[a.experiment]
        lines.append(
            f"- {name} ({a.describe()}, {a.experiment} experiment): "
            f"{_share(s, 'reached_level_by')} populations reached fitness {FITNESS_LEVEL:g} by "
            f"generation {REACHED_BY}, against {_share(base, 'reached_level_by')} with the "
            f"defaults; near-optimal {s['near_optimal']} of {s['populations']} after "
            f"{s['generations']} generations."
        )
        tests = ablation_tests(s, base)
        same_length = s["generations"] == base["generations"]
        told = [
            f"{TEST_WORDS[key]} {_told(s, key)} against {_told(base, key)} (p = {p:.3f})"
            for key, p in tests.items()
            if p < SIGNIFICANCE and (same_length or key in SAME_FOR_ANY_LENGTH)
        ]
        if told:
            lines.append(f"  A difference the tests support: {'; '.join(told)}.")
        else:
            lines.append(
                f"  No difference from the {a.experiment} experiment that the tests can tell at "
                f"p < {SIGNIFICANCE:g}."
            )
        if not same_length:
            lines.append(
                f"  Its runs are {s['generations']} generations long against "
                f"{base['generations']}: only the first generations' progress (fitness "
                f"{FITNESS_LEVEL:g} by generation {REACHED_BY}) is compared."
            )
    return lines


TEST_WORDS = {
    "reached_level_by": f"fitness {FITNESS_LEVEL:g} by generation {REACHED_BY}",
    "near_optimal": "near-optimal",
    "holds_from_5": "holding from 5",
    "holds_from_7_5": f"holding from {HOLD_FROM:g}",
    "mean_over_heights": "median mean E over the heights",
}


def _told(s: dict[str, object], key: str) -> str:
    if key == "mean_over_heights":
        return f"{float(np.median(s[key])):.1f}"
    return f"{s[key]} of {s['populations']}"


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

    oracle, threshold = summary["oracle_median"], summary["near_optimal_threshold"]
    lines = [
        "# The paper's results, reproduced",
        "",
        f"Near-optimal: a best controller whose mean E over {trials} fresh trials at height "
        f"15 is at least {NEAR_OPTIMAL:.0%} of the pose oracle's median ({oracle:.1f}): "
        f"{threshold:.1f}. Holds down to h: it works at 15 (a mean E of at least "
        f"{WORKS * threshold:.1f} there), and at every height from h to 40 its mean E is at least "
        f"{HOLD_SHARE:.0%} of its mean at 15 (`holds_down_to`: the lowest such h). "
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
                (
                    "hold at every height from 5 to 40",
                    PAPER_HOLDS,
                    f"{_share(fixed, 'holds_from_5')} | {_share(varying, 'holds_from_5')}",
                ),
                (
                    f"hold from {HOLD_FROM:g} to 40",
                    "not given",
                    f"{_share(fixed, 'holds_from_7_5')} | {_share(varying, 'holds_from_7_5')}",
                ),
                ("holds down to (each population)", "not given", _lowest(fixed, varying)),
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
    lines += _ablation_tables(summary, ablation_settings)
    lines += [
        "",
        f"![Every population's mean E over wall heights]({CURVES_FIGURE})",
        "",
        f"*Every population's mean E over the {trials} fresh trials at each wall height; a dot "
        "where it holds down to.*",
    ]
    lines += _sampling_table(scored)
    lines += _fine_lines(summary)
    lines += ["", "The paper's generalisation claims:", "", *_claims(summary)]
    lines += _c2_lines(summary)
    lines += ["", "Where ours differs from the paper:", "", *_differences(summary)]
    if summary["ablations"]:
        lines += [
            "",
            "What the ablations changed:",
            "",
            *_ablation_readings(summary, ablation_settings),
        ]
    lines += [
        "",
        "| run | evolved fitness | mean E at 15 | worst | best trial | tactile change | "
        "holds down to |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, runs in scored.items():
        for r in runs:
            lowest = held_down_to(r["generalisation"], threshold)
            held = _height(lowest)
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
