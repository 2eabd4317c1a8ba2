"""``sagabot trial``: one trial of the hand-written controller from a random start near the wall,
rendered: its video, its trajectory and its trace."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from sagabot.evolution.controller.batch import hand_written
from sagabot.evolution.figures import plot_trajectory
from sagabot.evolution.task import STEPS, Task, TrialDraws, TrialParams, near_wall_poses
from sagabot.evolution.trial import VideoFrames, run_trial, write_trace_csv
from sagabot.hal.sim import SimBackend
from sagabot.model.params import WALL_HEIGHT
from sagabot.model.render import DEFAULT_FPS, VIDEO_CODECS, write_trial_video

#: The video formats ``demo_trial`` writes.
VIDEO_FORMATS = tuple(suffix[1:] for suffix in VIDEO_CODECS)


@dataclasses.dataclass(frozen=True)
class DemoTrial:
    """What ``demo_trial`` made: the start pose, E, and the files written."""

    start: np.ndarray
    score: float
    video: Path
    plot: Path
    trace: Path


def demo_trial(
    out: str | os.PathLike[str],
    *,
    seed: int = 1,
    steps: int = STEPS,
    wall_height: float = WALL_HEIGHT,
    video_format: str = "webm",
    fps: float = DEFAULT_FPS,
) -> DemoTrial:
    """One trial of the hand-written controller from a random start near the wall, rendered:
    ``out``/trial.webm (or .mp4), trajectory.png and trace.csv."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if video_format not in VIDEO_FORMATS:
        raise ValueError(f"video_format must be 'webm' or 'mp4', got {video_format!r}")
    task = Task(TrialParams(trials=1, steps=steps, wall_height=wall_height))
    out = Path(out)
    start = near_wall_poses(np.random.default_rng(seed), 1)[0]
    frames = VideoFrames()
    with SimBackend(1) as robot:
        trace = run_trial(
            robot,
            hand_written(1),
            task,
            TrialDraws.single(start, wall_height, seed),
            observers=[frames],
        )
        video = write_trial_video(out / f"trial.{video_format}", frames.recorder, fps=fps)
    score = float(trace.score[0])
    plot = plot_trajectory(
        out / "trajectory.png",
        trace.poses[:, 0],
        title=f"hand-written controller, wall height {wall_height:g}, E = {score:.1f}",
    )
    return DemoTrial(start, score, video, plot, write_trace_csv(out / "trace.csv", trace))
