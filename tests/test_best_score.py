"""Scoring a run's best: the same in any number of processes and in the order given, kept in
the run, made again when what it was made from changes, and one failure keeps the rest."""

import json
import shutil

import pytest

from sagabot.evolution import best_score
from sagabot.evolution.best_score import SCORE_FILE, score_best, score_bests
from sagabot.evolution.config import load_config
from sagabot.evolution.experiment import Experiment
from sagabot.evolution.reproduce import _run_config

TINY = {"saga.population": 4, "trials.trials": 2, "trials.steps": 8, "run.seed": 5}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """Three short runs; the first with trials five times as long, so that it is scored last."""
    root = tmp_path_factory.mktemp("runs")
    for k in range(3):
        steps = 40 if k == 0 else 8
        config = load_config(None, {**TINY, "trials.steps": steps})
        Experiment(root / f"p{k}", _run_config(config, 15.0, k, 2), report=lambda _l: None).run()
    return root


@pytest.fixture
def runs(made, tmp_path):
    """A copy of the runs of this test's own, nothing scored yet."""
    shutil.copytree(made, tmp_path / "runs")
    return [tmp_path / "runs" / f"p{k}" for k in range(3)]


def _mark(run):
    """Mark the score kept in ``run`` (a mean no trial gives), to tell it from one measured
    again."""
    kept = json.loads((run / SCORE_FILE).read_text())
    kept["score"]["mean"] = -1.0
    (run / SCORE_FILE).write_text(json.dumps(kept))


def test_bests_score_the_same_in_processes_as_here_in_the_order_given(runs, tmp_path):
    again = tmp_path / "again"
    shutil.copytree(runs[0].parent, again)
    here = score_bests(runs, 3, workers=1)
    done = []
    others = [again / r.name for r in runs]
    apart = score_bests(others, 3, workers=2, report=lambda n, d, _s: done.append((n, d)))
    assert [s["run"] for s in apart] == [str(d) for d in others]
    strip = [{k: v for k, v in s.items() if k != "run"} for s in here]
    assert [{k: v for k, v in s.items() if k != "run"} for s in apart] == strip
    assert [n for n, _d in done] == [1, 2, 3] and {d for _n, d in done} == set(others)
    assert done[-1][1] == others[0]  # the longest, done last: returned first all the same
    assert all((d / SCORE_FILE).is_file() for d in others)


def test_a_kept_score_is_used_while_what_it_was_made_from_holds(runs):
    run = runs[1]
    measured = score_best(run, 3)
    _mark(run)
    assert score_best(run, 3)["mean"] == -1.0
    assert score_bests([run], 3)[0]["mean"] == -1.0
    # The run's length is not what a score is made from: a run that went on keeps its score.
    config = run / "config.toml"
    config.write_text(config.read_text().replace("generations = 2", "generations = 3"))
    assert score_best(run, 3) == {**measured, "mean": -1.0, "generations": 3}


@pytest.mark.parametrize("change", ["trials", "best", "configuration", "code"])
def test_a_kept_score_is_made_again_when_what_it_was_made_from_changes(runs, change, monkeypatch):
    run = runs[1]
    measured = score_best(run, 3)
    _mark(run)
    trials = 3
    if change == "trials":
        trials = 2
    elif change == "best":
        best = json.loads((run / "best.json").read_text())
        (run / "best.json").write_text(json.dumps(best, indent=3))
    elif change == "configuration":
        config = run / "config.toml"
        config.write_text(config.read_text().replace("noise = 0.05", "noise = 0.06"))
    else:
        code = {**best_score.code_fingerprint(), "mujoco": "0.0.0"}
        monkeypatch.setattr(best_score, "code_fingerprint", lambda: code)
    again = score_best(run, trials)
    assert again["mean"] != -1.0
    if change in ("best", "code"):  # the same controller on the same trials
        assert again == measured
    kept = json.loads((run / SCORE_FILE).read_text())
    assert kept["score"]["mean"] == again["mean"] and kept["made_from"]["trials"] == trials


def test_an_unreadable_kept_score_is_measured_again(runs):
    run = runs[2]
    measured = score_best(run, 3)
    (run / SCORE_FILE).write_text('{"made_from": ')
    assert score_best(run, 3) == measured
    assert json.loads((run / SCORE_FILE).read_text())["score"]["mean"] == measured["mean"]


def test_a_best_that_changes_while_it_is_scored_is_not_kept(runs, monkeypatch):
    run = runs[2]
    measure = best_score.measure

    def measure_while_the_run_goes_on(directory, trials, **options):
        score = measure(directory, trials, **options)
        best = json.loads((directory / "best.json").read_text())
        (directory / "best.json").write_text(json.dumps({**best, "generation": 99}))
        return score

    monkeypatch.setattr(best_score, "measure", measure_while_the_run_goes_on)
    with pytest.raises(ValueError, match="changed while its best was scored"):
        score_best(run, 3)
    assert not (run / SCORE_FILE).exists()


@pytest.mark.parametrize("workers", [1, 2])
def test_a_best_that_cannot_be_scored_is_named_and_the_others_kept(runs, workers):
    (runs[1] / "best.json").write_text('{"genotype": 7}')
    with pytest.raises(ValueError, match=r"1 of 3 bests could not be scored") as raised:
        score_bests(runs, 3, workers=workers)
    assert str(runs[1]) in str(raised.value)
    assert (runs[0] / SCORE_FILE).is_file() and (runs[2] / SCORE_FILE).is_file()
    assert not (runs[1] / SCORE_FILE).exists()


def test_scoring_refuses_a_worker_count_below_one_or_a_run_twice(runs):
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        score_bests(runs, 3, workers=0)
    with pytest.raises(ValueError, match="more than once"):
        score_bests([runs[0], runs[0]], 3)


def test_the_code_a_score_is_made_by_is_its_sources_not_their_presentation(tmp_path, monkeypatch):
    import sagabot.evolution

    fingerprint = best_score.code_fingerprint.__wrapped__
    source = tmp_path / "evolution"
    shutil.copytree(sagabot.evolution.__path__[0], source)
    monkeypatch.setattr(sagabot.evolution, "__path__", [str(source)])
    before = fingerprint()
    (source / "results" / "text.py").write_text("# the table set out otherwise\n")
    (source / "reproduce.py").write_text("# the reproduction run otherwise\n")
    assert fingerprint() == before
    generalisation = source / "analysis" / "generalisation.py"
    generalisation.write_text(generalisation.read_text() + "\n# another height\n")
    assert fingerprint() != before
