"""Re-running an evolved controller on fresh trials, with its video, trajectory and activity.

The activity figure is in the style of the paper's Figure 4: from the top, the robot's speed, its
orientation, both photoreceptors, both wheels, then the excitatory output of every unit.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sagabot.evolution.config import ExperimentConfig, load_config
from sagabot.evolution.controller.genotype import Genotype, decode
from sagabot.evolution.controller.network import FIRST_HIDDEN, NetworkBatch
from sagabot.evolution.evaluate import TrialParams, draw_trials, network_keys
from sagabot.evolution.task import pose_scores
from sagabot.files.atomic import atomic_path
from sagabot.hal.api import TACTILE_ORDER
from sagabot.hal.sim import SimBackend
from sagabot.model.render import plot_trajectory, write_trial_video

REPLAY_TRIALS = 4
UNIT_NAMES = (*TACTILE_ORDER, "PL", "PR", "L+", "L-", "R+", "R-")


@dataclasses.dataclass(frozen=True)
class Replay:
    """What a replay made: each trial's E and the files written."""

    scores: np.ndarray
    video: Path
    trajectory: Path
    activity: Path


def load_genotype(path: str | os.PathLike[str]) -> tuple[Genotype, ExperimentConfig]:
    """The genotype in a run directory's best.json, in a best.json, or in a genotype JSON
    ({"eyes": bits, "network": bits}), with its run's configuration where there is one beside
    it (else the defaults)."""
    path = Path(path)
    file = path / "best.json" if path.is_dir() else path
    if not file.is_file():
        raise ValueError(f"{path} is neither a run directory with best.json nor a JSON file")
    try:
        data = json.loads(file.read_text())
        genotype = Genotype.from_dict(data.get("genotype", data))
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"{file} holds no genotype: {error}") from error
    beside = file.parent / "config.toml"
    return genotype, load_config(beside) if beside.is_file() else ExperimentConfig()


def replay(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    trials: int = REPLAY_TRIALS,
    seed: int = 0,
    conditions: TrialParams | None = None,
) -> Replay:
    """Run the controller of ``source`` on ``trials`` fresh trials; write trial 0's video
    (``out``/replay.webm), every trial's trajectory, and trial 0's activity figure. The trial
    length, network constants and fitness are the run's; ``conditions`` (default: the run's)
    sets the wall height."""
    genotype, config = load_genotype(source)
    params = config.network
    conditions = dataclasses.replace(conditions or config.trials, trials=trials)
    draws = draw_trials(np.random.default_rng(seed), 1, conditions)
    eyes, network = decode(genotype)
    seeds = draws.seeds[0]
    nets = NetworkBatch([network] * trials, network_keys(seeds), params)
    out = Path(out)
    poses, photo, motors, activity = [], [], [], []
    with SimBackend(trials) as robots:
        robots.set_eyes(np.full(trials, eyes.mount), np.full(trials, eyes.accept))
        robots.reset(draws.poses[0], wall_heights=draws.wall_heights[0], seeds=seeds)
        recorder = robots.recorder(0)
        poses.append(robots.pose())
        for _ in range(conditions.steps):
            sensors = robots.read()
            recorder.record(photo=sensors.photo)
            command = nets.step(sensors.tactile, sensors.photo)
            robots.drive(command)
            robots.step()
            poses.append(robots.pose())
            photo.append(sensors.photo)
            motors.append(command)
            activity.append(nets.activity[:, : network.n_units].copy())
        recorder.record()
        video = write_trial_video(out / "replay.webm", recorder)
    poses_array = np.stack(poses)
    scores = pose_scores(poses_array[1:], config.fitness).sum(axis=0)
    trajectory = plot_trajectory(
        out / "trajectory.png",
        [poses_array[:, k] for k in range(trials)],
        labels=[f"trial {k}: E = {scores[k]:.1f}" for k in range(trials)],
        title=f"replay, fitness (worst) {scores.min():.1f}",
    )
    activity_path = plot_activity(
        out / "activity.png",
        poses_array[:, 0],
        np.stack(photo)[:, 0],
        np.stack(motors)[:, 0],
        np.stack(activity)[:, 0],
        dt=robots.control_dt,
    )
    return Replay(scores, video, trajectory, activity_path)


def plot_activity(
    path: str | os.PathLike[str],
    poses: np.ndarray,
    photo: np.ndarray,
    motors: np.ndarray,
    activity: np.ndarray,
    *,
    dt: float,
) -> Path:
    """Figure 4 of the paper for one trial: poses (T+1, 3), photo (T, 2), motors (T, 2) and
    every unit's activity (T, U), against time in control timesteps."""
    t = np.arange(1, len(motors) + 1)
    speed = np.hypot(*np.diff(poses[:, :2], axis=0).T) / dt
    rows = [
        ("velocity", speed, None),
        ("orientation", np.unwrap(poses[1:, 2]), None),
        ("left eye", photo[:, 0], (0, 1)),
        ("right eye", photo[:, 1], (0, 1)),
        ("left wheel", motors[:, 0], (-1, 1)),
        ("right wheel", motors[:, 1], (-1, 1)),
    ]
    names = [*UNIT_NAMES, *(f"H{u}" for u in range(FIRST_HIDDEN, activity.shape[1]))]
    rows += [(f"{u} {names[u]}", activity[:, u], (0, 1)) for u in range(activity.shape[1])]
    figure = Figure(figsize=(8.0, 0.55 * len(rows) + 1.0))
    axes = figure.subplots(len(rows), 1, sharex=True)
    for ax, (label, values, limits) in zip(axes, rows, strict=True):
        ax.plot(t, values, lw=1.0, color="black" if label[0].isdigit() else "tab:blue")
        ax.set_ylabel(label, rotation=0, ha="right", va="center", fontsize=7)
        ax.tick_params(labelsize=6)
        if limits is not None:
            ax.set_ylim(limits[0] - 0.05, limits[1] + 0.05)
        ax.margins(x=0)
    figure.align_ylabels(axes)
    axes[-1].set_xlabel("control timestep")
    figure.tight_layout(h_pad=0.1)
    FigureCanvasAgg(figure)
    path = Path(path)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", dpi=100)
    return path
