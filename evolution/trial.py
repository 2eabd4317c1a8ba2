"""One trial of a controller through the HAL, recorded step by step, and its CSV trace."""

from __future__ import annotations

import csv
import dataclasses
import io
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sagabot.evolution.task import PAPER_FITNESS, FitnessParams, pose_scores
from sagabot.files.atomic import write_text
from sagabot.hal.api import TACTILE_ORDER, Backend, Sensors
from sagabot.model.params import WALL_HEIGHT

Controller = Callable[[Sensors], np.ndarray]


@dataclasses.dataclass(frozen=True)
class TrialTrace:
    """What happened in one trial of N robots over T control timesteps.

    Attributes:
      poses: (T + 1, N, 3) x, y, heading before the first step and after each.
      tactile: (T, N, 6) and photo: (T, N, 2): the sensors read at each step.
      motors: (T, N, 2): the wheel commands the controller gave.
      scores: (T, N): the score of the pose after each step under the trial's
        ``FitnessParams`` (``fitness.pose_scores``); E is their sum.
    """

    poses: np.ndarray
    tactile: np.ndarray
    photo: np.ndarray
    motors: np.ndarray
    scores: np.ndarray

    @property
    def score(self) -> np.ndarray:
        """(N,) the paper's E of each robot's trial."""
        return self.scores.sum(axis=0)


def run_trial(
    backend: Backend,
    controller: Controller,
    steps: int,
    *,
    on_step: Callable[[int, Sensors], None] | None = None,
    fitness: FitnessParams = PAPER_FITNESS,
) -> TrialTrace:
    """Run ``steps`` control timesteps from the backend's current state (reset it first).

    Each step: read the sensors, call ``on_step(t, sensors)`` if given (to record a video
    frame, say), drive with ``controller(sensors)``, step, read the pose. The trace's scores
    are E's under ``fitness`` (pass the run's ``config.fitness``).
    """
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    poses = [backend.pose()]
    tactile, photo, motors = [], [], []
    for t in range(steps):
        sensors = backend.read()
        if on_step is not None:
            on_step(t, sensors)
        command = controller(sensors)
        backend.drive(command)
        backend.step()
        poses.append(backend.pose())
        tactile.append(sensors.tactile)
        photo.append(sensors.photo)
        motors.append(np.asarray(command, dtype=np.float64))
    poses_array = np.stack(poses)
    return TrialTrace(
        poses=poses_array,
        tactile=np.stack(tactile),
        photo=np.stack(photo),
        motors=np.stack(motors),
        scores=pose_scores(poses_array[1:], fitness),
    )


TRACE_COLUMNS = (
    ("t", "x", "y", "heading")
    + TACTILE_ORDER
    + ("photo_left", "photo_right", "motor_left", "motor_right", "score")
)


def write_trace_csv(path: str | os.PathLike[str], trace: TrialTrace, robot: int = 0) -> Path:
    """Write one robot's trace as CSV (one row per timestep, ``TRACE_COLUMNS``), atomically.

    Row t holds the sensors read and the motors given at step t, and the pose after it.
    """
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(TRACE_COLUMNS)
    for t in range(trace.motors.shape[0]):
        x, y, heading = trace.poses[t + 1, robot]
        writer.writerow(
            [t + 1, f"{x:.6f}", f"{y:.6f}", f"{heading:.6f}"]
            + [int(v) for v in trace.tactile[t, robot]]
            + [f"{v:.4f}" for v in trace.photo[t, robot]]
            + [f"{v:.6f}" for v in trace.motors[t, robot]]
            + [f"{trace.scores[t, robot]:.6f}"]
        )
    return write_text(path, out.getvalue())


#: Starts "near the wall": centre distance uniform over the annulus area between these radii.
NEAR_WALL_RADII = (14.0, 17.0)


def near_wall_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) random start poses near the wall, at random headings."""
    r_low, r_high = NEAR_WALL_RADII
    radius = np.sqrt(rng.uniform(r_low**2, r_high**2, n))
    angle = rng.uniform(-np.pi, np.pi, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), heading])


@dataclasses.dataclass(frozen=True)
class DemoTrial:
    """What ``demo_trial`` made: the start pose, E, and the files written."""

    start: np.ndarray
    score: float
    video: Path
    plot: Path
    trace: Path


#: Defaults of the main job until evolution lands.
DEMO_STEPS = 100
DEMO_FPS = 10.0


def demo_trial(
    out: str | os.PathLike[str],
    *,
    seed: int = 1,
    steps: int = DEMO_STEPS,
    wall_height: float = WALL_HEIGHT,
    video_format: str = "webm",
    fps: float = DEMO_FPS,
) -> DemoTrial:
    """One trial of the hand-written controller from a random start near the wall, rendered:
    ``out``/trial.webm (or .mp4), trajectory.png and trace.csv."""
    from sagabot.evolution.controller import handwritten
    from sagabot.hal.sim import SimBackend
    from sagabot.model.render import plot_trajectory, write_trial_video

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if video_format not in ("webm", "mp4"):
        raise ValueError(f"video_format must be 'webm' or 'mp4', got {video_format!r}")
    out = Path(out)
    start = near_wall_poses(np.random.default_rng(seed), 1)
    with SimBackend(1) as robot:
        robot.set_eyes([handwritten.MOUNT], [handwritten.ACCEPT])
        robot.reset(start, wall_heights=wall_height, seeds=seed)
        recorder = robot.recorder()
        trace = run_trial(
            robot,
            handwritten.braitenberg,
            steps,
            on_step=lambda _t, sensors: recorder.record(photo=sensors.photo[0]),
        )
        recorder.record()
        video = write_trial_video(out / f"trial.{video_format}", recorder, fps=fps)
    score = float(trace.score[0])
    plot = plot_trajectory(
        out / "trajectory.png",
        trace.poses[:, 0],
        title=f"hand-written controller, wall height {wall_height:g}, E = {score:.1f}",
    )
    return DemoTrial(start[0], score, video, plot, write_trace_csv(out / "trace.csv", trace))


def best_attainable_scores(
    n: int = 480, *, steps: int = DEMO_STEPS, seed: int = 0, wall_height: float = WALL_HEIGHT
) -> np.ndarray:
    """(n,) E of the pose oracle (``handwritten.pose_oracle``) from near-wall starts: what the
    drive, the noise and the start distribution let the best controller score."""
    from sagabot.evolution.controller.handwritten import pose_oracle
    from sagabot.hal.sim import SimBackend

    rng = np.random.default_rng(seed)
    with SimBackend(n) as robots:
        robots.reset(near_wall_poses(rng, n), wall_heights=wall_height, seeds=seed)
        trace = run_trial(robots, lambda _sensors: pose_oracle(robots.pose()), steps)
    return trace.score
