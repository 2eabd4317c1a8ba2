"""`sagabot evolve`: configuration checks, the run directory, checkpoints and --resume."""

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sagabot.cli import main
from sagabot.evolution.config import (
    ConfigError,
    ExperimentConfig,
    config_from_dict,
    load_config,
    parse_overrides,
    to_toml,
)
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.experiment import Experiment, RunError, start_states
from sagabot.evolution.task import Task
from tests.children import child

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["--set", "saga.population=6", "--set", "trials.trials=2", "--set", "trials.steps=15"]


def small_config(**overrides):
    base = {"saga.population": 6, "trials.trials": 2, "trials.steps": 15, "run.generations": 4}
    return load_config(None, base | overrides)


def test_the_shipped_configs_are_the_defaults_and_the_varying_variant():
    assert load_config(ROOT / "configs/fixed_height.toml") == ExperimentConfig()
    varying = load_config(ROOT / "configs/varying_height.toml")
    assert varying.trials.wall_height is None and varying.trials.wall_range == (5.0, 40.0)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"saga.populaton": 3}, "saga.populaton: unknown key, expected one of population, elite"),
        ({"sagas.population": 3}, "sagas: unknown table, expected one of run, trials, saga"),
        ({"saga.population": "x"}, "saga.population: expected an integer, got 'x'"),
        ({"trials.wall_height": "tall"}, 'trials.wall_height: expected a finite number or "vary'),
        ({"fitness.normalised": 1}, "fitness.normalised: expected true or false, got 1"),
        ({"fitness.s": -1}, "fitness: s must be a positive number, got -1.0"),
        ({"trials.wall_range": [5]}, r"trials.wall_range: expected an array of 2 finite numbers"),
        ({"saga.elite": 60}, r"saga: elite must be in \[0, population\)"),
        ({"trials.wall_height": 80.0}, r"trials: wall heights must lie in \[5, 40\]"),
        ({"genotype.initial_bits": 104}, r"genotype.initial_bits: must be >= 112"),
        ({"genotype.initial_bits": 150}, "genotype.initial_bits: must lie within saga.min_bits"),
        ({"genotype.initial_junk": 1.0}, r"genotype.initial_junk: must be a share in \[0, 1\)"),
        ({"network.veto_threshold": -0.5}, "network: NetworkParams.veto_threshold must be a"),
        ({"saga.token_bits": 0}, "saga: token_bits must be an integer >= 1"),
        ({"run.populations": 0}, "run.populations: must be >= 1, got 0"),
        ({"run": 3}, r"--set: expected table\.key, got 'run'"),
    ],
)
def test_bad_keys_and_values_are_named(overrides, message):
    with pytest.raises(ConfigError, match=rf"^(--set: )?{message}"):
        load_config(None, overrides)


def test_an_error_names_the_file_or_the_override_it_is_in(tmp_path):
    path = tmp_path / "experiment.toml"
    path.write_text("[saga]\npopulation = 1.5\n")
    with pytest.raises(ConfigError, match=rf"^{path}: saga\.population: expected an integer"):
        load_config(path)
    path.write_text("[saga]\npopulation = 10\n")
    with pytest.raises(ConfigError, match=r"^--set: saga\.population: expected an integer"):
        load_config(path, {"saga.population": 1.5})
    with pytest.raises(ConfigError, match=r"^--set: saga: elite must be in"):
        load_config(path, {"saga.elite": 10})
    with pytest.raises(ConfigError, match=r"^config: run\.seed: must be >= 0, got -1"):
        config_from_dict({"run": {"seed": -1}})


def test_set_values_are_read_as_toml_or_as_bare_words():
    assert parse_overrides(["run.seed=3", "trials.wall_height = varying", "x.y=[1, 2]"]) == {
        "run.seed": 3,
        "trials.wall_height": "varying",
        "x.y": [1, 2],
    }
    with pytest.raises(ConfigError, match=r"^--set: expected table\.key=value, got 'run\.seed'"):
        parse_overrides(["run.seed"])


def test_resolved_config_round_trips_through_toml(tmp_path):
    config = load_config(None, {"trials.wall_height": "varying", "run.seed": 7})
    path = tmp_path / "c.toml"
    path.write_text(to_toml(config))
    assert load_config(path) == config


def test_run_directory_holds_what_a_person_needs(tmp_path):
    experiment = Experiment(tmp_path / "run", small_config(), report=lambda line: None)
    experiment.run()
    run = tmp_path / "run"
    for name in ("config.toml", "generations.csv", "best.json", "fitness.png", "lengths.png"):
        assert (run / name).is_file(), name
    rows = (run / "generations.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 and rows[0].startswith("population,generation,best,mean,worst")
    generation = json.loads((run / "populations/p0/g003.json").read_text())
    assert len(generation["individuals"]) == 6
    assert set(generation["individuals"][0]) >= {"fitness", "scores", "eyes", "network"}
    best = json.loads((run / "best.json").read_text())
    assert {"genotype", "eyes", "network", "fitness", "scores"} <= set(best)


def test_a_runs_fitness_scores_its_evaluation(tmp_path):
    """``[fitness] s = 4`` reaches the trials through the executor: the recorded scores are
    those of an evaluation of generation 0 under that fitness, not the paper's."""
    config = small_config(**{"fitness.s": 4.0, "run.generations": 1})
    Experiment(tmp_path / "run", config, report=lambda line: None).run()
    state = start_states(config)[0]
    draws = Task(config.trials).draw(state.rng, len(state.genotypes))
    task = Task(config.trials, config.fitness)
    expected = evaluate(state.genotypes, draws, task=task, params=config.network)
    paper = evaluate(state.genotypes, draws, task=Task(config.trials), params=config.network)
    assert not np.allclose(expected, paper)
    recorded = json.loads((tmp_path / "run/populations/p0/g000.json").read_text())
    np.testing.assert_allclose([i["scores"] for i in recorded["individuals"]], expected)


def test_an_existing_run_is_never_overwritten(tmp_path):
    Experiment(tmp_path, small_config(), report=lambda line: None)
    before = (tmp_path / "checkpoint.json").read_bytes()
    with pytest.raises(RunError, match="already holds a run"):
        Experiment(tmp_path, small_config(**{"run.seed": 2}))
    assert (tmp_path / "checkpoint.json").read_bytes() == before


def test_a_corrupt_or_mismatched_checkpoint_is_refused_and_left_alone(tmp_path):
    Experiment(tmp_path, small_config(), report=lambda line: None).run(1)
    checkpoint = tmp_path / "checkpoint.json"
    good = checkpoint.read_text()
    checkpoint.write_text(good[: len(good) // 2])
    with pytest.raises(RunError, match="corrupt"):
        Experiment(tmp_path)
    assert checkpoint.read_text() == good[: len(good) // 2]
    data = json.loads(good)
    data["config"]["run"]["seed"] = 99  # edited without its hash
    checkpoint.write_text(json.dumps(data))
    with pytest.raises(RunError, match="does not match its hash"):
        Experiment(tmp_path)
    checkpoint.write_text(good)
    (tmp_path / "config.toml").write_text("[run]\nseed = 5\n")
    with pytest.raises(RunError, match=r"config\.toml differs"):
        Experiment(tmp_path)


def test_a_run_whose_config_toml_has_the_older_layout_resumes(tmp_path):
    """Before tomli-w wrote it, config.toml had its arrays on one line (examples/evolved has one):
    the same configuration in another layout is not an edit."""
    experiment = Experiment(tmp_path, small_config(), report=lambda line: None)
    experiment.run(1)
    path = tmp_path / "config.toml"
    multi_line = "wall_range = [\n    5.0,\n    40.0,\n]"
    assert multi_line in path.read_text()
    path.write_text(path.read_text().replace(multi_line, "wall_range = [5.0, 40.0]"))
    assert Experiment(tmp_path).generation == 1


def test_a_run_from_before_a_key_was_added_resumes_with_its_default(tmp_path):
    """A checkpoint and config.toml written before ``genotype.initial_junk`` existed: the run
    reads back with the default, which is what it ran with, and resumes."""
    Experiment(tmp_path, small_config(), report=lambda line: None).run(1)
    checkpoint = tmp_path / "checkpoint.json"
    data = json.loads(checkpoint.read_text())
    del data["config"]["genotype"]["initial_junk"]
    text = json.dumps(data["config"], sort_keys=True)
    data["config_hash"] = hashlib.sha256(text.encode()).hexdigest()[:16]
    checkpoint.write_text(json.dumps(data))
    toml = tmp_path / "config.toml"
    toml.write_text(toml.read_text().replace("initial_junk = 0.85\n", ""))
    assert "initial_junk" not in toml.read_text()
    experiment = Experiment(tmp_path, report=lambda line: None)
    assert experiment.config == small_config() and experiment.generation == 1
    experiment.run(1)
    assert experiment.generation == 2


def test_a_run_from_before_the_world_table_resumes_on_wheels(tmp_path):
    """A checkpoint and config.toml written before ``[world]`` existed: the run reads back on
    the wheels it ran on, and resumes as a run that had the table does."""
    whole = tmp_path / "whole"
    Experiment(whole, small_config(), report=lambda line: None).run(2)
    old = tmp_path / "old"
    Experiment(old, small_config(), report=lambda line: None).run(1)
    checkpoint = old / "checkpoint.json"
    data = json.loads(checkpoint.read_text())
    del data["config"]["world"]
    text = json.dumps(data["config"], sort_keys=True)
    data["config_hash"] = hashlib.sha256(text.encode()).hexdigest()[:16]
    checkpoint.write_text(json.dumps(data))
    toml = old / "config.toml"
    toml.write_text(toml.read_text().split("[world]")[0])
    experiment = Experiment(old, report=lambda line: None)
    assert experiment.config.world.drive == "wheels" and experiment.config == small_config()
    experiment.run(1)
    assert (old / "generations.csv").read_bytes() == (whole / "generations.csv").read_bytes()


def run_files(directory):
    names = ["generations.csv", "best.json"] + [
        str(p.relative_to(directory)) for p in sorted(directory.glob("populations/p*/g*.json"))
    ]
    return {name: (directory / name).read_bytes() for name in names} | {
        "final": json.dumps(json.loads((directory / "checkpoint.json").read_text())["populations"])
    }


def test_resume_after_sigkill_ends_bit_identical(tmp_path):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    args = ["evolve", "--generations", "6", "--populations", "2", *SMALL]
    assert main([*args, "--out", str(whole)]) == 0
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    process = subprocess.Popen(
        [sys.executable, "-m", "sagabot.cli", *args, "--out", str(killed)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    with child(process):
        deadline = time.monotonic() + 60
        while not (killed / "populations/p1/g002.json").exists():
            assert time.monotonic() < deadline and process.poll() is None, "the run never started"
            time.sleep(0.02)
        process.send_signal(signal.SIGKILL)
        process.wait()
    done = json.loads((killed / "checkpoint.json").read_text())["populations"][0]["generation"]
    assert done < 6, "killed before the end"
    assert main(["evolve", "--resume", str(killed)]) == 0
    assert run_files(killed) == run_files(whole)


@pytest.mark.parametrize("extra", [["--set", "saga.population=4"], ["--generations", "9"]])
def test_resume_refuses_other_options(tmp_path, capsys, extra):
    Experiment(tmp_path, small_config(), report=lambda line: None)
    assert main(["evolve", "--resume", str(tmp_path), *extra]) == 2
    assert "--resume takes the run directory alone" in capsys.readouterr().err


def test_a_checkpoint_that_is_not_an_object_is_refused(tmp_path):
    Experiment(tmp_path, small_config(), report=lambda line: None)
    (tmp_path / "checkpoint.json").write_text("[]")
    with pytest.raises(RunError, match="corrupt"):
        Experiment(tmp_path)


def test_ctrl_c_stops_cleanly_with_a_checkpoint_to_resume(tmp_path):
    run = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    args = ["evolve", "--generations", "50", *SMALL, "--out", str(run)]
    process = subprocess.Popen(
        [sys.executable, "-m", "sagabot.cli", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    with child(process):
        deadline = time.monotonic() + 60
        while not (run / "populations/p0/g001.json").exists():
            assert time.monotonic() < deadline and process.poll() is None
            time.sleep(0.02)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert f"sagabot evolve --resume {run}" in err
    experiment = Experiment(run, report=lambda line: None)
    assert 1 <= experiment.generation < 50


def test_a_bounded_acceptance_angle_reaches_every_eye_the_run_evaluates(tmp_path):
    """``genotype.max_accept_degrees = 30``: the eye chromosome decodes onto [5, 30] degrees in
    evaluation (the recorded scores are an evaluation under that bound, not the paper's) and in
    the run's best, which a replay loads with the same bound."""
    from sagabot.evolution.controller.genotype import decode
    from sagabot.evolution.source import load_controller

    config = small_config(**{"genotype.max_accept_degrees": 30.0, "run.generations": 1})
    Experiment(tmp_path / "run", config, report=lambda line: None).run()
    state = start_states(config)[0]
    draws = Task(config.trials).draw(state.rng, len(state.genotypes))
    task = Task(config.trials, config.fitness)
    bound = config.genotype.max_accept
    bounded = evaluate(state.genotypes, draws, task=task, params=config.network, max_accept=bound)
    recorded = json.loads((tmp_path / "run/populations/p0/g000.json").read_text())
    np.testing.assert_allclose([i["scores"] for i in recorded["individuals"]], bounded)
    accepts = [decode(g, config.genotype.max_accept)[0].accept for g in state.genotypes]
    assert max(accepts) <= math.radians(30.0) + 1e-12 and min(accepts) >= math.radians(5) - 1e-12
    best = load_controller(tmp_path / "run")
    assert math.radians(5) - 1e-12 <= best.eyes.accept <= math.radians(30.0) + 1e-12
    stored = json.loads((tmp_path / "run/best.json").read_text())["eyes"]["accept"]
    assert stored == pytest.approx(best.eyes.accept)
