"""The transfer's trace CSV: appended a row per step, every completed step kept whatever stops
the run (an error, a failed reset, SIGKILL), scored with the run's fitness."""

import contextlib
import csv
import dataclasses
import io
import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from sagabot.evolution.source import load_controller
from sagabot.evolution.task import FitnessParams
from sagabot.evolution.transfer import run_controller
from sagabot.evolution.trial import TRACE_COLUMNS
from sagabot.hal.api import HalError
from sagabot.hal.sim import SimBackend

ROOT = Path(__file__).resolve().parent.parent
EVOLVED = ROOT / "examples" / "evolved"
START = np.array([15.0, 3.0, 2.0])
#: A sagabot that has not printed this far in this many seconds is hung: kill it, fail the test.
HUNG_AFTER = 120.0


def _data_rows(text):
    """The header and the data rows of a trace CSV's text."""
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], rows[1:]


def _open_paths():
    """The paths of this process's open file descriptors."""
    paths = []
    for fd in os.listdir("/proc/self/fd"):
        with contextlib.suppress(OSError):  # the descriptor listdir used, closed by now
            paths.append(os.readlink(f"/proc/self/fd/{fd}"))
    return paths


def test_a_killed_transfer_keeps_every_completed_step_and_no_partial_row(tmp_path):
    out = tmp_path / "out"
    argv = ["transfer", str(EVOLVED), "--backend", "sim", "--start", "15,3,2"]
    argv += ["--steps", "100000", "--out", str(out)]  # far more than it runs before the kill
    printed, seen = [], 0
    with subprocess.Popen(
        [sys.executable, "-m", "sagabot.cli", *argv],
        cwd=ROOT,
        env={**os.environ, "MUJOCO_GL": "egl"},
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    ) as run:
        guard = threading.Timer(HUNG_AFTER, run.kill)
        guard.start()
        try:
            # It prints "step N" every 10 steps, after step N's row is in the trace.
            for line in run.stdout:
                printed.append(line)
                if match := re.match(r"\s*step\s+(\d+):", line):
                    seen = int(match[1])
                    if seen >= 30:
                        run.send_signal(signal.SIGKILL)
                        break
        finally:
            guard.cancel()
            if run.poll() is None:
                run.kill()
    assert seen >= 30, "".join(printed)
    assert run.returncode == -signal.SIGKILL
    text = (out / "trace.csv").read_text()
    assert text.endswith("\n"), "a partial last row"
    header, rows = _data_rows(text)
    assert header[: len(TRACE_COLUMNS)] == list(TRACE_COLUMNS)
    assert len(rows) >= seen
    assert [int(row[0]) for row in rows] == list(range(1, len(rows) + 1))
    for row in rows:
        assert len(row) == len(header)
        assert all(np.isfinite(float(value)) for value in row)


@pytest.fixture
def evolved():
    return load_controller(EVOLVED)


@pytest.fixture
def synced(monkeypatch):
    """The paths of the files fsynced while the test runs, in order."""
    paths = []
    real_fsync = os.fsync

    def fsync(fd):
        paths.append(os.readlink(f"/proc/self/fd/{fd}"))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    return paths


def test_the_trace_grows_in_place_a_row_per_step_and_is_fsynced_at_the_end(
    evolved, tmp_path, synced
):
    """Not a rewrite per step (the same file all along, its rows there as each step ends), and
    one fsync of the trace whatever the number of steps."""
    saved = evolved
    path = tmp_path.resolve() / "trace.csv"
    seen = []

    def on_step(_step):
        _, rows = _data_rows(path.read_text())
        seen.append((path.stat().st_ino, len(rows), int(rows[-1][0])))

    with SimBackend(1) as robot:
        made = run_controller(robot, saved, START, 12, path, on_step=on_step)
    inode = path.stat().st_ino
    assert seen == [(inode, t, t) for t in range(1, 13)]
    assert synced.count(str(path)) == 1
    assert str(path) not in _open_paths()
    _, rows = _data_rows(path.read_text())
    assert len(rows) == made.trace.steps == 12


class _FailingSim(SimBackend):
    """One simulated robot whose step ``fail_at`` (from 0), or whose reset, raises HalError."""

    def __init__(self, *, fail_at=None, fail_reset=False):
        super().__init__(1)
        self.fail_at, self.fail_reset, self.steps = fail_at, fail_reset, 0

    def reset(self, *args, **kwargs):
        if self.fail_reset:
            raise HalError("the reset failed")
        super().reset(*args, **kwargs)

    def step(self):
        if self.steps == self.fail_at:
            raise HalError("the device failed")
        self.steps += 1
        super().step()


@pytest.mark.parametrize(
    ("backend", "rows_kept"),
    [({"fail_at": 7}, 7), ({"fail_reset": True}, 0)],
    ids=["step fails", "reset fails"],
)
def test_a_failed_run_leaves_its_trace_synced_closed_and_whole(
    evolved, tmp_path, synced, backend, rows_kept
):
    saved = evolved
    path = tmp_path.resolve() / "trace.csv"
    with _FailingSim(**backend) as robot, pytest.raises(HalError, match="failed"):
        run_controller(robot, saved, START, 20, path)
    assert str(path) in synced
    assert str(path) not in _open_paths()
    text = path.read_text()
    assert text.endswith("\n")
    header, rows = _data_rows(text)
    assert header[: len(TRACE_COLUMNS)] == list(TRACE_COLUMNS)  # even when the reset failed
    assert [int(row[0]) for row in rows] == list(range(1, rows_kept + 1))


def test_the_trace_and_its_score_follow_the_runs_fitness(evolved, tmp_path):
    """A run with ``[fitness] s = 4``: each row's score is exp(-4 (r / 18)^2) of its pose."""
    saved = evolved
    saved = dataclasses.replace(
        saved, config=dataclasses.replace(saved.config, fitness=FitnessParams(s=4.0))
    )
    with SimBackend(1) as robot:
        made = run_controller(robot, saved, START, 30, tmp_path / "trace.csv")
    poses = made.trace.trajectory()[1:]
    expected = np.exp(-4.0 * (np.hypot(poses[:, 0], poses[:, 1]) / 18.0) ** 2)
    assert made.score == pytest.approx(expected.sum(), rel=1e-12)
    header, rows = _data_rows(made.path.read_text())
    column = header.index("score")
    np.testing.assert_allclose([float(row[column]) for row in rows], expected, atol=1e-6)
    x, y = header.index("x"), header.index("y")
    from_rows = [np.exp(-4.0 * (np.hypot(float(r[x]), float(r[y])) / 18.0) ** 2) for r in rows]
    np.testing.assert_allclose([float(row[column]) for row in rows], from_rows, atol=2e-6)
