"""``sagabot analyse``: everything the paper does with one evolved controller, in one folder.

On ``trials`` fresh trials (the same ones for every variant: common random numbers) at one wall
height: the original's fitness and every input lesion (one batch), its fitness over wall heights
(one batch), pruning by lesion (a few batches), network diagrams of the original and the pruned
network, and the replay's video, trajectories and activity traces. ``analysis.json`` holds the
numbers; ``pruned.json`` (with the run's ``config.toml`` beside it) is the pruned controller,
which ``sagabot replay`` and ``transfer`` load like any other.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from sagabot.evolution.analysis import rphi
from sagabot.evolution.analysis.diagram import write_network_diagram
from sagabot.evolution.analysis.generalisation import HOLD_FROM, generalisation, holds_down_to
from sagabot.evolution.analysis.lesions import lesion_table, lesion_variants
from sagabot.evolution.analysis.pruning import TOLERANCE, prune
from sagabot.evolution.analysis.sampling import sampling
from sagabot.evolution.analysis.variants import (
    Variant,
    fresh_task,
    run_trace,
    run_variants,
    tile,
)
from sagabot.evolution.config import to_toml
from sagabot.evolution.controller.network import FIRST_HIDDEN, Network
from sagabot.evolution.figures import (
    plot_generalisation,
    plot_rphi_field,
    plot_rphi_intensity,
    plot_rphi_regions,
    plot_rphi_trajectories,
)
from sagabot.evolution.replay import replay
from sagabot.evolution.report import write_report
from sagabot.evolution.source import Saved, load_controller, save_controller
from sagabot.evolution.task import Task, TrialDraws
from sagabot.files.atomic import write_text
from sagabot.model.params import WALL_HEIGHT

#: Trials each variant is scored on.
ANALYSIS_TRIALS = 32
#: Trials the replay's figures show.
REPLAY_TRIALS = 4
#: *paper*: the intensity maps of Figures 9 and 10, at wall heights 5 and 15.
INTENSITY_HEIGHTS = (5.0, 15.0)


@dataclasses.dataclass(frozen=True)
class Analysis:
    """What ``analyse`` made: analysis.json's contents and the folder."""

    results: dict[str, object]
    out: Path


def _network_summary(network: Network) -> dict[str, int]:
    return {"links": len(network.links), "hidden_units": network.n_units - FIRST_HIDDEN}


def analyse(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    trials: int = ANALYSIS_TRIALS,
    wall_height: float = WALL_HEIGHT,
    seed: int = 0,
    tolerance: float = TOLERANCE,
    report: Callable[[str], None] = print,
) -> Analysis:
    """Analyse the controller of ``source`` into ``out``: analysis.json, network.png,
    network_pruned.png (each with .svg and .dot), pruned.json, generalisation.png, and the
    replay's replay.webm, trajectory.png and activity.png."""
    started = time.perf_counter()
    saved = load_controller(source)
    params = saved.config.network
    task = fresh_task(saved.config, trials, wall_height)
    draws = task.draw(np.random.default_rng(seed), 1)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    original = Variant("original", saved.eyes, saved.network)

    report(f"lesions: the original and {len(lesion_variants(original))} lesions x {trials} trials")
    variants = [original, *lesion_variants(original)]
    scores = run_variants(variants, tile(draws, len(variants)), task, params)
    baseline = scores[0]
    lesions = lesion_table(
        baseline, {v.name: s for v, s in zip(variants[1:], scores[1:], strict=True)}
    )

    report("generalisation: wall heights 5 to 40")
    heights = generalisation(original, draws, task, params)
    report("sampling: the eyes' geometry, and the heights again under 8 x 8 sampling")
    seen = sampling(original, draws, task, params, curve=heights)

    report(f"pruning: links and hidden units whose removal keeps fitness within {tolerance:.0%}")
    pruned = prune(original, draws, task, params, tolerance=tolerance, baseline=baseline)
    write_text(out / "config.toml", to_toml(saved.config))
    pruned_file = save_controller(
        out / "pruned.json",
        saved.eyes,
        pruned.network,
        source=str(source),
        fitness=pruned.score.worst,
        scores=pruned.score.scores.tolist(),
    )

    report("figures: network diagrams, generalisation, replay")
    title = f"{Path(source).name}: worst {baseline.worst:.1f}, mean {baseline.mean:.1f}"
    diagrams = write_network_diagram(out / "network.png", saved.network, title=title)
    numbers = {new: old for old, new in pruned.renumber.items()}
    pruned_title = f"pruned: worst {pruned.score.worst:.1f}, mean {pruned.score.mean:.1f}"
    pruned_diagrams = write_network_diagram(
        out / "network_pruned.png", pruned.network, title=pruned_title, original_numbers=numbers
    )
    plot_generalisation(
        out / "generalisation.png",
        {
            f"{Path(source).name}, 4 x 4 samples an eye": heights,
            f"{Path(source).name}, 8 x 8 (scored only)": seen["fine_curve"],
        },
        trained=saved.config.trials.wall_height,
    )
    replayed = replay(source, out, trials=REPLAY_TRIALS, seed=seed, wall_height=wall_height)
    report("rφ state space: intensity, regions, predicted field, trials")
    rphi, rphi_files = _state_space(out, saved, original, draws, task, wall_height)
    figures = (
        out / "generalisation.png",
        replayed.video,
        replayed.trajectory,
        replayed.activity,
        *rphi_files,
    )
    files = (*diagrams.values(), *pruned_diagrams.values(), pruned_file, *figures)

    results: dict[str, object] = {
        "source": str(source),
        "trials": trials,
        "wall_height": wall_height,
        "seed": seed,
        "original": {
            **baseline.to_dict(),
            **_network_summary(saved.network),
            "eyes": dataclasses.asdict(saved.eyes),
        },
        "pruned": {
            **pruned.score.to_dict(),
            **_network_summary(pruned.network),
            "tolerance": tolerance,
            "rounds": pruned.rounds,
            "removed_links": pruned.removed_links,
            "removed_units": pruned.removed_units,
            "file": pruned_file.name,
        },
        "lesions": lesions,
        "generalisation": heights,
        "holds_down_to": seen["holds_down_to"],
        "sampling": {k: v for k, v in seen.items() if k not in ("curve", "holds_down_to")},
        "rphi": rphi,
        "files": sorted(p.name for p in files),
        "seconds": round(time.perf_counter() - started, 1),
    }
    write_text(out / "analysis.json", json.dumps(results, indent=1) + "\n")
    write_report(out)
    return Analysis(results, out)


def _state_space(
    out: Path, saved: Saved, original: Variant, draws: TrialDraws, task: Task, wall_height: float
) -> tuple[dict[str, object], list[Path]]:
    """The rφ figures of the controller's own eyes, and what analysis.json says of them."""
    grid = rphi.Grid.default()
    eyes = saved.eyes
    maps = {
        f"{side} eye, wall height {h:g}": rphi.intensity_map(grid, eyes, h, k)
        for h in INTENSITY_HEIGHTS
        for k, side in enumerate(("left", "right"))
    }
    here = rphi.intensity_map(grid, eyes, wall_height, 0)
    parts = rphi.regions(grid, eyes, wall_height)
    at = f"wall height {wall_height:g}"
    r, phi = grid.r, grid.phi
    files = [
        plot_rphi_intensity(out / "rphi_intensity.png", r, phi, maps),
        plot_rphi_regions(
            out / "rphi_regions.png", r, phi, parts.labels, parts.pairs, title=f"input pairs, {at}"
        ),
    ]
    with rphi.Predictor(saved.network, eyes, wall_height, saved.config.network) as predictor:
        field = rphi.predicted_field(grid, predictor)
        trace = run_trace(original, draws, task, saved.config.network)
        agreement = rphi.agreement(trace.poses, predictor)
    paths = [rphi.eye_rphi(trace.poses[:, k], eyes.mount) for k in range(trace.poses.shape[1])]
    attractors = field.attractors
    files += [
        plot_rphi_field(
            out / "rphi_field.png",
            r,
            phi,
            field.moves,
            attractors,
            here,
            title=f"predicted moves of the left eye, {at}",
        ),
        plot_rphi_trajectories(
            out / "rphi_trajectories.png",
            r,
            phi,
            paths,
            here,
            attractors,
            title=f"{len(paths)} trials, {at}",
        ),
    ]
    summary = {
        "wall_height": wall_height,
        "intensity_heights": list(INTENSITY_HEIGHTS),
        "regions": len(parts.pairs),
        "attractors": [
            {"r": float(r), "phi": float(p), "share": float(share)}
            for (r, p), share in zip(field.attractors, field.shares, strict=True)
        ],
        "agreement": agreement,
        "agreement_definition": (
            "over the trials' steps where the left eye moved: the cosine between the empirical "
            "and the predicted move of the left eye in (r / 20, phi / 2 pi), 0 where the field "
            "predicts no move"
        ),
    }
    return summary, files


def generalise(
    sources: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    *,
    trials: int = ANALYSIS_TRIALS,
    seed: int = 0,
) -> dict[str, list[dict[str, float]]]:
    """Several controllers' fitness over wall heights on one figure (the paper's C1 against C2
    against a varying-height controller): ``out``/generalisation.png and generalisation.json
    (for each controller: ``heights``, its ``{wall_height, worst, mean}`` points, and
    ``holds_down_to``, the lowest height from which every height up to 40 keeps at least 80%
    of its mean E at 15, None where none does). Every controller meets the same trials."""
    out = Path(out)
    curves = {}
    for source in sources:
        saved = load_controller(source)
        task = fresh_task(saved.config, trials, WALL_HEIGHT)
        draws = task.draw(np.random.default_rng(seed), 1)
        label = _label(Path(source), curves)
        variant = Variant(label, saved.eyes, saved.network)
        curves[label] = generalisation(variant, draws, task, saved.config.network)
    plot_generalisation(out / "generalisation.png", curves)
    held = {label: _held(points) for label, points in curves.items()}
    write_text(out / "generalisation.json", json.dumps(held, indent=1) + "\n")
    return held


def _held(points: list[dict[str, float]]) -> dict[str, object]:
    """A controller's curve with the lowest height it holds down to."""
    lowest = holds_down_to(points)
    return {
        "holds_down_to": lowest,
        "holds_from_7_5": lowest is not None and lowest <= HOLD_FROM,
        "heights": points,
    }


def _label(source: Path, taken: dict[str, object]) -> str:
    """A short name for a controller: its folder's (or file's) name, made unique."""
    name = source.name if source.is_dir() or source.name != "best.json" else source.parent.name
    label, k = name, 2
    while label in taken:
        label, k = f"{name} ({k})", k + 1
    return label
