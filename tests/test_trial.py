"""The fitness E, the hand-written controller, trials and the main job (`sagabot trial`)."""

import csv

import cv2
import numpy as np
import pytest

from sagabot.cli import main
from sagabot.evolution.bench import best_attainable_scores
from sagabot.evolution.controller.batch import Controller, hand_written
from sagabot.evolution.task import (
    NEAR_WALL_RADII,
    PAPER_TASK,
    FitnessParams,
    Task,
    TrialDraws,
    TrialParams,
    near_wall_poses,
)
from sagabot.evolution.trial import TRACE_COLUMNS, run_trial
from sagabot.hal.sim import SimBackend

pose_scores = PAPER_TASK.pose_scores


def draws_at(poses, wall_height=15.0):
    """One trial from each of ``poses`` (N, 3), noise seeds 0..N-1."""
    poses = np.asarray(poses, dtype=float)
    n = len(poses)
    return TrialDraws(poses[:, None], np.full((n, 1), wall_height), np.arange(n)[:, None])


def test_staying_at_the_centre_scores_100_and_at_the_wall_nothing():
    assert pose_scores(np.zeros((100, 3))).sum() == pytest.approx(100.0)
    wall = np.tile([0.0, 18.0, 1.0], (100, 1))
    assert pose_scores(wall).sum() == pytest.approx(0.0, abs=1e-4)
    # The distance from the centre counts, not the heading; poses may be (x, y) alone.
    assert pose_scores([0.6, -0.8, 2.0]) == pytest.approx(np.exp(-16 / 18**2))
    raw = Task(fitness=FitnessParams(s=4.0, normalised=False))
    assert raw.pose_scores([[0.3, 0.4]]) == pytest.approx([np.exp(-1.0)])


def test_fitness_is_the_worst_trial():
    assert Task.worst(np.array([[80.0, 3.0, 50.0], [10.0, 11.0, 12.0]])).tolist() == [3.0, 10.0]


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"s": 0.0}, "s must be a positive number"),
        ({"s": float("nan")}, "s must be a positive number"),
        ({"normalised": 1}, "normalised must be true or false"),
    ],
)
def test_bad_fitness_constants_are_refused(values, message):
    with pytest.raises(ValueError, match=message):
        FitnessParams(**values)


def test_starts_lie_near_the_wall_at_any_heading():
    poses = near_wall_poses(np.random.default_rng(0), 2000)
    radius = np.hypot(poses[:, 0], poses[:, 1])
    assert radius.min() >= NEAR_WALL_RADII[0] and radius.max() <= NEAR_WALL_RADII[1]
    assert np.abs(poses[:, 2]).max() <= np.pi and poses[:, 2].std() > 1.5


def braitenberg_scores(n, wall_height=15.0, seed=2):
    draws = draws_at(near_wall_poses(np.random.default_rng(seed), n), wall_height)
    with SimBackend(n) as robots:
        return run_trial(robots, hand_written(n), PAPER_TASK, draws)


def test_hand_written_controller_finds_the_centre_and_scores_in_between():
    trace = braitenberg_scores(16)
    final = np.hypot(trace.poses[-1, :, 0], trace.poses[-1, :, 1])
    assert np.median(final) < 3.0
    # Between a robot pinned at the wall (about 0) and one that stays at the centre (100).
    assert 30 < np.median(trace.score) < 95


def test_trace_has_every_step_and_scores_the_pose_after_each():
    trace = braitenberg_scores(2)
    assert trace.poses.shape == (101, 2, 3)
    np.testing.assert_allclose(trace.poses[0], near_wall_poses(np.random.default_rng(2), 2))
    assert trace.tactile.shape == (100, 2, 6) and trace.photo.shape == (100, 2, 2)
    assert trace.motors.shape == (100, 2, 2) and np.abs(trace.motors).max() <= 1
    # The paper's E, written out: exp(-16 (r / 18)^2) of the pose after each step, summed.
    r = np.hypot(trace.poses[1:, :, 0], trace.poses[1:, :, 1])
    np.testing.assert_allclose(trace.scores, np.exp(-16.0 * (r / 18.0) ** 2), rtol=1e-12)
    np.testing.assert_allclose(trace.score, np.exp(-16.0 * (r / 18.0) ** 2).sum(axis=0))


def test_trial_scores_follow_the_fitness_they_are_given():
    """A run's ``[fitness]`` (here s = 4 over raw arena units) sets the trace's scores."""
    starts = np.array([[0.3, 0.0, 0.0], [0.0, -0.6, 1.0], [0.5, 0.5, -2.0]])
    task = Task(TrialParams(steps=5), FitnessParams(s=4.0, normalised=False))
    with SimBackend(3) as robots:
        trace = run_trial(robots, Controller(lambda _s: np.zeros((3, 2))), task, draws_at(starts))
    r = np.hypot(trace.poses[1:, :, 0], trace.poses[1:, :, 1])
    np.testing.assert_allclose(trace.scores, np.exp(-4.0 * r**2), rtol=1e-12)
    assert (trace.score < 4.0).all()  # the paper's E is about 5 this close to the centre


def test_best_attainable_score_sits_in_the_papers_band():
    scores = best_attainable_scores(64)
    assert 75 <= np.median(scores) <= 85


def test_sagabot_trial_writes_video_plot_and_trace(tmp_path, capsys):
    out = tmp_path / "trial"
    assert main(["trial", "--out", str(out), "--steps", "20", "--seed", "4"]) == 0
    printed = capsys.readouterr().out
    assert "E = " in printed and str(out / "trial.webm") in printed
    with open(out / "trace.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == TRACE_COLUMNS
    assert len(rows) == 21 and [int(r[0]) for r in rows[1:]] == list(range(1, 21))
    capture = cv2.VideoCapture(str(out / "trial.webm"))
    frames = 0
    while capture.read()[0]:
        frames += 1
    capture.release()
    assert frames == 21  # the start and after each of the 20 steps
    assert cv2.imread(str(out / "trajectory.png")) is not None


def test_sagabot_trial_refuses_bad_arguments(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["trial", "--out", str(tmp_path), "--seed", "-3"])
    assert "--seed" in capsys.readouterr().err
    assert main(["trial", "--out", str(tmp_path), "--wall-height", "50"]) == 2
    assert "wall heights must lie in [5, 40]" in capsys.readouterr().err
    assert not list(tmp_path.iterdir()), "nothing written for a refused trial"
