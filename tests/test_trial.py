"""The fitness E, the hand-written controller, trials and the main job (`sagabot trial`)."""

import csv

import cv2
import numpy as np
import pytest

from evolution import handwritten
from evolution.fitness import step_scores, trial_score
from evolution.trial import (
    NEAR_WALL_RADII,
    TRACE_COLUMNS,
    best_attainable_scores,
    near_wall_poses,
    run_trial,
)
from hal.sim import SimBackend
from scripts.cli import main


def test_staying_at_the_centre_scores_100_and_at_the_wall_nothing():
    assert trial_score(np.zeros(100)) == pytest.approx(100.0)
    assert trial_score(np.full(100, 18.0)) == pytest.approx(0.0, abs=1e-4)
    assert step_scores(1.0) == pytest.approx(np.exp(-16 / 18**2))
    assert step_scores(0.5, normalised=False) == pytest.approx(np.exp(-4.0))


def test_starts_lie_near_the_wall_at_any_heading():
    poses = near_wall_poses(np.random.default_rng(0), 2000)
    radius = np.hypot(poses[:, 0], poses[:, 1])
    assert radius.min() >= NEAR_WALL_RADII[0] and radius.max() <= NEAR_WALL_RADII[1]
    assert np.abs(poses[:, 2]).max() <= np.pi and poses[:, 2].std() > 1.5


def braitenberg_scores(n, wall_height=15.0, seed=2):
    with SimBackend(n) as robots:
        robots.set_eyes(np.full(n, handwritten.MOUNT), np.full(n, handwritten.ACCEPT))
        robots.reset(near_wall_poses(np.random.default_rng(seed), n), wall_heights=wall_height)
        trace = run_trial(robots, handwritten.braitenberg, 100)
    return trace


def test_hand_written_controller_finds_the_centre_and_scores_in_between():
    trace = braitenberg_scores(16)
    final = np.hypot(trace.poses[-1, :, 0], trace.poses[-1, :, 1])
    assert np.median(final) < 3.0
    # Between a robot pinned at the wall (about 0) and one that stays at the centre (100).
    assert 30 < np.median(trace.score) < 95


def test_trace_has_every_step():
    trace = braitenberg_scores(2)
    assert trace.poses.shape == (101, 2, 3)
    assert trace.tactile.shape == (100, 2, 6) and trace.photo.shape == (100, 2, 2)
    assert trace.motors.shape == (100, 2, 2) and np.abs(trace.motors).max() <= 1
    np.testing.assert_allclose(trace.score, trace.scores.sum(axis=0))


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
    assert "wall_heights must be <= 40" in capsys.readouterr().err
    assert not list(tmp_path.iterdir()), "nothing written for a refused trial"
