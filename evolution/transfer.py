"""Taking an evolved controller to another backend (the gantry) and comparing it with the
simulator: the same genotype, from the same start pose, with the same network noise.

The trace (pose, sensors, motors, score and every unit's activity per control timestep) grows by
one row per step, each written in one piece and flushed to the operating system at once, so a run
that fails (a device fault, a dead camera, Ctrl-C) or is killed keeps every completed step and no
partial row. Appending, not rewriting the whole file atomically, keeps the time a step spends on
its trace constant, out of the gantry's watchdog budget.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import logging
import os
import textwrap
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sagabot.evolution.config import ExperimentConfig
from sagabot.evolution.controller.genotype import Genotype, decode
from sagabot.evolution.controller.network import FIRST_HIDDEN, NetworkBatch
from sagabot.evolution.evaluate import network_keys
from sagabot.evolution.replay import UNIT_NAMES
from sagabot.evolution.task import pose_scores
from sagabot.evolution.trial import TRACE_COLUMNS
from sagabot.files.atomic import atomic_path, fsync_directory, write_text
from sagabot.hal.api import Backend
from sagabot.model.render import draw_trajectories

log = logging.getLogger(__name__)

TRANSFER_STEPS = 100
#: The figure: trajectories on the left, their distance over time on the right.
FIGURE_SIZE = (11.0, 5.0)
#: The robot is drawn as an arrow every this many control timesteps.
PLOT_ARROW_EVERY = 5
DPI = 110


@dataclasses.dataclass
class TransferTrace:
    """One robot's run, step by step: grows as the run goes.

    Row t: the sensors read and motors given at step t (from 1), the pose after it and that
    pose's score under the run's fitness.
    """

    unit_names: tuple[str, ...]
    start: np.ndarray
    poses: list[np.ndarray] = dataclasses.field(default_factory=list)
    tactile: list[np.ndarray] = dataclasses.field(default_factory=list)
    photo: list[np.ndarray] = dataclasses.field(default_factory=list)
    motors: list[np.ndarray] = dataclasses.field(default_factory=list)
    activity: list[np.ndarray] = dataclasses.field(default_factory=list)
    scores: list[float] = dataclasses.field(default_factory=list)

    @property
    def steps(self) -> int:
        return len(self.poses)

    @property
    def score(self) -> float:
        """E over the steps run."""
        return float(sum(self.scores))

    def trajectory(self) -> np.ndarray:
        """(steps + 1, 3) the start pose and the pose after each step."""
        return np.stack([self.start, *self.poses])

    def header(self) -> list[str]:
        """The trace CSV's column names."""
        return [*TRACE_COLUMNS, *self.unit_names]

    def row(self, t: int) -> list[object]:
        """Step ``t``'s (from 0) row of the trace CSV."""
        return (
            [t + 1, *(f"{v:.6f}" for v in self.poses[t])]
            + [int(v) for v in self.tactile[t]]
            + [f"{v:.4f}" for v in self.photo[t]]
            + [f"{v:.6f}" for v in self.motors[t]]
            + [f"{self.scores[t]:.6f}"]
            + [f"{v:.6f}" for v in self.activity[t]]
        )


@contextlib.contextmanager
def _appended_csv(
    path: str | os.PathLike[str], header: list[str]
) -> Iterator[Callable[[list[object]], None]]:
    """Create the CSV file ``path`` with ``header`` and yield a function that appends a row.

    Each row goes out in one write, flushed to the operating system before the function returns:
    a process killed at any moment leaves the header and every appended row, and no partial
    row. On every path out the file is fsynced (with its directory entry) and closed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="") as file:
        writer = csv.writer(file, lineterminator="\n")

        def append(row: list[object]) -> None:
            writer.writerow(row)  # one write() of the whole line into the file's buffer
            file.flush()

        try:
            append(header)
            yield append
        finally:
            os.fsync(file.fileno())
            fsync_directory(path.parent)


@dataclasses.dataclass(frozen=True)
class Transfer:
    """What a transfer made."""

    trace: TransferTrace
    score: float
    """E over the steps run."""
    path: Path
    """The trace CSV."""


def run_controller(
    backend: Backend,
    genotype: Genotype,
    config: ExperimentConfig,
    start: np.ndarray,
    steps: int,
    trace_path: str | os.PathLike[str],
    *,
    seed: int = 0,
    wall_height: float | None = None,
    on_step: Callable[[int, TransferTrace], None] | None = None,
) -> Transfer:
    """Run ``genotype``'s controller on ``backend`` (one robot) from ``start`` for ``steps``
    control timesteps, appending each step's row to the trace CSV ``trace_path`` as it ends.

    The network's noise comes from ``seed`` (as a trial's does in evaluation), so the same seed
    gives the same noise on every backend; the scores are E's under ``config.fitness``. On any
    exception the trace so far is kept and the exception propagates (the backend has stopped
    its motors).
    """
    if not (isinstance(steps, int) and not isinstance(steps, bool) and steps >= 1):
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    if backend.n != 1:
        raise ValueError(f"a transfer runs one robot; the backend has {backend.n}")
    eyes, network = decode(genotype)
    nets = NetworkBatch([network], network_keys(np.array([seed])), config.network)
    names = tuple(f"u{u}_{name}" for u, name in enumerate(_unit_names(network.n_units)))
    trace = TransferTrace(unit_names=names, start=np.asarray(start, dtype=np.float64).copy())
    path = Path(trace_path)
    # The header goes out first: a trace file even if the reset fails.
    with _appended_csv(path, trace.header()) as append_row:
        backend.set_eyes([eyes.mount], [eyes.accept])
        backend.reset(trace.start[None], wall_heights=wall_height, seeds=seed)
        for t in range(steps):
            sensors = backend.read()
            command = nets.step(sensors.tactile, sensors.photo)
            backend.drive(command)
            backend.step()
            pose = backend.pose()[0]
            score = float(pose_scores(pose, config.fitness))
            trace.poses.append(pose)
            trace.tactile.append(sensors.tactile[0].copy())
            trace.photo.append(sensors.photo[0].copy())
            trace.motors.append(command[0].copy())
            trace.activity.append(nets.activity[0, : network.n_units].copy())
            trace.scores.append(score)
            append_row(trace.row(t))
            if on_step is not None:
                on_step(t, trace)
    return Transfer(trace, trace.score, path)


def _unit_names(n_units: int) -> list[str]:
    return [*UNIT_NAMES, *(f"H{u}" for u in range(FIRST_HIDDEN, n_units))][:n_units]


def trajectory_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T,) distance between two (T, 3) trajectories' positions over their common length."""
    n = min(len(a), len(b))
    return np.hypot(a[:n, 0] - b[:n, 0], a[:n, 1] - b[:n, 1])


def plot_transfer(
    path: str | os.PathLike[str],
    trajectories: dict[str, np.ndarray],
    *,
    title: str,
    dt: float,
) -> Path:
    """Both trajectories in the arena (left) and, with two, their distance over time (right)."""
    names = list(trajectories)
    figure = Figure(figsize=FIGURE_SIZE if len(names) > 1 else (5.5, 5.0))
    FigureCanvasAgg(figure)
    axes = figure.subplots(1, 2 if len(names) > 1 else 1, squeeze=False)[0]
    draw_trajectories(
        axes[0], [trajectories[k] for k in names], labels=names, every=PLOT_ARROW_EVERY
    )
    axes[0].set_title(textwrap.fill(title, 70), fontsize=9)
    if len(names) > 1:
        distance = trajectory_distance(trajectories[names[0]], trajectories[names[1]])
        ax = axes[1]
        ax.plot(np.arange(len(distance)) * dt, distance, color="black")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"distance {names[0]} to {names[1]} (arena units)")
        ax.set_title(
            f"distance: mean {distance.mean():.2f}, median {np.median(distance):.2f}, "
            f"max {distance.max():.2f}, final {distance[-1]:.2f}",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
    figure.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", dpi=DPI)
    return path


@dataclasses.dataclass(frozen=True)
class TransferReport:
    """What ``transfer`` made: E on the backend (and in the simulator), and the files."""

    score: float
    steps: int
    sim_score: float | None
    distance: np.ndarray | None
    """(steps + 1,) distance between the backend's and the simulator's trajectories."""
    trace: Path
    sim_trace: Path | None
    plot: Path
    summary: Path
    details: dict[str, object]
    """What ``summary`` holds: E, the distances, and a hardware backend's late timesteps and
    watchdog stops."""


def transfer(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str],
    backend: Backend,
    *,
    label: str,
    start: np.ndarray,
    steps: int = TRANSFER_STEPS,
    seed: int = 0,
    wall_height: float | None = None,
    compare: bool = True,
    on_step: Callable[[int, TransferTrace], None] | None = None,
) -> TransferReport:
    """Run the controller of ``source`` (a run directory or genotype JSON) on ``backend`` from
    ``start`` and, with ``compare``, the same in the simulator; write ``out``/trace.csv,
    sim_trace.csv, trajectory.png (both trajectories and their distance over time) and
    transfer.json (E, the distances, and the error if the run failed).

    If the run on ``backend`` fails, the trace, plot and summary of the steps done are still
    written, then the error propagates.
    """
    from sagabot.evolution.replay import load_genotype
    from sagabot.hal.checks import checked_poses
    from sagabot.hal.sim import SimBackend
    from sagabot.model.params import MAX_CENTRE_DISTANCE

    genotype, config = load_genotype(source)
    start = checked_poses("start", np.asarray(start, dtype=np.float64)[None], 1,
                          MAX_CENTRE_DISTANCE)[0]  # fmt: skip
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    trace_path = out / "trace.csv"
    (out / "sim_trace.csv").unlink(missing_ok=True)  # of an earlier run in this folder
    summary: dict[str, object] = {
        "source": str(source), "backend": label, "start": start.tolist(), "seed": seed,
        "steps": steps, "wall_height": wall_height,
    }  # fmt: skip
    made: Transfer | None = None
    partial = TransferTrace((), start)

    def progress(t: int, trace: TransferTrace) -> None:
        nonlocal partial
        partial = trace
        if on_step is not None:
            on_step(t, trace)

    try:
        made = run_controller(
            backend, genotype, config, start, steps, trace_path,
            seed=seed, wall_height=wall_height, on_step=progress,
        )  # fmt: skip
    except BaseException as error:
        reason = "interrupted (Ctrl-C)" if isinstance(error, KeyboardInterrupt) else str(error)
        summary.update(steps_done=partial.steps, error=f"{type(error).__name__}: {reason}")
        if partial.steps:
            summary["score"] = partial.score
        trajectories = {label: partial.trajectory()}
        title = f"{label}: stopped after {partial.steps} steps: {str(error)[:70]}"
        plot_transfer(out / "trajectory.png", trajectories, title=title, dt=backend.control_dt)
        write_text(out / "transfer.json", _json(summary))
        if trace_path.is_file():
            log.error("stopped after %d steps; trace kept in %s", partial.steps, trace_path)
        raise
    trajectories = {label: made.trace.trajectory()}
    summary.update(steps_done=made.trace.steps, score=made.score)
    # Hardware backends count control timesteps that ran late, watchdog stops, status polls
    # near a timestep's end that found the head stopped, and how far it lagged the command.
    for key in ("overruns", "watchdog_trips", "refused_jogs", "lead_polls", "dry_polls",
                "pose_lag"):  # fmt: skip
        if hasattr(backend, key):
            summary[key] = getattr(backend, key)
    sim_score = distance = sim_path = None
    if compare:
        with SimBackend(1) as sim:
            height = wall_height if wall_height is not None else config.trials.wall_height
            sim_made = run_controller(
                sim, genotype, config, start, steps, out / "sim_trace.csv",
                seed=seed, wall_height=height,
            )  # fmt: skip
        sim_score, sim_path = sim_made.score, sim_made.path
        trajectories["sim"] = sim_made.trace.trajectory()
        distance = trajectory_distance(trajectories[label], trajectories["sim"])
        summary.update(
            sim_score=sim_score,
            distance={"mean": float(distance.mean()), "median": float(np.median(distance)),
                      "max": float(distance.max()), "final": float(distance[-1])},
        )  # fmt: skip
    title = f"{label}: E = {made.score:.1f}" + (
        f"; sim: E = {sim_score:.1f}" if sim_score is not None else ""
    )
    plot = plot_transfer(out / "trajectory.png", trajectories, title=title, dt=backend.control_dt)
    path = write_text(out / "transfer.json", _json(summary))
    return TransferReport(made.score, made.trace.steps, sim_score, distance, made.path, sim_path,
                          plot, path, summary)  # fmt: skip


def _json(data: dict[str, object]) -> str:
    return json.dumps(data, indent=2) + "\n"
