"""The one trial loop: a controller of N robots on any HAL backend, step by step, watched by
observers; and the one trace format.

Evaluation, ``sagabot trial``, replay and transfer all run ``run_trial``. Each control
timestep: read the sensors, let the observers see them (a video frame is recorded here), drive
with the controller's commands, step, read the pose and score it under the task. The robots may
run in groups, pipelined: while one group's physics steps on a thread of its own (MuJoCo
releases the GIL), the next group reads its sensors and its controller acts; each robot's
trial is the same, bit for bit, for any number of groups. The
``TraceRecorder`` observer keeps everything (poses, sensors, motors, scores and, for an
evolved controller, every unit's activity) as a ``TrialTrace``; its CSV form
(``TRACE_COLUMNS`` plus one column per unit) is the same wherever a trace is written.
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import io
import itertools
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from sagabot.evolution.controller.batch import Controller
from sagabot.evolution.task import Task, TrialDraws
from sagabot.files.atomic import write_text
from sagabot.hal.api import TACTILE_ORDER, Backend, Sensors

if TYPE_CHECKING:
    from sagabot.model.render import TrialRecorder

#: The trace CSV's columns before the units' activity (``u{index}_{name}``, one per unit).
TRACE_COLUMNS = (
    ("t", "x", "y", "heading")
    + TACTILE_ORDER
    + ("photo_left", "photo_right", "motor_left", "motor_right", "score")
)


@dataclasses.dataclass(frozen=True)
class Step:
    """What happened in control timestep ``t`` (from 0) of N robots."""

    t: int
    sensors: Sensors
    """Read before the step."""
    motors: np.ndarray
    """(N, 2) the commands the controller gave on those sensors."""
    pose: np.ndarray
    """(N, 3) the pose after the step."""
    scores: np.ndarray
    """(N,) that pose's score under the task (E is their sum over the trial)."""
    activity: np.ndarray | None
    """(N, U) every unit's activity after the step (an evolved controller), else None."""


class Observer:
    """Watches a trial; override what it needs. Called in this order: ``started`` after the
    reset, then per timestep ``sensed`` (before the controller acts) and ``stepped``, then
    ``ended`` once the last step is done (not when the trial fails).

    With the robots in groups (``run_trial``'s ``groups``), ``sensed`` comes once the last
    group has read its sensors, the groups before it having acted already, and ``stepped`` once
    every group has stepped; an observer that reads the backend itself (``live``) has the
    trial run its robots as one group.
    """

    #: Whether it reads the backend during the trial (a video frame of the state at ``sensed``).
    live = False

    def started(self, start: np.ndarray, controller: Controller, backend: Backend) -> None:
        """The robots rest at ``start`` (N, 3)."""

    def sensed(self, t: int, sensors: Sensors) -> None:
        """The sensors of timestep ``t`` were read."""

    def stepped(self, step: Step) -> None:
        """Timestep ``step.t`` is done."""

    def ended(self) -> None:
        """The trial is over."""


@dataclasses.dataclass(frozen=True)
class TrialTrace:
    """What happened in one trial of N robots over T control timesteps.

    Attributes:
      poses: (T + 1, N, 3) x, y, heading before the first step and after each.
      tactile: (T, N, 6) and photo: (T, N, 2): the sensors read at each step.
      motors: (T, N, 2): the wheel commands the controller gave.
      scores: (T, N): the score of the pose after each step under the task; E is their sum.
      activity: (T, N, U) every unit's activity after each step, or None.
      unit_names: the U units' names (``network.unit_names``).
    """

    poses: np.ndarray
    tactile: np.ndarray
    photo: np.ndarray
    motors: np.ndarray
    scores: np.ndarray
    activity: np.ndarray | None = None
    unit_names: tuple[str, ...] = ()

    @property
    def steps(self) -> int:
        """Control timesteps run."""
        return self.motors.shape[0]

    @property
    def score(self) -> np.ndarray:
        """(N,) the paper's E of each robot's trial (over the steps run)."""
        return self.scores.sum(axis=0)

    def trajectory(self, robot: int = 0) -> np.ndarray:
        """(steps + 1, 3) robot ``robot``'s start pose and its pose after each step."""
        return self.poses[:, robot]

    def header(self) -> list[str]:
        """The trace CSV's column names."""
        return trace_header(self.unit_names)

    def row(self, t: int, robot: int = 0) -> list[object]:
        """Step ``t``'s (from 0) row of robot ``robot``'s trace CSV (``trace_row``)."""
        activity = None if self.activity is None else self.activity[t, robot]
        return trace_row(
            t,
            self.poses[t + 1, robot],
            self.tactile[t, robot],
            self.photo[t, robot],
            self.motors[t, robot],
            self.scores[t, robot],
            activity,
        )


def trace_header(unit_names: Sequence[str]) -> list[str]:
    """The trace CSV's column names: TRACE_COLUMNS, then ``u{index}_{name}`` for each unit."""
    return [*TRACE_COLUMNS, *(f"u{u}_{name}" for u, name in enumerate(unit_names))]


def trace_row(
    t: int,
    pose: np.ndarray,
    tactile: np.ndarray,
    photo: np.ndarray,
    motors: np.ndarray,
    score: float,
    activity: np.ndarray | None,
) -> list[object]:
    """One robot's row of step ``t`` (from 0) of the trace CSV: the sensors read and the motors
    given at step t, the pose after it and its score, and the units' activity."""
    x, y, heading = pose
    return (
        [t + 1, f"{x:.6f}", f"{y:.6f}", f"{heading:.6f}"]
        + [int(v) for v in tactile]
        + [f"{v:.4f}" for v in photo]
        + [f"{v:.6f}" for v in motors]
        + [f"{score:.6f}"]
        + [f"{v:.6f}" for v in (() if activity is None else activity)]
    )


class TraceRecorder(Observer):
    """Keeps every step of the trial: ``trace`` is the trace so far (also of a trial that
    failed part-way).

    Args:
      activity: record every unit's activity (an evolved controller's); off in evaluation,
        which needs only the scores.
    """

    def __init__(self, *, activity: bool = True) -> None:
        self._want_activity = activity
        self._names: tuple[str, ...] = ()
        self._poses: list[np.ndarray] = []
        self._tactile: list[np.ndarray] = []
        self._photo: list[np.ndarray] = []
        self._motors: list[np.ndarray] = []
        self._scores: list[np.ndarray] = []
        self._activity: list[np.ndarray] = []

    def started(self, start: np.ndarray, controller: Controller, backend: Backend) -> None:
        self._poses = [np.array(start, dtype=np.float64)]
        self._names = controller.unit_names if self._want_activity else ()

    def stepped(self, step: Step) -> None:
        self._poses.append(step.pose)
        self._tactile.append(step.sensors.tactile)
        self._photo.append(step.sensors.photo)
        self._motors.append(np.asarray(step.motors, dtype=np.float64))
        self._scores.append(step.scores)
        if self._names and step.activity is not None:
            self._activity.append(step.activity)

    @property
    def steps(self) -> int:
        """Control timesteps recorded."""
        return len(self._motors)

    def trace(self) -> TrialTrace:
        """The trace of the steps recorded so far."""
        n = self._poses[0].shape[0] if self._poses else 0
        units = len(self._names)

        def stack(values: list[np.ndarray], *shape: int) -> np.ndarray:
            return np.stack(values) if values else np.zeros((0, n, *shape))

        return TrialTrace(
            poses=stack(self._poses, 3),
            tactile=stack(self._tactile, len(TACTILE_ORDER)),
            photo=stack(self._photo, 2),
            motors=stack(self._motors, 2),
            scores=stack(self._scores),
            activity=stack(self._activity, units) if units else None,
            unit_names=self._names,
        )


class Progress(Observer):
    """Calls ``report(t, steps)`` before each timestep."""

    def __init__(self, report: Callable[[int, int], None], steps: int) -> None:
        self._report = report
        self._steps = steps

    def sensed(self, t: int, sensors: Sensors) -> None:
        self._report(t, self._steps)


class VideoFrames(Observer):
    """Records robot ``robot``'s full state at every timestep (and after the last), to render
    the trial's video afterwards (``sagabot.model.render.write_trial_video``): on a simulated
    backend only, which can offer its state (``SimBackend.recorder``)."""

    live = True

    def __init__(self, robot: int = 0) -> None:
        self.robot = robot
        self.recorder: TrialRecorder | None = None

    def started(self, start: np.ndarray, controller: Controller, backend: Backend) -> None:
        recorder = getattr(backend, "recorder", None)
        if recorder is None:
            raise ValueError(f"{type(backend).__name__} records no video (a simulation does)")
        self.recorder = recorder(self.robot)

    def sensed(self, t: int, sensors: Sensors) -> None:
        self.recorder.record(photo=sensors.photo[self.robot])

    def ended(self) -> None:
        self.recorder.record()


class TraceRows(Observer):
    """Hands robot ``robot``'s trace CSV row of each step to ``write`` as the step ends."""

    def __init__(self, write: Callable[[list[object]], None], robot: int = 0) -> None:
        self._write = write
        self.robot = robot

    def stepped(self, step: Step) -> None:
        r = self.robot
        activity = None if step.activity is None else step.activity[r]
        self._write(
            trace_row(
                step.t,
                step.pose[r],
                step.sensors.tactile[r],
                step.sensors.photo[r],
                step.motors[r],
                step.scores[r],
                activity,
            )
        )


class EachStep(Observer):
    """Calls ``call(step)`` as each step ends."""

    def __init__(self, call: Callable[[Step], None]) -> None:
        self._call = call

    def stepped(self, step: Step) -> None:
        self._call(step)


def drive_open_loop(backend: Backend, commands: np.ndarray) -> None:
    """Drive and step the backend's robots through (T, N, 2) motor commands, reading nothing:
    the physics of a trial that gave those commands, which does not depend on the sensing."""
    for command in commands:
        backend.drive(command)
        backend.step()


def run_trial(
    backend: Backend,
    controller: Controller,
    task: Task,
    draws: TrialDraws,
    *,
    observers: Sequence[Observer] = (),
    activity: bool = True,
    groups: int = 1,
) -> TrialTrace:
    """Run one trial of ``task.steps`` control timesteps of the backend's N robots.

    The robots get the controller's eyes, then rest at the draws' start poses, in their wall
    heights, with their noise seeds (``draws`` holds N = P x T trials). On any exception the
    backend has stopped its motors and the exception propagates; the observers keep what they
    saw (a ``TraceRecorder`` the steps done).

    Args:
      backend: the N robots.
      controller: their controller.
      task: the trial length and the score of a pose.
      draws: each robot's start pose, wall height and noise seed.
      observers: watch every step (video frames, a trace file, progress).
      activity: whether the returned trace holds the units' activity.
      groups: run the robots in this many groups of consecutive robots, each group's step
        running in the background while the next group senses and acts; the trial is the same
        for any number. One group where the backend or the controller cannot be split
        (``Backend.part``, ``Controller.part``) or an observer is ``live``.

    Returns:
      The trace of the trial.
    """
    n = draws.seeds.size
    if n != backend.n:
        raise ValueError(f"draws for {n} trials but the backend has {backend.n} robots")
    if isinstance(groups, bool) or not isinstance(groups, int) or groups < 1:
        raise ValueError(f"groups must be an integer >= 1, got {groups!r}")
    recorder = TraceRecorder(activity=activity)
    watchers = (recorder, *observers)
    if controller.eyes is not None:
        backend.set_eyes(*controller.eyes)
    heights = None if draws.wall_heights is None else draws.wall_heights.reshape(n)
    backend.reset(draws.poses.reshape(n, 3), wall_heights=heights, seeds=draws.seeds.reshape(n))
    if controller.networks is not None:
        controller.networks.reset()
    start = backend.pose()
    for watcher in watchers:
        watcher.started(start, controller, backend)
    lanes = _lanes(backend, controller, groups, watchers)
    last = len(lanes) - 1
    timesteps: dict[int, _Timestep] = {}
    with _Stepper(background=len(lanes) > 1) as stepper:

        def land(lane: int, t: int) -> None:
            """Lane ``lane``'s step of timestep ``t`` is done: its pose; the observers see the
            timestep once the last lane's is."""
            stepper.wait(lane)
            done = timesteps[t]
            done.poses.append(lanes[lane].robots.pose())
            if lane == last:
                del timesteps[t]
                pose = _joined(done.poses)
                activity = None if any(a is None for a in done.activity) else done.activity
                step = Step(
                    t,
                    done.sensors,
                    _joined(done.motors),
                    pose,
                    task.pose_scores(pose),
                    None if activity is None else _joined(activity),
                )
                for watcher in watchers:
                    watcher.stepped(step)

        for t in range(task.steps):
            now = timesteps[t] = _Timestep()
            for lane, (robots, acting) in enumerate(lanes):
                if t:
                    land(lane, t - 1)
                sensors = robots.read()
                now.readings.append(sensors)
                if lane == last:
                    now.sensors = _joined_sensors(now.readings)
                    for watcher in watchers:
                        watcher.sensed(t, now.sensors)
                motors = acting(sensors)
                now.motors.append(motors)
                now.activity.append(acting.activity())
                robots.drive(motors)
                stepper.start(lane, robots)
        for lane in range(len(lanes)):
            land(lane, task.steps - 1)
    for watcher in watchers:
        watcher.ended()
    return recorder.trace()


class _Lane(NamedTuple):
    """A group of the trial's robots: its part of the backend and of the controller."""

    robots: Backend
    controller: Controller


@dataclasses.dataclass
class _Timestep:
    """What the lanes did in one timestep, lane by lane, until every lane has stepped."""

    readings: list[Sensors] = dataclasses.field(default_factory=list)
    sensors: Sensors | None = None
    motors: list[np.ndarray] = dataclasses.field(default_factory=list)
    activity: list[np.ndarray | None] = dataclasses.field(default_factory=list)
    poses: list[np.ndarray] = dataclasses.field(default_factory=list)


def _lanes(
    backend: Backend, controller: Controller, groups: int, watchers: Sequence[Observer]
) -> list[_Lane]:
    """The robots in ``groups`` lanes of consecutive robots, as even as can be; one lane, the
    whole backend and controller, where they cannot be split or a watcher is live."""
    k = min(groups, backend.n)
    if k == 1 or any(watcher.live for watcher in watchers):
        return [_Lane(backend, controller)]
    bounds = list(itertools.pairwise(np.linspace(0, backend.n, k + 1).round().astype(int)))
    parts = [backend.part(int(a), int(b)) for a, b in bounds]
    if any(part is None for part in parts):
        return [_Lane(backend, controller)]
    acting = [controller.part(int(a), int(b)) for a, b in bounds]
    if any(part is None for part in acting):
        return [_Lane(backend, controller)]
    return [_Lane(r, c) for r, c in zip(parts, acting, strict=True)]


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    """The lanes' rows as one array (one lane's as it is)."""
    return parts[0] if len(parts) == 1 else np.concatenate([np.asarray(p) for p in parts])


def _joined_sensors(parts: list[Sensors]) -> Sensors:
    """The lanes' readings as one (one lane's as it is)."""
    if len(parts) == 1:
        return parts[0]
    return Sensors(
        tactile=_joined([p.tactile for p in parts]), photo=_joined([p.photo for p in parts])
    )


class _Stepper:
    """Steps the lanes' robots: on a thread of its own, one lane after another in the order
    started, while the caller goes on (``background``); or there and then. After a failed step
    it steps no more, and leaving the ``with`` block waits for the step under way."""

    def __init__(self, *, background: bool) -> None:
        self._pool = (
            concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="sagabot-step")
            if background
            else None
        )
        self._stepping: dict[int, concurrent.futures.Future[None]] = {}
        self._failed = False

    def __enter__(self) -> _Stepper:
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def start(self, lane: int, robots: Backend) -> None:
        """Step lane ``lane``'s robots."""
        if self._pool is None:
            robots.step()
        else:
            self._stepping[lane] = self._pool.submit(self._step, robots)

    def wait(self, lane: int) -> None:
        """Wait until lane ``lane``'s step is done; raise what it raised."""
        stepping = self._stepping.pop(lane, None)
        if stepping is not None:
            stepping.result()

    def _step(self, robots: Backend) -> None:
        if self._failed:
            raise RuntimeError("not stepped: another group's step failed first")
        try:
            robots.step()
        except BaseException:
            self._failed = True
            raise


def write_trace_csv(path: str | os.PathLike[str], trace: TrialTrace, robot: int = 0) -> Path:
    """Write one robot's trace as CSV (``TrialTrace.header``, one row per timestep),
    atomically."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(trace.header())
    for t in range(trace.steps):
        writer.writerow(trace.row(t, robot))
    return write_text(path, out.getvalue())
