"""``report.html``: one static, self-contained page for a run, an analysis or a reproduction
directory: the configuration, the fitness curves, the best controller's network, its video, the
analyses and the reproduction table, whichever the directory holds.

Self-contained: every image and the video are embedded as data URIs and there is no script, so the
page opens anywhere, from any folder, offline.
"""

from __future__ import annotations

import base64
import html
import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path

from sagabot.evolution.analysis.diagram import network_graph
from sagabot.evolution.controller.network import Network
from sagabot.files.atomic import write_text

REPORT = "report.html"
#: The page's look: plain, readable, the figures at most the page's width.
STYLE = """
body { font-family: Helvetica, Arial, sans-serif; max-width: 1100px; margin: 2em auto;
       padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ccc; }
img, video, svg { max-width: 100%; height: auto; }
figure { margin: 1em 0; } figcaption { color: #555; font-size: 0.9em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
"""
#: A run directory's figures.
RUN_FIGURES = (
    ("fitness.png", "Best (solid) and mean (dashed) fitness per generation"),
    ("lengths.png", "Network chromosome length per generation"),
)
#: The analysis figures, in the order of the paper's, with what each shows.
ANALYSIS_FIGURES = (
    ("network.png", "The network (the paper's Figures 2 and 7)"),
    ("network_pruned.png", "The network after pruning by lesion (Figures 3, 5 and 8)"),
    ("trajectory.png", "Trajectories of fresh trials (Figures 1 and 6)"),
    ("activity.png", "Activity of every unit in trial 0 (Figure 4)"),
    ("generalisation.png", "Fitness over wall heights 5 to 40"),
    ("rphi_intensity.png", "Each eye's intensity over its (r, φ) (Figures 9 and 10)"),
    ("rphi_regions.png", "Regions of distinct left/right input pairs (Figure 11)"),
    ("rphi_field.png", "The predicted field and its attractors (Figure 12)"),
    ("rphi_trajectories.png", "Trials in the left eye's (r, φ) (Figure 13)"),
)
_MIME = {".png": "image/png", ".webm": "video/webm", ".mp4": "video/mp4"}


def _data_uri(path: Path) -> str:
    return f"data:{_MIME[path.suffix]};base64,{base64.b64encode(path.read_bytes()).decode()}"


def _figure(path: Path, caption: str) -> str:
    return (
        f'<figure><img src="{_data_uri(path)}" alt="{html.escape(caption)}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _table(header: Iterable[object], rows: Iterable[Iterable[object]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _video(directory: Path) -> str:
    for candidate in ("replay.webm", "replay/replay.webm", "replay.mp4", "replay/replay.mp4"):
        path = directory / candidate
        if path.is_file():
            video = f'<video controls muted src="{_data_uri(path)}"></video>'
            return f"<h2>The best controller on video</h2>{video}"
    return ""


def _run_sections(directory: Path) -> list[str]:
    sections = []
    config = directory / "config.toml"
    if config.is_file():
        sections.append(f"<h2>Configuration</h2><pre>{html.escape(config.read_text())}</pre>")
    curves = [
        (directory / name, caption) for name, caption in RUN_FIGURES if (directory / name).is_file()
    ]
    if curves:
        sections.append("<h2>Evolution</h2>" + "".join(_figure(p, c) for p, c in curves))
    best = directory / "best.json"
    if best.is_file() and not (directory / "network.png").is_file():
        data = json.loads(best.read_text())
        svg = network_graph(Network.from_dict(data["network"])).pipe(format="svg").decode()
        svg = svg[svg.index("<svg") :]
        found = f"population {data['population']}, generation {data['generation']}"
        sections.append(
            f"<h2>The best controller</h2><p>Fitness {data['fitness']:.2f} ({found}); eyes "
            f"mounted at {data['eyes']['mount']:.2f} rad, accepting {data['eyes']['accept']:.2f} "
            f"rad.</p><figure>{svg}<figcaption>Its network</figcaption></figure>"
        )
    return sections


def _analysis_sections(directory: Path) -> list[str]:
    path = directory / "analysis.json"
    if not path.is_file():
        return []
    a = json.loads(path.read_text())
    o, p = a["original"], a["pruned"]
    rows = [
        ["original", f"{o['worst']:.2f}", f"{o['mean']:.2f}", o["links"], o["hidden_units"]],
        ["pruned", f"{p['worst']:.2f}", f"{p['mean']:.2f}", p["links"], p["hidden_units"]],
    ]
    lesions = []
    for name, v in a["lesions"].items():
        low, high = v["change_ci95"]
        interval = "too few trials" if low is None else f"[{low:+.2f}, {high:+.2f}]"
        change = f"{v['change']:+.2f}"
        lesions.append([name, f"{v['worst']:.2f}", f"{v['mean']:.2f}", change, interval])
    state = a["rphi"]
    attractors = ", ".join(
        f"r {x['r']:.1f}, φ {x['phi']:.2f} ({x['share']:.0%})" for x in state["attractors"]
    )
    figures = "".join(
        _figure(directory / name, caption)
        for name, caption in ANALYSIS_FIGURES
        if (directory / name).is_file()
    )
    return [
        f"<h2>Analysis</h2><p>{a['trials']} fresh trials at wall height {a['wall_height']:g}, "
        "the same for every variant.</p>"
        + _table(["network", "worst", "mean", "links", "hidden units"], rows)
        + "<h3>Lesions</h3>"
        + _table(["silenced", "worst", "mean", "change of mean E", "95% interval"], lesions)
        + f"<h3>rφ state space</h3><p>{state['regions']} regions; attractors at {attractors}; "
        f"agreement of predicted and empirical moves: {_agreement(state['agreement'])}.</p>"
        + figures
    ]


def _agreement(agreement: dict[str, object]) -> str:
    cosine = agreement["mean_cosine"]
    return "no step moved" if cosine is None else f"mean cosine {cosine:.2f}"


def _reproduction_sections(directory: Path) -> list[str]:
    path = directory / "results.json"
    if not path.is_file():
        return []
    results = json.loads(path.read_text())
    rows = []
    for name, runs in results["runs"].items():
        for r in runs:
            scores = (r["evolved_fitness"], r["mean"], r["worst"], r["best_trial"])
            rows.append(
                [
                    f"{name}/{Path(r['run']).name}",
                    *(f"{s:.1f}" for s in scores),
                    f"{r['tactile_change']:+.2f}",
                ]
            )
    summary = results["summary"]
    counts = []
    # The experiments' counts, beside the oracle's figures, the ablations and the C2 search.
    experiments = {k: v for k, v in summary.items() if isinstance(v, dict) and "populations" in v}
    for name, s in {**experiments, **summary.get("ablations", {})}.items():
        n = s["populations"]
        near, holds = f"{s['near_optimal']} of {n}", f"{s['holds_from_5']} of {n}"
        counts.append([name, near, f"{s['best_trial']['max']:.1f}", holds])
    return [
        "<h2>Reproduction</h2>"
        + _table(["experiment", "near-optimal", "best trial", "hold from 5 to 40"], counts)
        + _table(["run", "evolved fitness", "mean E", "worst", "best trial", "tactile"], rows)
    ]


def _read(section: Callable[[Path], list[str]], directory: Path, files: str) -> list[str]:
    """A section from files of a directory, or ValueError naming them when they are not what
    sagabot writes (hand-edited, truncated, from another version)."""
    try:
        return section(directory)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, IndexError) as error:
        what = f"missing key {error}" if isinstance(error, KeyError) else str(error)
        raise ValueError(
            f"{directory / files}: not as sagabot writes it ({what}); rewrite it with the command "
            "that made it"
        ) from error


def write_report(directory: str | os.PathLike[str]) -> Path:
    """Write ``directory``/report.html from what the directory holds; ValueError if nothing,
    or if a file it reads is malformed."""
    directory = Path(directory)
    sections = [
        *_read(_run_sections, directory, "best.json"),
        _video(directory),
        *_read(_analysis_sections, directory, "analysis.json"),
        *_read(_reproduction_sections, directory, "results.json"),
    ]
    sections = [s for s in sections if s]
    if not sections:
        raise ValueError(
            f"{directory} holds no run, analysis or reproduction (config.toml, best.json, "
            "analysis.json or results.json) to report"
        )
    title = f"sagabot: {directory.resolve().name}"
    page = (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}'
        f"</title><style>{STYLE}</style></head><body><h1>{html.escape(title)}</h1>"
        + "\n".join(sections)
        + "</body></html>\n"
    )
    return write_text(directory / REPORT, page)
