"""`sagabot reproduce`: both experiments as run directories that resume, every best scored, and
the paper's table written."""

import json
import re
import shlex

import pytest

from sagabot.cli import main
from sagabot.evolution.analysis.generalisation import HEIGHTS, holds_down_to
from sagabot.evolution.config import load_config
from sagabot.evolution.experiment import Experiment
from sagabot.evolution.reproduce import EXPERIMENTS, _run_config, reproduce
from sagabot.evolution.results import CURVES_FIGURE, GEOMETRY_FIGURE

TINY = {"saga.population": 4, "trials.trials": 2, "trials.steps": 8, "run.seed": 3}


def test_a_reproduction_writes_the_table_and_each_population_is_a_run(tmp_path, capsys):
    overrides = " ".join(f"--set {k}={v}" for k, v in TINY.items())
    argv = ["reproduce", "--out", str(tmp_path), "--populations", "2", "--generations", "2"]
    assert main([*argv, *shlex.split(overrides), "--trials", "3", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "fixed: " in printed and "varying: " in printed
    assert "scoring 4 bests on 3 fresh trials in 1 process\n" in printed
    assert re.search(r"scored varying/p1 \(4 of 4, \d+ s\): mean E at 15 \d+\.\d\n", printed)
    results = json.loads((tmp_path / "results.json").read_text())
    assert set(results["runs"]) == set(EXPERIMENTS) == {"fixed", "varying"}
    for name, height in (("fixed", 15.0), ("varying", None)):
        for k, run in enumerate(results["runs"][name]):
            config = load_config(tmp_path / name / f"p{k}" / "config.toml")
            assert config.trials.wall_height == height and config.run.seed == 3 + k
            assert [p["wall_height"] for p in run["generalisation"]] == list(HEIGHTS)
            assert run["holds_down_to"] == holds_down_to(run["generalisation"])
    table = (tmp_path / "results.md").read_text()
    assert "| populations near-optimal | roughly half |" in table
    assert "| fixed/p1 |" in table and "| varying/p0 |" in table
    assert (tmp_path / CURVES_FIGURE).is_file() and (tmp_path / GEOMETRY_FIGURE).is_file()
    # Each best's eyes and sampling: the rows nearest the axis at a/8, E under both samplings.
    run = results["runs"]["fixed"][0]
    seen = run["sampling"]
    assert seen["nearest_row_deg"] == pytest.approx(seen["accept_deg"] / 8)
    assert [p["wall_height"] for p in seen["fine_curve"]] == list(HEIGHTS)
    assert "Sampling: each best's eyes" in table and f"{seen['accept_deg']:.0f}°" in table


def test_an_interrupted_reproduction_resumes_to_the_same_results(tmp_path):
    config = load_config(None, TINY)
    options = {
        "populations": 2,
        "generations": 3,
        "config": config,
        "trials": 2,
        "oracle_trials": 8,
    }
    whole = reproduce(tmp_path / "whole", report=lambda _line: None, **options)
    # Stopped during fixed/p1's second generation: p0 done, p1 at generation 1, nothing else.
    partial = tmp_path / "partial"
    Experiment(partial / "fixed" / "p0", _run_config(config, 15.0, 0, 3), report=print).run()
    Experiment(partial / "fixed" / "p1", _run_config(config, 15.0, 1, 3), report=print).run(1)
    lines = []
    resumed = reproduce(partial, report=lines.append, **options)
    assert "fixed/p0: generation 0 of 3" not in lines  # done already: not run again
    assert "fixed/p1: generation 1 of 3" in lines
    assert json.dumps(resumed["summary"]) == json.dumps(whole["summary"])
    for name in EXPERIMENTS:
        for a, b in zip(whole["runs"][name], resumed["runs"][name], strict=True):
            assert {k: v for k, v in a.items() if k != "run"} == {
                k: v for k, v in b.items() if k != "run"
            }


def test_a_reproduction_refuses_runs_of_another_configuration(tmp_path):
    config = load_config(None, TINY)
    options = {"populations": 1, "generations": 1, "trials": 2, "oracle_trials": 8}
    options["report"] = lambda _line: None
    reproduce(tmp_path, config=config, **options)
    other = load_config(None, {**TINY, "saga.population": 6})
    with pytest.raises(ValueError, match="another configuration"):
        reproduce(tmp_path, config=other, **options)


def test_an_ablation_is_the_fixed_experiment_with_one_choice_undone(tmp_path):
    config = load_config(None, TINY)
    ablations = {"gain-1": {"network.excitatory_weight": 1.0}}
    options = {"populations": 2, "generations": 2, "trials": 2, "oracle_trials": 8}
    options |= {"ablations": ablations, "ablation_generations": 1, "ablation_populations": 1}
    options["report"] = lambda _line: None
    results = reproduce(tmp_path, config=config, **options)
    ablated = load_config(tmp_path / "ablations" / "gain-1" / "p0" / "config.toml")
    fixed = load_config(tmp_path / "fixed" / "p0" / "config.toml")
    assert ablated.network.excitatory_weight == 1.0 and fixed.network.excitatory_weight == 2.0
    assert ablated.run.seed == fixed.run.seed and ablated.trials.wall_height == 15.0
    assert ablated.run.generations == 1
    assert results["summary"]["ablations"]["gain-1"]["populations"] == 1
    assert results["summary"]["fixed"]["populations"] == 2
    assert not (tmp_path / "ablations" / "gain-1" / "p1").exists()
    table = (tmp_path / "results.md").read_text()
    assert "| gain-1 | fixed | network.excitatory_weight = 1.0 | 1 |" in table
    assert "- gain-1 (network.excitatory_weight = 1.0, fixed experiment): " in table


def test_an_ablation_of_the_varying_experiment_runs_its_own_length(tmp_path):
    """A named ablation of the varying-height experiment: its runs draw their wall heights, with
    its overrides, for twice the experiments' generations; only the named ones run."""
    from sagabot.evolution.ablations import Ablation, select

    config = load_config(None, TINY)
    longer = Ablation("varying", {"genotype.max_accept_degrees": 60.0}, "double")
    options = {"populations": 1, "generations": 1, "trials": 2, "oracle_trials": 8}
    options |= {"ablations": {"narrow-longer": longer}, "report": lambda _line: None}
    results = reproduce(tmp_path, config=config, **options)
    ablated = load_config(tmp_path / "ablations" / "narrow-longer" / "p0" / "config.toml")
    assert ablated.trials.wall_height is None and ablated.run.generations == 2
    assert ablated.genotype.max_accept_degrees == 60.0
    assert results["ablations"]["narrow-longer"]["experiment"] == "varying"
    assert list(select(["varying-longer"])) == ["varying-longer"]
    with pytest.raises(ValueError, match="unknown ablation nope: expected one of"):
        select(["nope"])


def test_an_ablation_that_only_runs_longer_goes_on_from_its_experiments_runs(tmp_path):
    """The varying-height experiment for twice as long continues each varying run from where it
    ended, and ends bit-identical to a run evolved that long from the start."""
    from sagabot.evolution.ablations import Ablation
    from sagabot.evolution.config import VARYING

    config = load_config(None, TINY)
    options = {"populations": 1, "generations": 2, "trials": 2, "oracle_trials": 8}
    lines = []
    options |= {"ablations": {"longer": Ablation("varying", {}, "double")}, "report": lines.append}
    reproduce(tmp_path / "out", config=config, **options)
    assert "ablations/longer/p0: continues varying/p0" in lines
    assert "ablations/longer/p0: generation 2 of 4" in lines
    straight = tmp_path / "straight"
    Experiment(straight, _run_config(config, VARYING, 0, 4), report=lambda _line: None).run()
    longer = tmp_path / "out" / "ablations" / "longer" / "p0"
    for name in ("checkpoint.json", "best.json", "generations.csv", "config.toml"):
        assert (longer / name).read_bytes() == (straight / name).read_bytes(), name
    assert not list(longer.parent.glob("*.partial"))
    # The experiment's own run is left as it was.
    assert load_config(tmp_path / "out" / "varying" / "p0" / "config.toml").run.generations == 2


def test_a_run_cannot_be_shortened(tmp_path):
    from sagabot.evolution.experiment import RunError

    experiment = Experiment(tmp_path, _run_config(load_config(None, TINY), 15.0, 0, 2))
    with pytest.raises(RunError, match=r"cannot shorten .* from 2 to 1 generations"):
        experiment.lengthen(1)


def test_every_ablation_s_overrides_load_as_a_configuration():
    """Each ablation's overrides load as a configuration: a bad key or value would stop a long
    reproduction only when it reached that ablation."""
    from sagabot.evolution.ablations import ABLATIONS

    for name, ablation in ABLATIONS.items():
        config = load_config(None, dict(ablation.overrides))
        assert ablation.experiment in EXPERIMENTS, name
        for key, value in ablation.overrides.items():
            table, field = key.split(".")
            assert getattr(getattr(config, table), field) == value, (name, key)
