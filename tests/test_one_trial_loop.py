"""One trial loop and one scoring path: the same controller from the same draws, through
evaluation, replay and transfer (sim backend), gives identical E and identical traces."""

import csv

import numpy as np
import pytest

from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.replay import replay
from sagabot.evolution.source import load_controller, load_genotype
from sagabot.evolution.task import Task, TrialParams
from sagabot.evolution.transfer import run_controller
from sagabot.evolution.trial import TraceRecorder, write_trace_csv
from sagabot.hal.sim import SimBackend
from tests.test_transfer import EVOLVED

STEPS = 30
SEED = 3
FIELDS = ("poses", "tactile", "photo", "motors", "scores", "activity")


@pytest.fixture(scope="module")
def three_ways(tmp_path_factory):
    """The evolved example's trial from SEED's draws, run by evaluation, replay and transfer."""
    out = tmp_path_factory.mktemp("loop")
    genotype, config = load_genotype(EVOLVED)
    trials = TrialParams(trials=1, steps=STEPS, wall_height=22.5)
    task = Task(trials, config.fitness)
    draws = task.draw(np.random.default_rng(SEED), 1)

    recorder = TraceRecorder()
    scores = evaluate([genotype], draws, task=task, params=config.network, observers=[recorder])
    evaluated = (float(scores[0, 0]), recorder.trace())

    replayed = replay(EVOLVED, out / "replay", trials=1, seed=SEED, conditions=trials)
    with SimBackend(1) as robot:
        made = run_controller(
            robot,
            load_controller(EVOLVED),
            draws.poses[0, 0],
            STEPS,
            out / "trace.csv",
            seed=int(draws.seeds[0, 0]),
            wall_height=float(draws.wall_heights[0, 0]),
        )
    return {
        "evaluation": evaluated,
        "replay": (float(replayed.scores[0]), replayed.trace),
        "transfer": (made.score, made.trace),
        "csv": made.path,
        "out": out,
    }


def test_e_is_identical_through_evaluation_replay_and_transfer(three_ways):
    e = {way: three_ways[way][0] for way in ("evaluation", "replay", "transfer")}
    assert e["evaluation"] == e["replay"] == e["transfer"], e
    assert 0 < e["evaluation"] < STEPS


def test_traces_are_identical_through_evaluation_replay_and_transfer(three_ways):
    reference = three_ways["evaluation"][1]
    assert reference.steps == STEPS and reference.activity is not None
    assert reference.unit_names[:8] == ("FB", "BB", "FRW", "BRW", "BLW", "FLW", "PL", "PR")
    for way in ("replay", "transfer"):
        trace = three_ways[way][1]
        assert trace.unit_names == reference.unit_names, way
        for field in FIELDS:
            np.testing.assert_array_equal(
                getattr(trace, field), getattr(reference, field), err_msg=f"{way}: {field}"
            )
        np.testing.assert_array_equal(trace.score, reference.score)


def test_one_trace_format_the_transfer_file_is_the_trace_written_whole(three_ways):
    """The rows transfer appends step by step are those of the trace written in one go."""
    whole = write_trace_csv(three_ways["out"] / "whole.csv", three_ways["evaluation"][1])
    assert three_ways["csv"].read_text() == whole.read_text()
    with open(whole, newline="") as file:
        header = next(csv.reader(file))
    assert header[-1].startswith(f"u{len(three_ways['evaluation'][1].unit_names) - 1}_")
