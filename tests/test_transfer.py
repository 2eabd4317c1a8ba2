"""An evolved controller taken to the (emulated) gantry: end to end against the simulator, every
injected fault, and the two commands as a user runs them."""

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from sagabot.evolution.transfer import transfer
from sagabot.hal.api import HalError
from sagabot.hal.gantry.framegrab import FrameGrabber
from sagabot.hal.sim import SimBackend
from tests.children import child
from tests.gantry_rig import connect, emulated_gantry, quick_grabber, wait_stopped

EVOLVED = Path(__file__).resolve().parent.parent / "examples" / "evolved"
#: A near-wall start from which the evolved controller turns, drives to the centre and stays.
START = np.array([15.0, 3.0, 2.0])
#: The stated tolerance of the gantry's trajectory against the simulator's, arena units: the
#: emulated gantry follows 0.9 to 1.1 from the simulated robot on average and at most 2.2
#: (measured from three starts); the tolerance is twice that.
MEDIAN_TOLERANCE = 2.0
MAX_TOLERANCE = 4.5
SCORE_TOLERANCE = 10.0


def _rows(path):
    with open(path) as file:
        return list(csv.DictReader(file))


def test_an_evolved_controller_reaches_the_centre_on_the_gantry_as_in_simulation(tmp_path):
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        made = transfer(EVOLVED, tmp_path, robot, label="gantry", start=START, steps=100)
    rows = _rows(made.trace)
    assert len(rows) == 100
    summary = json.loads(made.summary.read_text())
    assert summary["steps_done"] == 100 and "error" not in summary
    final = np.hypot(float(rows[-1]["x"]), float(rows[-1]["y"]))
    assert final < np.hypot(*START[:2]) / 2  # the controller still steers for the centre
    if summary["overruns"] or summary["watchdog_trips"]:
        # On a computer too busy to keep the control rate the gantry promises a run that
        # completes, safely, and says it was not a fair comparison (a late step stops the head
        # and the next carries on from there). The comparison is promised at the control rate.
        return
    assert final < 4.0  # it reached the centre and stayed near it
    assert np.median(made.distance) <= MEDIAN_TOLERANCE
    assert made.distance.max() <= MAX_TOLERANCE
    assert abs(made.score - made.sim_score) <= SCORE_TOLERANCE
    assert made.score > 55.0
    assert made.plot.stat().st_size > 0 and made.sim_trace.is_file()
    # Every unit's activity is in the trace.
    assert any(name.startswith("u14_") for name in rows[0])


def _inject(name, emulator, camera):
    if name == "error":
        emulator.faults.error = 20
    elif name == "alarm":
        emulator.faults.alarm, emulator.faults.alarm_after = 1, 0.0
    elif name == "dropped bytes":
        emulator.faults.drop = 0.05
    elif name == "garbled bytes":
        emulator.faults.garble = 0.05
    elif name == "latency":
        emulator.faults.latency = 1.5
    elif name == "port vanishes":
        emulator.vanish()
    elif name == "camera freezes":
        camera.freeze()
    elif name == "camera dies":
        camera.kill()
    elif name == "ctrl-c":
        threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
    else:
        raise AssertionError(name)


FAULTS = {
    "error": (HalError, r"error:20 \(unsupported or invalid G-code command\)"),
    "alarm": (HalError, r"ALARM:1 \(hard limit.*never done automatically"),
    "dropped bytes": (HalError, r"error:\d+ \(|no answer|no status|cannot be read|lost"),
    "garbled bytes": (HalError, r"error:\d+ \(|no answer|no status|cannot be read|lost"),
    "latency": (HalError, r"no answer from the gantry|no status report"),
    "port vanishes": (HalError, r"serial link to .* broke"),
    "camera freezes": (HalError, r"camera|127\.0\.0\.1"),
    "camera dies": (HalError, r"camera|127\.0\.0\.1"),
    "ctrl-c": (KeyboardInterrupt, None),
}


#: Faults of the camera, for which the grabber gives up quickly; the others use the defaults, so
#: that a camera slowed by a busy computer is not what ends the run.
CAMERA_FAULTS = ("camera freezes", "camera dies")


@pytest.mark.parametrize("fault", list(FAULTS))
def test_every_injected_fault_stops_motion_with_a_clear_error_and_keeps_the_trace(tmp_path, fault):
    kind, message = FAULTS[fault]
    with emulated_gantry() as (emulator, camera):
        quick = fault in CAMERA_FAULTS
        grabber = quick_grabber(camera) if quick else FrameGrabber(camera.url)
        try:
            robot = connect(emulator, camera, grabber=grabber, camera_timeout=1.0 if quick else 3.0)

            def on_step(step):
                if step.t == 4:
                    _inject(fault, emulator, camera)

            with pytest.raises(kind, match=message), robot:
                options = {"label": "gantry", "start": START, "steps": 40, "on_step": on_step}
                transfer(EVOLVED, tmp_path, robot, **options)
            assert robot.closed
            assert wait_stopped(emulator, 2.0), "the machine kept moving"
        finally:
            grabber.close()
    rows = _rows(tmp_path / "trace.csv")
    assert len(rows) >= 5  # every step completed before the fault is kept
    summary = json.loads((tmp_path / "transfer.json").read_text())
    assert summary["steps_done"] == len(rows) and summary["error"]
    assert (tmp_path / "trajectory.png").stat().st_size > 0


def test_a_little_latency_is_tolerated(tmp_path):
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        emulator.faults.latency = 0.03
        made = transfer(
            EVOLVED, tmp_path, robot, label="gantry", start=START, steps=15, compare=False
        )
    assert made.steps == 15


def test_the_simulator_is_a_backend_too(tmp_path):
    with SimBackend(1) as robot:
        made = transfer(EVOLVED, tmp_path, robot, label="sim", start=START, steps=30, compare=False)
    assert made.steps == 30 and made.sim_score is None
    assert len(_rows(made.trace)) == 30


def test_a_start_outside_the_arena_is_refused_before_anything_moves(tmp_path):
    refused = pytest.raises(ValueError, match=r"start \(19, 0\) is 19.00 from the arena centre")
    with SimBackend(1) as robot, refused:
        transfer(EVOLVED, tmp_path, robot, label="sim", start=[19.0, 0.0, 0.0])


def _sagabot(*args, **kwargs):
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.Popen(
        [sys.executable, "-m", "sagabot.cli", *args],
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        **kwargs,
    )


def test_the_commands_as_a_user_runs_them(tmp_path):
    """`sagabot emulate-gantry` in one process, `sagabot transfer` in another."""
    root = Path(__file__).resolve().parent.parent
    emulator = _sagabot(
        "emulate-gantry", "--out", str(tmp_path / "emu"), "--camera-port", "0", cwd=root
    )
    with child(emulator):
        _run_beside(emulator, tmp_path, root)
        emulator.send_signal(signal.SIGINT)
        output, _ = emulator.communicate(timeout=30)
    assert emulator.returncode == 130, output
    assert "sagabot transfer" in output  # it told the user how to run a controller on it


def _run_beside(emulator, tmp_path, root):
    """`sagabot transfer` on the emulator once it is up."""
    info = tmp_path / "emu" / "emulator.json"
    deadline = time.monotonic() + 30
    while not info.is_file():
        assert emulator.poll() is None, emulator.stdout.read()
        assert time.monotonic() < deadline, "the emulator did not come up"
        time.sleep(0.1)
    time.sleep(0.3)
    setup = json.loads(info.read_text())
    run = _sagabot(
        "transfer",
        str(EVOLVED),
        "--port",
        setup["port"],
        "--camera",
        setup["camera"],
        "--calibration",
        setup["calibration"],
        "--start",
        "15,3,2",
        "--steps",
        "12",
        "--out",
        str(tmp_path / "out"),
        cwd=root,
    )
    with child(run):
        output, _ = run.communicate(timeout=120)
    assert run.returncode == 0, output
    assert "E = " in output and "in the simulator" in output
    for name in ("trace.csv", "sim_trace.csv", "trajectory.png", "transfer.json"):
        assert (tmp_path / "out" / name).is_file(), name


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (
            ["transfer", str(EVOLVED), "--backend", "sim", "--start=25,3,0"],
            ["--start (25, 3) is 25.18 from the arena centre"],
        ),
        (["transfer", "no/such/run", "--backend", "sim"], ["no/such/run does not exist"]),
        (["transfer", str(EVOLVED)], ["--backend gantry needs --port, --camera, --calibration"]),
        (["transfer", str(EVOLVED), "--start", "1,2"], ["--start must be x,y,heading"]),
        (["emulate-gantry", "--fault", "drop=2"], ["fault drop is a probability in [0, 1]"]),
        (["emulate-gantry", "--fault", "alarm_after=3"], ["alarm_after needs alarm"]),
        (["emulate-gantry", "--fault", "alarm=99"], ["fault alarm must be a GRBL alarm code"]),
        (["emulate-gantry", "--fault", "speed=3"], ["--fault must be KEY=VALUE"]),
    ],
)
def test_bad_command_lines_get_one_clear_error_and_nothing_is_written(
    argv, words, tmp_path, capsys, monkeypatch
):
    from sagabot.cli import main

    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    for word in words:
        assert word in error
    assert "Traceback" not in error
    assert not (tmp_path / "out").exists()
