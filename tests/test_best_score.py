"""Scoring a run's best: the same in any number of processes, kept in the run, made again
when what it was made from changes."""

import json

import pytest

from sagabot.evolution.best_score import SCORE_FILE, score_best, score_bests
from sagabot.evolution.config import load_config
from sagabot.evolution.experiment import Experiment
from sagabot.evolution.reproduce import _run_config

TINY = {"saga.population": 4, "trials.trials": 2, "trials.steps": 8, "run.seed": 5}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    config = load_config(None, TINY)
    dirs = [root / f"p{k}" for k in range(3)]
    for k, d in enumerate(dirs):
        Experiment(d, _run_config(config, 15.0, k, 2), report=lambda _line: None).run()
    return dirs


def _without_kept(dirs):
    for d in dirs:
        (d / SCORE_FILE).unlink(missing_ok=True)


def test_bests_score_the_same_in_processes_as_here_in_the_order_given(runs):
    _without_kept(runs)
    here = score_bests(runs, 3, workers=1)
    _without_kept(runs)
    done = []
    apart = score_bests(runs, 3, workers=2, report=lambda n, d, _s: done.append((n, d)))
    assert json.dumps(apart) == json.dumps(here)
    assert [s["run"] for s in apart] == [str(d) for d in runs]
    assert sorted(n for n, _d in done) == [1, 2, 3] and {d for _n, d in done} == set(runs)
    assert all((d / SCORE_FILE).is_file() for d in runs)


def test_a_kept_score_is_used_while_what_it_was_made_from_holds(runs):
    run = runs[0]
    _without_kept([run])
    measured = score_best(run, 3)
    kept = json.loads((run / SCORE_FILE).read_text())
    kept["score"]["mean"] = -1.0  # marked, to tell a kept score from one measured again
    (run / SCORE_FILE).write_text(json.dumps(kept))
    assert score_best(run, 3)["mean"] == -1.0
    assert score_bests([run], 3)[0]["mean"] == -1.0
    # Other trials: measured again, and kept in its place.
    assert score_best(run, 2)["mean"] != -1.0
    assert json.loads((run / SCORE_FILE).read_text())["made_from"]["trials"] == 2
    # Another best (the run's best.json changed): measured again.
    (run / SCORE_FILE).write_text(json.dumps(kept))
    best = json.loads((run / "best.json").read_text())
    (run / "best.json").write_text(json.dumps(best, indent=3))
    assert score_best(run, 3)["mean"] == measured["mean"]


def test_an_unreadable_kept_score_is_measured_again(runs):
    run = runs[1]
    measured = score_best(run, 3)
    (run / SCORE_FILE).write_text('{"made_from": ')
    assert score_best(run, 3) == measured
    assert json.loads((run / SCORE_FILE).read_text())["score"]["mean"] == measured["mean"]


def test_scoring_refuses_a_worker_count_below_one(runs):
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        score_bests(runs, 3, workers=0)
