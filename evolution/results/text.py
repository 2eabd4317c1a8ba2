"""results.md: the paper's claims beside ours, the ablations and their tests, the sampling
table, where ours differs from the paper, and one row per run; written from the counts
(``counts.summarise``) and the scores they were counted from.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sagabot.evolution.ablations import Ablation
from sagabot.evolution.analysis.generalisation import HOLD_FROM, HOLD_SHARE
from sagabot.evolution.analysis.sampling import CENTRE_DISTANCE, meets_down_to, row_angles
from sagabot.evolution.results.counts import (
    FITNESS_LEVEL,
    NEAR_OPTIMAL,
    REACHED_BY,
    SAME_FOR_ANY_LENGTH,
    SIGNIFICANCE,
    TESTED,
    WORKS,
    ablation_tests,
    held_down_to,
    ranked,
)
from sagabot.evolution.results.plots import CURVES_FIGURE, GEOMETRY_FIGURE
from sagabot.model.params import EYE_HEIGHT

#: *paper*: which controllers held at every height from 5 to 40.
PAPER_HOLDS = "C1 no, C2 yes; the varying-height ones yes"
#: *paper*: the share of populations that reached near-optimal behaviour ("roughly half").
PAPER_SHARE = 0.5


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
        "wall height scored (its curve's level) and for the height each best holds down to "
        "(one that holds nowhere ranked above every height). Where the generations differ, the "
        "tests compare runs of different lengths, and only the first generations' progress is "
        "read.",
        "",
        f"| ablation | against | fitness {FITNESS_LEVEL:g} by generation {REACHED_BY} | "
        f"near-optimal | hold from 5 | hold from {HOLD_FROM:g} | mean E over the heights | "
        "holds down to |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, a in ablations.items():
        tests = ablation_tests(summary["ablations"][name], summary[a.experiment])
        cells = [f"p = {tests[key]:.3f}" for key in TESTED]
        lines.append(f"| {name} | {a.experiment} | " + " | ".join(cells) + " |")
    return lines


def _sampling_table(scored: dict[str, list[dict[str, object]]], threshold: float) -> list[str]:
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
            f"{_height(held_down_to(r['generalisation'], threshold))} / "
            f"{_height(held_down_to(seen['fine_curve'], threshold))}",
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
    """The search for a C2, said from its counts: what was found, or what finding none bounds,
    set by set."""
    search = summary.get("c2_search")
    if not search or not search["tried"]:
        return []
    head = (
        f"- A C2 searched for: a best evolved at 15 alone that is near-optimal at 15 and holds "
        f"down to 5. Tried: {search['tried']} bests, {search['near_optimal']} of them "
        "near-optimal."
    )
    if search["found"]:
        body = f" Found {len(search['found'])}: {', '.join(search['found'])}."
    else:
        body = (
            " None found. Set by set, finding none puts the share of such runs that give a C2 "
            "at (Wilson's 95% upper bound):"
        )
    per_set = "; ".join(
        f"{name} ({s['generations']} generations) {s['found']} of {s['tried']}, "
        f"{s['near_optimal']} near-optimal, "
        + (
            f"{s['found_ci95'][1]:.0%} or less"
            if not s["found"]
            else f"{s['found_ci95'][0]:.0%} to {s['found_ci95'][1]:.0%}"
        )
        for name, s in search["sets"].items()
    )
    nearest = "; ".join(f"{r['run']} {_height(r['holds_down_to'])}" for r in search["nearest"])
    tail = f" The near-optimal ones that hold lowest (holds down to): {nearest}." if nearest else ""
    return [f"{head}{body} {per_set}.{tail}"]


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
    "holds_down_to": "the median height held down to",
}


def _told(s: dict[str, object], key: str) -> str:
    if key == "mean_over_heights":
        return f"{float(np.median(s[key])):.1f}"
    if key == "holds_down_to":
        median = float(np.median(ranked(s[key])))
        return "none" if math.isinf(median) else f"{median:g}"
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
    lines += _sampling_table(scored, threshold)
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
