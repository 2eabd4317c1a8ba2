"""`sagabot evolve` closes its executor however the run ends, and starts none for a run it
refuses: the executor here is a spy that records what happened to it."""

import shlex
from typing import ClassVar

import pytest

import sagabot.evolution.executors.local
from sagabot.cli import main
from sagabot.evolution.config import load_config
from sagabot.evolution.executors.local import LocalExecutor
from sagabot.evolution.experiment import Experiment

TINY = shlex.split(
    "--set saga.population=4 --set trials.trials=2 --set trials.steps=5 --generations 2 --workers 1"
)


class SpyExecutor(LocalExecutor):
    """A LocalExecutor that records that it was made and closed; ``failure`` (an exception
    class) is raised by its first evaluation."""

    made: ClassVar[list["SpyExecutor"]] = []
    failure: ClassVar[type[BaseException] | None] = None

    def __init__(self, workers: int = 1) -> None:
        super().__init__(workers)
        self.closed = False
        SpyExecutor.made.append(self)

    def evaluate(self, *args, **kwargs):
        if self.failure is not None:
            raise self.failure("the evaluation broke down")
        return super().evaluate(*args, **kwargs)

    def close(self) -> None:
        self.closed = True
        super().close()


@pytest.fixture
def spy(monkeypatch):
    monkeypatch.setattr(SpyExecutor, "made", [])
    monkeypatch.setattr(SpyExecutor, "failure", None)
    monkeypatch.setattr(sagabot.evolution.executors.local, "LocalExecutor", SpyExecutor)
    return SpyExecutor


def test_a_finished_run_closes_its_executor(spy, tmp_path):
    assert main(["evolve", *TINY, "--out", str(tmp_path / "run")]) == 0
    assert [e.closed for e in spy.made] == [True]


@pytest.mark.parametrize(
    ("failure", "code", "message"),
    [(RuntimeError, 2, "error: the evaluation broke down"), (KeyboardInterrupt, 130, "resume")],
)
def test_a_run_that_fails_or_is_interrupted_closes_its_executor(
    spy, tmp_path, capsys, failure, code, message
):
    spy.failure = failure
    assert main(["evolve", *TINY, "--out", str(tmp_path / "run")]) == code
    assert message in capsys.readouterr().err
    assert [e.closed for e in spy.made] == [True]


def existing_run(directory):
    config = load_config(None, {"saga.population": 4, "trials.trials": 2, "trials.steps": 5})
    Experiment(directory, config, report=lambda line: None)
    return ["--out", str(directory)]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (lambda d: [*TINY, *existing_run(d)], "already holds a run"),
        (lambda d: [*TINY, "--set", "saga.population=0", "--out", str(d)], "--set: saga: pop"),
        (lambda d: ["--resume", str(d)], "nothing to resume"),
        (lambda d: [*TINY, "--config", str(d / "missing.toml"), "--out", str(d)], "missing.toml"),
    ],
    ids=["existing-run", "bad-config", "nothing-to-resume", "missing-config-file"],
)
def test_a_run_that_cannot_start_starts_no_executor(spy, tmp_path, capsys, args, message):
    assert main(["evolve", *args(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert spy.made == []
