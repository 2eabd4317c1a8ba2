"""`sagabot replay`: an evolved controller on fresh trials, as evaluation would score it."""

import json

import cv2
import numpy as np
import pytest

from sagabot.cli import main
from sagabot.evolution.config import ExperimentConfig, to_toml
from sagabot.evolution.controller.genotype import random_genotype
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.replay import replay
from sagabot.evolution.source import load_genotype
from sagabot.evolution.task import FitnessParams, Task, TrialParams


@pytest.fixture
def genotype_file(tmp_path):
    genotype = random_genotype(np.random.default_rng(5))
    path = tmp_path / "genotype.json"
    path.write_text(json.dumps(genotype.to_dict()))
    return genotype, path


def test_replay_scores_as_evaluation_does_and_writes_its_figures(genotype_file, tmp_path):
    genotype, path = genotype_file
    conditions = TrialParams(trials=2, steps=20)
    made = replay(path, tmp_path / "out", trials=2, seed=3, conditions=conditions)
    task = Task(conditions)
    draws = task.draw(np.random.default_rng(3), 1)
    np.testing.assert_array_equal(made.scores, evaluate([genotype], draws, task=task)[0])
    for figure in (made.trajectory, made.activity):
        assert cv2.imread(str(figure)) is not None
    capture = cv2.VideoCapture(str(made.video))
    assert capture.read()[0]
    capture.release()


def test_replay_and_evaluation_score_with_the_runs_fitness(genotype_file, tmp_path):
    """A run with ``[fitness] s = 4``: replay (which reads the run's config.toml beside the
    genotype) and evaluation under that fitness give the same scores, and not the paper's."""
    genotype, path = genotype_file
    fitness = FitnessParams(s=4.0)
    (path.parent / "config.toml").write_text(to_toml(ExperimentConfig(fitness=fitness)))
    conditions = TrialParams(trials=2, steps=20)
    made = replay(path, tmp_path / "out", trials=2, seed=3, conditions=conditions)
    draws = Task(conditions).draw(np.random.default_rng(3), 1)
    evaluated = evaluate([genotype], draws, task=Task(conditions, fitness))[0]
    np.testing.assert_array_equal(made.scores, evaluated)
    assert not np.allclose(evaluated, evaluate([genotype], draws, task=Task(conditions))[0])


def test_replay_reads_a_run_directory(tmp_path, capsys):
    run = tmp_path / "run"
    small = ["--set", "saga.population=4", "--set", "trials.trials=2", "--set", "trials.steps=5"]
    assert main(["evolve", "--out", str(run), "--generations", "1", *small]) == 0
    genotype, _ = load_genotype(run)
    assert genotype == load_genotype(run / "best.json")[0]
    assert main(["replay", str(run), "--trials", "1"]) == 0
    assert "fitness (worst trial)" in capsys.readouterr().out
    assert (run / "replay" / "activity.png").is_file()


def test_replay_refuses_what_holds_no_genotype(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"hello": 1}')
    with pytest.raises(ValueError, match="holds no genotype"):
        load_genotype(bad)
    with pytest.raises(ValueError, match="neither a run directory"):
        load_genotype(tmp_path / "missing")
