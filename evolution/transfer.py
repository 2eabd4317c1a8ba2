"""Taking an evolved controller to another backend (the gantry) and comparing it with the
simulator: the same controller, from the same start pose, with the same network noise.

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
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from sagabot.evolution.controller.batch import from_networks
from sagabot.evolution.figures import plot_transfer, trajectory_distance
from sagabot.evolution.source import Saved, load_controller
from sagabot.evolution.task import Task, TrialDraws, check_start
from sagabot.evolution.trial import (
    EachStep,
    Step,
    TraceRecorder,
    TraceRows,
    TrialTrace,
    run_trial,
    trace_header,
)
from sagabot.files.atomic import fsync_directory, write_text
from sagabot.hal.api import Backend
from sagabot.hal.sim import SimBackend

log = logging.getLogger(__name__)

TRANSFER_STEPS = 100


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

    trace: TrialTrace
    score: float
    """E over the steps run."""
    path: Path
    """The trace CSV."""


def run_controller(
    backend: Backend,
    saved: Saved,
    start: np.ndarray,
    steps: int,
    trace_path: str | os.PathLike[str],
    *,
    seed: int = 0,
    wall_height: float | None = None,
    on_step: Callable[[Step], None] | None = None,
    recorder: TraceRecorder | None = None,
) -> Transfer:
    """Run the ``saved`` controller on ``backend`` (one robot) from ``start`` for ``steps``
    control timesteps, appending each step's row to the trace CSV ``trace_path`` as it ends.

    The network's noise comes from ``seed`` (as a trial's does in evaluation), so the same seed
    gives the same noise on every backend; the scores are E's under its run's ``[fitness]``. On any
    exception the trace so far is kept (in the file, and in ``recorder`` if given) and the
    exception propagates (the backend has stopped its motors).
    """
    if not (isinstance(steps, int) and not isinstance(steps, bool) and steps >= 1):
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    if backend.n != 1:
        raise ValueError(f"a transfer runs one robot; the backend has {backend.n}")
    config = saved.config
    trials = dataclasses.replace(config.trials, trials=1, steps=steps)
    task = Task(trials, config.fitness, config.world.params())
    draws = TrialDraws.single(start, wall_height, seed)
    controller = from_networks([saved.eyes], [saved.network], draws.network_keys(), config.network)
    path = Path(trace_path)
    # The header goes out first: a trace file even if the reset fails.
    with _appended_csv(path, trace_header(controller.unit_names)) as append_row:
        observers = [TraceRows(append_row)]
        if recorder is not None:
            observers.insert(0, recorder)
        if on_step is not None:
            observers.append(EachStep(on_step))
        trace = run_trial(backend, controller, task, draws, observers=observers)
    return Transfer(trace, float(trace.score[0]), path)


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
    trajectories: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    """(steps + 1, 3) x, y, heading on the backend (by its label) and in the simulator ("sim")."""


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
    on_step: Callable[[Step], None] | None = None,
) -> TransferReport:
    """Run the controller of ``source`` (a run directory or genotype JSON) on ``backend`` from
    ``start`` and, with ``compare``, the same in the simulator; write ``out``/trace.csv,
    sim_trace.csv, trajectory.png (both trajectories and their distance over time) and
    transfer.json (E, the distances, and the error if the run failed).

    If the run on ``backend`` fails, the trace, plot and summary of the steps done are still
    written, then the error propagates.
    """
    saved = load_controller(source)
    config = saved.config
    start = check_start(start)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    trace_path = out / "trace.csv"
    (out / "sim_trace.csv").unlink(missing_ok=True)  # of an earlier run in this folder
    summary: dict[str, object] = {
        "source": str(source),
        "backend": label,
        "start": start.tolist(),
        "seed": seed,
        "steps": steps,
        "wall_height": wall_height,
    }
    recorder = TraceRecorder()
    try:
        made = run_controller(
            backend,
            saved,
            start,
            steps,
            trace_path,
            seed=seed,
            wall_height=wall_height,
            on_step=on_step,
            recorder=recorder,
        )
    except BaseException as error:
        reason = "interrupted (Ctrl-C)" if isinstance(error, KeyboardInterrupt) else str(error)
        partial = recorder.trace()
        summary.update(steps_done=partial.steps, error=f"{type(error).__name__}: {reason}")
        summary.update(_hardware(backend))
        if partial.steps:
            summary["score"] = float(partial.score[0])
        trajectory = partial.trajectory() if partial.steps else start[None]
        title = f"{label}: stopped after {partial.steps} steps: {str(error)[:70]}"
        plot_transfer(
            out / "trajectory.png", {label: trajectory}, title=title, dt=backend.control_dt
        )
        write_text(out / "transfer.json", _json(summary))
        if trace_path.is_file():
            log.error("stopped after %d steps; trace kept in %s", partial.steps, trace_path)
        raise
    trajectories = {label: made.trace.trajectory()}
    summary.update(steps_done=made.trace.steps, score=made.score)
    summary.update(_hardware(backend))
    sim_score = distance = sim_path = None
    if compare:
        with SimBackend(1, config=config.world.params()) as sim:
            height = wall_height if wall_height is not None else config.trials.wall_height
            sim_made = run_controller(
                sim,
                saved,
                start,
                steps,
                out / "sim_trace.csv",
                seed=seed,
                wall_height=height,
            )
        sim_score, sim_path = sim_made.score, sim_made.path
        trajectories["sim"] = sim_made.trace.trajectory()
        distance = trajectory_distance(trajectories[label], trajectories["sim"])
        summary.update(
            sim_score=sim_score,
            distance={
                "mean": float(distance.mean()),
                "median": float(np.median(distance)),
                "max": float(distance.max()),
                "final": float(distance[-1]),
            },
        )
    title = f"{label}: E = {made.score:.1f}" + (
        f"; sim: E = {sim_score:.1f}" if sim_score is not None else ""
    )
    plot = plot_transfer(out / "trajectory.png", trajectories, title=title, dt=backend.control_dt)
    path = write_text(out / "transfer.json", _json(summary))
    return TransferReport(
        score=made.score,
        steps=made.trace.steps,
        sim_score=sim_score,
        distance=distance,
        trace=made.path,
        sim_trace=sim_path,
        plot=plot,
        summary=path,
        details=summary,
        trajectories=trajectories,
    )


def _hardware(backend: Backend) -> dict[str, object]:
    """What a hardware backend counts (its ``stats``: late timesteps, watchdog stops and their
    times, skipped reports, refused jogs, the pose lag), as plain data; nothing for the
    simulator."""
    stats = getattr(backend, "stats", None)
    return stats.to_dict() if hasattr(stats, "to_dict") else {}


def _json(data: dict[str, object]) -> str:
    return json.dumps(data, indent=2) + "\n"
