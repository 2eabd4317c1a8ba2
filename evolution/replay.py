"""Re-running an evolved controller on fresh trials, with its video, trajectory and activity
(the paper's Figure 4: ``sagabot.evolution.figures.plot_activity``)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from sagabot.evolution.config import VARYING
from sagabot.evolution.controller.batch import from_networks
from sagabot.evolution.figures import plot_activity, plot_trajectory
from sagabot.evolution.source import load_controller
from sagabot.evolution.task import Task, TrialParams
from sagabot.evolution.trial import TrialTrace, VideoFrames, run_trial
from sagabot.hal.sim import SimBackend
from sagabot.model.render import write_trial_video

REPLAY_TRIALS = 4


@dataclasses.dataclass(frozen=True)
class Replay:
    """What a replay made: each trial's E, the trace, and the files written."""

    scores: np.ndarray
    trace: TrialTrace
    video: Path
    trajectory: Path
    activity: Path


def replay(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    trials: int = REPLAY_TRIALS,
    seed: int = 0,
    wall_height: float | str | None = None,
    conditions: TrialParams | None = None,
) -> Replay:
    """Run the controller of ``source`` on ``trials`` fresh trials; write trial 0's video
    (``out``/replay.webm), every trial's trajectory, and trial 0's activity figure. The trial
    length, network constants and fitness are the run's; ``wall_height`` (a height, or
    "varying") or ``conditions`` (default: the run's ``[trials]``) set the wall heights."""
    saved = load_controller(source)
    config = saved.config
    conditions = conditions or config.trials
    if wall_height is not None:
        height = None if wall_height == VARYING else _height(wall_height)
        conditions = dataclasses.replace(conditions, wall_height=height)
    task = Task(
        dataclasses.replace(conditions, trials=trials), config.fitness, config.world.params()
    )
    draws = task.draw(np.random.default_rng(seed), 1)
    keys = draws.network_keys()
    controller = from_networks([saved.eyes], [saved.network], keys, config.network, trials=trials)
    frames = VideoFrames()
    out = Path(out)
    with SimBackend(trials, config=task.world) as robots:
        trace = run_trial(robots, controller, task, draws, observers=[frames])
        video = write_trial_video(out / "replay.webm", frames.recorder)
    scores = trace.score
    trajectory = plot_trajectory(
        out / "trajectory.png",
        [trace.poses[:, k] for k in range(trials)],
        labels=[f"trial {k}: E = {scores[k]:.1f}" for k in range(trials)],
        title=f"replay, fitness (worst) {scores.min():.1f}",
    )
    activity = plot_activity(
        out / "activity.png",
        trace.poses[:, 0],
        trace.photo[:, 0],
        trace.motors[:, 0],
        trace.activity[:, 0],
        dt=robots.control_dt,
    )
    return Replay(scores, trace, video, trajectory, activity)


def _height(value: float | str) -> float:
    try:
        return float(value)
    except ValueError:
        raise ValueError(f'a wall height is a number or "{VARYING}", got {value!r}') from None
