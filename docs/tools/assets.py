"""The figures and tables the documentation shows, made by the project's own commands
(``make docs-assets``; a few minutes on two cores):

- ``docs/analysis/``: ``sagabot analyse examples/evolved --out docs/analysis``, every figure of
  the analysis page;
- ``docs/assets/overview.png``: the README's picture, the evolved controller's trajectories in
  the style of the paper's Figure 1 beside its network (both from the analysis);
- ``docs/reproduce/``: the reproduction's counts, table and curves, written from the scores
  in ``docs/reproduce/results.json`` (what ``sagabot reproduce`` wrote into its run directory)
  by the code that writes them there.

- ``docs/reproduce/nearest-c2/``: ``sagabot analyse examples/nearest-c2`` at wall heights 15
  and 5 (the near-optimal best evolved at 15 alone that holds lowest), the figures set beside
  the paper's C2.

``--only NAME`` makes one of ``analysis``, ``overview``, ``results``, ``nearest``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
ANALYSIS = DOCS / "analysis"
OVERVIEW = DOCS / "assets" / "overview.png"
RESULTS = DOCS / "reproduce"
NEAREST = RESULTS / "nearest-c2"
#: The nearest to a C2: the controller, the heights it is analysed at, the figures kept of each.
NEAREST_SOURCE = "examples/nearest-c2"
NEAREST_HEIGHTS = (15.0, 5.0)
NEAREST_FIGURES = ("rphi_field.png", "rphi_trajectories.png")
NEAREST_ONCE = ("rphi_intensity.png", "generalisation.png", "network_pruned.png")


def analysis() -> None:
    from sagabot.cli import main

    # Relative paths, from the repository's root: the files name their source as a user's would.
    os.chdir(ROOT)
    code = main(["analyse", "examples/evolved", "--out", "docs/analysis"])
    if code:
        raise SystemExit(f"sagabot analyse failed ({code})")


def overview() -> None:
    """The trajectories (``trajectory.png``) and the network (``network.png``) side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sagabot.files.atomic import atomic_path

    panels = [ANALYSIS / "trajectory.png", ANALYSIS / "network.png"]
    for path in panels:
        if not path.is_file():
            raise SystemExit(f"{path} is missing: run with --only analysis first")
    images = [plt.imread(path) for path in panels]
    widths = [image.shape[1] / image.shape[0] for image in images]
    figure, axes = plt.subplots(
        1, 2, figsize=(4.2 * sum(widths), 4.2), gridspec_kw={"width_ratios": widths}
    )
    titles = ["four trials from starts near the wall", "the evolved network that drove them"]
    for ax, image, title in zip(axes, images, titles, strict=True):
        ax.imshow(image)
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    figure.tight_layout()
    OVERVIEW.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(OVERVIEW) as path:
        figure.savefig(path, format="png", dpi=110)
    plt.close(figure)
    print(f"overview:   {OVERVIEW.relative_to(ROOT)}")


def results() -> None:
    """results.json's counts, results.md and the figures from the scores in results.json
    (each best's E at every wall height), by the code that writes them in a run directory."""
    from sagabot.evolution.analysis.generalisation import holds_down_to
    from sagabot.evolution.results import (
        CURVES_FIGURE,
        GEOMETRY_FIGURE,
        markdown,
        plot_curves,
        plot_geometry,
        summarise,
    )
    from sagabot.files.atomic import write_text

    data = json.loads((RESULTS / "results.json").read_text())
    for runs in data["runs"].values():
        for run in runs:
            run["holds_down_to"] = holds_down_to(run["generalisation"])
    data["summary"] = summarise(data["runs"], data["summary"]["oracle_median"], data["ablations"])
    write_text(RESULTS / "results.json", json.dumps(data, indent=1) + "\n")
    text = markdown(data["summary"], data["runs"], data["trials"], data["ablations"])
    write_text(RESULTS / "results.md", text)
    plot_curves(RESULTS / CURVES_FIGURE, data["runs"], data["summary"])
    plot_geometry(RESULTS / GEOMETRY_FIGURE, data["runs"], data["summary"])  # where sampled
    print(f"results:    {(RESULTS / 'results.md').relative_to(ROOT)}")


def nearest() -> None:
    """The nearest to a C2 analysed at each of NEAREST_HEIGHTS, into a temporary folder; the
    figures the reproduction guide shows kept in NEAREST as NAME_hH.png (those that do not
    depend on the height once), with each analysis's analysis.json."""
    import shutil
    import tempfile

    from sagabot.cli import main as cli

    os.chdir(ROOT)
    NEAREST.mkdir(parents=True, exist_ok=True)
    for height in NEAREST_HEIGHTS:
        with tempfile.TemporaryDirectory() as folder:
            argv = ["analyse", NEAREST_SOURCE, "--out", folder, "--wall-height", f"{height:g}"]
            if cli(argv):
                raise SystemExit(f"sagabot {' '.join(argv)} failed")
            for name in NEAREST_FIGURES:
                stem, suffix = name.rsplit(".", 1)
                shutil.copyfile(Path(folder) / name, NEAREST / f"{stem}_h{height:g}.{suffix}")
            if height == NEAREST_HEIGHTS[0]:  # the curve and the maps cover every height; the
                # network as pruned at 15
                for name in NEAREST_ONCE:
                    shutil.copyfile(Path(folder) / name, NEAREST / name)
            shutil.copyfile(Path(folder) / "analysis.json", NEAREST / f"analysis_h{height:g}.json")
    print(f"nearest:    {NEAREST.relative_to(ROOT)}")


MAKERS = {"analysis": analysis, "overview": overview, "results": results, "nearest": nearest}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=list(MAKERS), help="make one asset only")
    args = parser.parse_args(argv)
    for name, make in MAKERS.items():
        if args.only in (None, name):
            make()
    return 0


if __name__ == "__main__":
    sys.exit(main())
