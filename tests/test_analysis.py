"""The analysis of an evolved controller (``sagabot analyse``), each part on networks built by
hand where the answer is known."""

import json
import re

import numpy as np
import pytest

from sagabot.cli import main
from sagabot.evolution.analysis.diagram import write_network_diagram
from sagabot.evolution.analysis.generalisation import HEIGHTS, generalisation, holds_down_to
from sagabot.evolution.analysis.lesions import LESIONS, lesion_table, lesion_variants
from sagabot.evolution.analysis.pruning import prune
from sagabot.evolution.analysis.variants import Variant, run_variants, tile
from sagabot.evolution.controller.genotype import Eyes
from sagabot.evolution.controller.network import EXCITATORY as EX
from sagabot.evolution.controller.network import INHIBITORY as IN
from sagabot.evolution.controller.network import Network
from sagabot.evolution.source import load_controller
from sagabot.evolution.task import Task, TrialDraws, TrialParams
from tests.test_transfer import EVOLVED

FB, PL, PR, L_UP, L_DOWN, R_UP, R_DOWN, N, H = 0, 6, 7, 8, 9, 10, 11, 12, 13
#: Steers by touch: it drives forward on the right eye's light until the front bumper touches,
#: then reverses for good. N ("not touched yet", driven by both eyes) vetoes the latch H; a touch
#: vetoes both eyes, so N falls silent and H latches (FB -> H, H -> H), keeps the eyes vetoed,
#: drives both wheels back and vetoes them forward.
TOUCH_LINKS = [
    (PR, L_UP, EX), (PR, R_UP, EX), (PL, N, EX), (PR, N, EX), (FB, PL, IN), (FB, PR, IN),
    (N, H, IN), (FB, H, EX), (H, H, EX), (H, PL, IN), (H, PR, IN), (H, L_DOWN, EX),
    (H, R_DOWN, EX), (H, L_UP, IN), (H, R_UP, IN),
]  # fmt: skip
#: Eyes that look to the sides with the widest field: they see floor and ceiling beside the
#: wall anywhere in the arena, so N is on until the touch.
SIDEWAYS = Eyes(mount=np.pi / 2, accept=np.pi / 2)
TRIALS = 8


def touch_steerer(extra_links=(), extra_hidden=0):
    return Variant("touch", SIDEWAYS, Network(2 + extra_hidden, TOUCH_LINKS + list(extra_links)))


@pytest.fixture(scope="module")
def facing_the_wall():
    """Starts 15 from the centre facing it: the robot drives across the centre, meets the far
    wall head on, and reversing takes it back across the centre."""
    rng = np.random.default_rng(0)
    angle = rng.uniform(-np.pi, np.pi, TRIALS)
    poses = np.column_stack([15 * np.cos(angle), 15 * np.sin(angle), angle + np.pi])[None]
    seeds = rng.integers(0, 2**62, (1, TRIALS))
    return TrialDraws(poses, np.full((1, TRIALS), 15.0), seeds), Task(TrialParams(trials=TRIALS))


def test_a_network_that_steers_by_touch_is_hurt_by_the_tactile_lesion(facing_the_wall):
    draws, task = facing_the_wall
    original = touch_steerer()
    variants = [original, *lesion_variants(original)]
    scores = run_variants(variants, tile(draws, len(variants)), task)
    table = lesion_table(scores[0], dict(zip(LESIONS, scores[1:], strict=True)))
    assert scores[0].worst > 15  # it crosses the centre twice on every trial
    for lesion in ("tactile", "FB"):
        _, high = table[lesion]["change_ci95"]  # mostly once only, without the touch
        assert table[lesion]["mean"] < 0.8 * scores[0].mean and high < -2, table[lesion]
    # Inputs it has no link from change nothing at all: the same trials, the same noise.
    for unused in ("BB", "FRW", "BRW", "BLW", "FLW"):
        assert table[unused]["change"] == 0 and table[unused]["change_ci95"] == [0.0, 0.0]
    assert table["right_eye"]["mean"] < 0.5  # no light: it never leaves the wall


def test_pruning_removes_a_dead_unit_and_keeps_the_pathway_that_matters(facing_the_wall):
    """Unit 14 listens to the right eye (twice over) and to itself but drives nothing: it must
    go, each of its links counted."""
    draws, task = facing_the_wall
    dead = [(PR, 14, EX), (PR, 14, EX), (14, 14, EX)]
    pruned = prune(touch_steerer(dead, extra_hidden=1), draws, task)
    assert pruned.removed_units == [14]
    assert pruned.removed_links.count([PR, 14, EX]) == 2 and [14, 14, EX] in pruned.removed_links
    kept_count = len(pruned.network.links)
    assert kept_count + len(pruned.removed_links) == len(TOUCH_LINKS) + len(dead)
    kept = {tuple(link) for link in pruned.network.links.tolist()}
    assert (FB, H, EX) in kept and (H, H, EX) in kept  # the touch and the latch
    assert pruned.network.n_hidden == 2
    original = run_variants([touch_steerer()], draws, task)[0]
    assert pruned.score.worst >= original.worst * (1 - pruned.tolerance)


def test_a_still_network_scores_the_same_at_every_wall_height(facing_the_wall):
    """No links, no motion: the trials at each height meet the same starts and noise."""
    draws, task = facing_the_wall
    points = generalisation(Variant("still", SIDEWAYS, Network(0, [])), draws, task)
    assert [p["wall_height"] for p in points] == list(HEIGHTS)
    assert HEIGHTS[0] == 5 and HEIGHTS[-1] == 40 and len(HEIGHTS) == 20
    assert {5.5, 6.0, 7.5, 8.0, 10.0, 12.5} <= set(HEIGHTS)
    assert len({(p["worst"], p["mean"]) for p in points}) == 1


def test_the_diagram_draws_every_unit_and_both_kinds_of_link(tmp_path):
    files = write_network_diagram(tmp_path / "net.png", touch_steerer().network, title="t")
    assert files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = files["svg"].read_text()
    assert len(re.findall(r'class="node"', svg)) == 14  # 12 fixed units and 2 hidden
    dot = files["dot"].read_text()
    assert "u13 -> u13" in dot  # the self-link
    assert dot.count("style=dashed") == sum(kind == IN for *_, kind in TOUCH_LINKS)
    assert "FB" in svg and "R&#45;" in svg  # the labels, "-" escaped


def test_sagabot_analyse_writes_everything_and_the_pruned_network_replays(tmp_path, capsys):
    out = tmp_path / "analysis"
    assert main(["analyse", str(EVOLVED), "--out", str(out), "--trials", "3"]) == 0
    printed = capsys.readouterr().out
    assert "  tactile " in printed and "pruned:" in printed and "rφ:" in printed
    results = json.loads((out / "analysis.json").read_text())
    assert set(results["lesions"]) == set(LESIONS)
    assert len(results["generalisation"]) == len(HEIGHTS)
    assert {"worst", "mean", "links"} <= set(results["original"])
    assert results["pruned"]["links"] <= results["original"]["links"]
    for name in results["files"]:
        assert (out / name).is_file(), name
    rphi = [f"rphi_{name}.png" for name in ("intensity", "regions", "field", "trajectories")]
    figures = ["network.png", "network_pruned.svg", "generalisation.png", "activity.png", *rphi]
    assert set(figures) <= set(results["files"])
    state = results["rphi"]
    assert state["regions"] > 10 and state["attractors"]
    assert -1 <= state["agreement"]["mean_cosine"] <= 1 and state["agreement"]["steps"] > 0
    saved = load_controller(out / "pruned.json")
    assert len(saved.network.links) == results["pruned"]["links"]
    assert main(["replay", str(out / "pruned.json"), "--trials", "1", "--out", str(tmp_path)]) == 0


def test_sagabot_generalise_draws_several_controllers_on_one_figure(tmp_path, capsys):
    out = tmp_path / "heights"
    argv = ["generalise", str(EVOLVED), str(EVOLVED / "best.json"), "--out", str(out)]
    assert main([*argv, "--trials", "2"]) == 0
    curves = json.loads((out / "generalisation.json").read_text())
    assert list(curves) == ["evolved", "evolved (2)"]
    assert curves["evolved"] == curves["evolved (2)"]  # the same controller, the same trials
    held = curves["evolved"]
    assert held["holds_down_to"] == holds_down_to(held["heights"])
    assert [p["wall_height"] for p in held["heights"]] == list(HEIGHTS)
    assert (out / "generalisation.png").is_file()
    assert "worst by wall height" in capsys.readouterr().out
