"""The documentation cannot rot: the site builds with ``mkdocs build --strict`` (broken links,
missing pages, unresolved API references fail it), every code block the README and the pages
mark as an example runs or parses, the generated tables are what their code writes, and no page
or comment tells the project's history by issue number."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
import tomllib
import typing
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
README_LIMIT = 12 * 1024
#: ``<!-- example: KIND -->`` on the line before a fenced block marks it as an example.
EXAMPLE = re.compile(r"^<!-- example: ([a-z-]+) -->\n```[a-z]*\n(.*?)^```", re.M | re.S)
KINDS = ("python", "experiment-config", "gantry-config")


def _pages() -> list[Path]:
    return [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]


def _examples() -> list[tuple[str, str, str]]:
    found = []
    for page in _pages():
        text = page.read_text()
        for match in EXAMPLE.finditer(text):
            line = text.count("\n", 0, match.start()) + 2
            where = f"{page.relative_to(ROOT)}:{line}"
            found.append(pytest.param(match.group(1), match.group(2), id=where))
    return found


EXAMPLES = _examples()


def test_the_site_builds_strictly(tmp_path):
    pytest.importorskip("mkdocs", reason="the docs extra is not installed (make test installs it)")
    pytest.importorskip("mkdocstrings", reason="the docs extra is not installed")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")]
    built = subprocess.run(
        command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300, check=False
    )
    problems = [line for line in built.stderr.splitlines() if "WARNING" in line or "ERROR" in line]
    assert built.returncode == 0, "\n".join(problems) or built.stderr[-3000:]
    site = tmp_path / "site"
    for page in ("index.html", "reference/cli/index.html", "reference/api/hal/index.html"):
        assert (site / page).is_file(), page
    # The generated reference pages hold what the code says.
    cli = (site / "reference/cli/index.html").read_text()
    assert "sagabot transfer" in cli and "--gantry-config" in cli
    config = (site / "reference/config/index.html").read_text()
    assert "lines_in_flight" in config and "must be in [1, 2]" in config
    api = (site / "reference/api/hal/index.html").read_text()
    assert "SimBackend" in api


def test_the_readme_is_short_and_shows_its_picture():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.encode()) <= README_LIMIT, len(readme.encode())
    pictures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", readme)
    assert pictures, "the README shows no picture"
    for picture in pictures:
        assert (ROOT / picture).is_file(), picture
    for link in re.findall(r"\]\((docs/[^)#]+)", readme):
        assert (ROOT / link).exists(), link


def test_there_are_examples_of_every_kind():
    assert {example.values[0] for example in EXAMPLES} == set(KINDS)


@pytest.mark.parametrize(("kind", "code"), EXAMPLES)
def test_a_marked_example_runs(kind, code, tmp_path):
    assert kind in KINDS, f"unknown example kind {kind!r}, expected one of {KINDS}"
    if kind == "python":
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        ran = subprocess.run(
            [sys.executable, "-c", code],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        assert ran.returncode == 0, ran.stderr[-3000:]
    elif kind == "experiment-config":
        from sagabot.evolution.config import config_from_dict

        config_from_dict(tomllib.loads(code), source="the example")
    else:
        from sagabot.hal.gantry.config import GantryConfig

        GantryConfig.from_dict(tomllib.loads(code), source="the example")


def test_the_reproduction_table_is_what_its_numbers_give():
    """docs/reproduce's counts and results.md are written from the scores in results.json by
    the code that writes them in a run directory (``make docs-assets``), not by hand."""
    from sagabot.evolution.analysis.generalisation import holds_down_to
    from sagabot.evolution.results import CURVES_FIGURE, markdown, summarise

    data = json.loads((DOCS / "reproduce" / "results.json").read_text())
    summary = summarise(data["runs"], data["summary"]["oracle_median"], data["ablations"])
    assert json.loads(json.dumps(summary)) == data["summary"]
    for runs in data["runs"].values():
        for run in runs:
            assert run["holds_down_to"] == holds_down_to(run["generalisation"]), run["run"]
    text = markdown(summary, data["runs"], data["trials"], data["ablations"])
    assert (DOCS / "reproduce" / "results.md").read_text() == text
    assert (DOCS / "reproduce" / CURVES_FIGURE).is_file()


def test_every_configuration_key_has_a_description():
    """The configuration reference is generated from the fields' docstrings: none is blank."""
    sys.path.insert(0, str(DOCS / "tools"))
    try:
        import reference
    finally:
        sys.path.remove(str(DOCS / "tools"))
    from sagabot.evolution.config import ExperimentConfig
    from sagabot.hal.gantry.config import GantryConfig

    blank = []
    for top in (ExperimentConfig, GantryConfig):
        hints = typing.get_type_hints(top)
        for field in dataclasses.fields(top):
            table = hints[field.name]
            if dataclasses.is_dataclass(table):
                docs = reference._field_docs(table)
                keys = [f.name for f in dataclasses.fields(table) if f.init]
                blank += [f"{field.name}.{key}" for key in keys if key not in docs]
            elif field.name not in reference._field_docs(top):
                blank.append(field.name)
    assert not blank, f"keys without a docstring: {', '.join(blank)}"


def test_no_page_or_comment_cites_a_project_issue_by_number():
    """History goes to CHANGELOG.md; an upstream issue is cited as owner/repo#N."""
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=False
    )
    if tracked.returncode != 0:
        pytest.skip("not a git checkout")
    pattern = re.compile(r"[Ii]ssue #?[0-9]+")
    found = []
    for name in tracked.stdout.splitlines():
        path = ROOT / name
        if name == "CHANGELOG.md" or not path.is_file() or path.suffix in (".png", ".webm", ".npz"):
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if pattern.search(line):
                found.append(f"{name}:{number}: {line.strip()[:80]}")
    assert not found, "\n".join(found)


def test_the_nearest_to_a_c2_reads_as_its_analyses_say():
    """The reproduction guide's account of the nearest to a C2 follows from the two analyses
    ``make docs-assets`` keeps beside its figures: the source and heights they ran on, the
    attractors and the agreement the text quotes."""
    nearest = DOCS / "reproduce" / "nearest-c2"
    at = {h: json.loads((nearest / f"analysis_h{h}.json").read_text()) for h in (15, 5)}
    for height, analysis in at.items():
        assert (analysis["source"], analysis["wall_height"]) == ("examples/nearest-c2", height)
    high, low = (at[h]["rphi"] for h in (15, 5))
    assert [(round(a["r"], 1), round(a["share"], 2)) for a in high["attractors"]] == [
        (2.1, 0.71),
        (2.1, 0.29),
    ]
    largest = max(low["attractors"], key=lambda a: a["share"])
    assert (round(largest["r"], 1), round(largest["share"], 2)) == (3.3, 0.09)
    assert len(low["attractors"]) == 89
    assert round(sum(a["share"] for a in low["attractors"] if a["r"] >= 4), 2) == 0.77
    assert round(sum(a["share"] for a in low["attractors"] if a["r"] < 2.5), 2) == 0.07
    agreement = [round(r["agreement"]["mean_cosine"], 2) for r in (high, low)]
    assert agreement == [0.97, 0.99]
    assert at[15]["holds_down_to"] == 6.0
    curve = {p["wall_height"]: round(p["mean"], 1) for p in at[15]["generalisation"]}
    assert [curve[h] for h in (15.0, 6.0, 5.5, 5.0)] == [78.0, 74.6, 32.0, 4.7]
    guide = (DOCS / "guides" / "reproduction.md").read_text()
    for said in (
        "where 71% and 29% of the field's",
        "end at 89 attractors, the largest taking 9% of them, at r ≈ 3.3; 77% of the paths end 4",
        "and 7% within 2.5 of it",
        "a mean E of 78.0 at 15, 74.6 at 6, 32.0 at 5.5 and 4.7 at 5",
    ):
        assert said in " ".join(guide.split()), said


def test_the_nearest_to_a_c2_is_the_one_its_candidates_give():
    """The narrow-eye bests the guide reads (candidates.json, as the reproduction scores them):
    the near-optimal ones that hold lowest hold down to 6, p5 has the highest E at 15 of them
    and is examples/nearest-c2; the eyes' widths and where their top rows leave the wall."""
    import math

    from sagabot.evolution.analysis.sampling import meets_down_to, row_angles
    from sagabot.evolution.results import held_down_to

    data = json.loads((DOCS / "reproduce" / "results.json").read_text())
    threshold = data["summary"]["near_optimal_threshold"]
    runs = json.loads((DOCS / "reproduce" / "nearest-c2" / "candidates.json").read_text())["runs"]
    near = {
        Path(r["run"]).name: (held_down_to(r["generalisation"], threshold), r["mean"])
        for r in runs
        if r["mean"] >= threshold
    }
    lowest = min(h for h, _ in near.values())
    at_lowest = {name: mean for name, (h, mean) in near.items() if h == lowest}
    assert (lowest, len(at_lowest)) == (6.0, 4)
    assert max(at_lowest, key=at_lowest.get) == "p5" and round(at_lowest["p5"], 1) == 75.0
    assert sorted({h for h, _ in near.values()}) == [6.0, 6.5]
    widths = sorted(math.degrees(r["eyes"]["accept"]) for r in runs)
    assert round(widths[0]) == 23 and round(widths[-2]) == 27 and round(widths[-1]) == 60
    tops = [meets_down_to(row_angles(math.radians(w))[-1]) for w in widths[:-1]]
    assert (round(min(tops), 1), round(max(tops), 1)) == (5.8, 6.2)
    assert sum(r["reached_level_at"] is not None for r in runs) == 6
    best = json.loads((ROOT / "examples" / "nearest-c2" / "best.json").read_text())
    p5 = next(r for r in runs if r["run"].endswith("/p5"))
    assert best["fitness"] == p5["evolved_fitness"] and best["generation"] == p5["generation"]
