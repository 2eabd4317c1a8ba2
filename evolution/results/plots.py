"""The reproduction's figures: every population's curve over wall heights, and every best's
``holds_down_to`` against its acceptance angle beside the sampling's geometry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sagabot.evolution.analysis.generalisation import HOLD_SHARE
from sagabot.evolution.analysis.sampling import meets_down_to, row_angles
from sagabot.evolution.figures import plot_generalisation_by_experiment, plot_sampling_geometry
from sagabot.evolution.results.counts import held_down_to
from sagabot.model.params import WALL_HEIGHT

#: The figure of every population's curve, beside results.md.
CURVES_FIGURE = "generalisation.png"
#: The figure of the eyes' sampling against the wall, beside results.md.
GEOMETRY_FIGURE = "sampling.png"


def plot_geometry(
    path: str | Path, scored: dict[str, list[dict[str, object]]], summary: dict[str, object]
) -> Path | None:
    """Every best's holds_down_to (as the counts take it: none where it does not work at 15)
    against its acceptance angle, beside the heights down to which its nearest and its top
    sample rows meet the wall from the centre; the runs scored with their sampling, or None
    where none was."""
    threshold = summary["near_optimal_threshold"]
    bests = {
        name: [
            (r["sampling"]["accept_deg"], held_down_to(r["generalisation"], threshold))
            for r in runs
            if "sampling" in r
        ]
        for name, runs in scored.items()
    }
    bests = {name: points for name, points in bests.items() if points}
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
