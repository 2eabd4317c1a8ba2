"""Waits that a busy computer must not break: a thread the operating system does not run for a
while, or a whole process stopped and continued, is not mistaken for a dead device or camera.
Each test provokes the delay on purpose (a reader held up, a clock that jumps, SIGSTOP)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from sagabot.hal.api import HalTimeout
from sagabot.hal.emulator.mjpeg import MjpegServer
from sagabot.hal.gantry.framegrab import FrameGrabber
from tests.gantry_rig import CONFIG, connect, emulated_gantry

ROOT = Path(__file__).resolve().parent.parent
EVOLVED = ROOT / "examples" / "evolved"
#: Longer than every timeout it must not trip: the gantry's answer timeout, the grabber's
#: stall and (in the tests that set it) dead_after.
STOP = 3.0


def _frames():
    return np.full((32, 32, 3), 128, dtype=np.uint8)


def test_a_gantry_reader_held_up_past_the_answer_timeout_is_waited_for():
    """The device answers in time, but the reader thread does not run for longer than the
    answer timeout: the answers are still in the link, so steps go on instead of failing with
    'no answer'."""
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        link = robot.session.link._serial
        read = link.read
        held = []

        def held_up_once(size):
            if not held:
                held.append(time.monotonic())
                time.sleep(1.5 * CONFIG.serial.answer_timeout)
            return read(size)

        link.read = held_up_once
        robot.drive(np.array([[0.5, 0.5]]))
        try:
            for _ in range(15):  # 1.5 s of steps: the buffer fills, answers wait unread
                robot.step()
            assert robot.pose().shape == (1, 3)
        finally:
            link.read = read
        assert held, "the reader was never held up"


def test_a_grabber_clock_that_jumps_past_dead_after_does_not_condemn_a_working_camera():
    """As if the process had been stopped for 10 s: the camera is judged by its next read."""
    offset = [0.0]
    with (
        MjpegServer(_frames, fps=30) as server,
        FrameGrabber(
            server.url,
            read_timeout=0.5,
            stall_timeout=0.5,
            dead_after=1.0,
            clock=lambda: time.monotonic() + offset[0],
        ) as grabber,
    ):
        first = grabber.read(timeout=5.0)
        offset[0] += 10.0
        later = grabber.read(timeout=5.0)
        assert later.index > first.index
        assert grabber.read(timeout=5.0).index > later.index


GRABBER_SCRIPT = textwrap.dedent(
    """
    import sys
    from sagabot.hal.gantry.framegrab import FrameGrabber

    with FrameGrabber(sys.argv[1], read_timeout=0.5, stall_timeout=0.5, dead_after=1.0) as g:
        g.read(timeout=5.0)
        print("ready", flush=True)
        sys.stdin.readline()
        try:
            for _ in range(5):
                g.read(timeout=5.0)
        except Exception as error:
            print(f"failed: {type(error).__name__}: {error}", flush=True)
        else:
            print("frames", flush=True)
    """
)


def test_a_grabber_whose_process_was_stopped_past_dead_after_reads_on():
    with MjpegServer(_frames, fps=30) as server:
        reader = subprocess.Popen(
            [sys.executable, "-c", GRABBER_SCRIPT, server.url],
            cwd=ROOT,
            text=True,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        try:
            assert reader.stdout.readline().strip() == "ready"
            reader.send_signal(signal.SIGSTOP)
            time.sleep(STOP)
            reader.stdin.write("go\n")  # waiting when it wakes, so it reads at once
            reader.stdin.flush()
            reader.send_signal(signal.SIGCONT)
            output, _ = reader.communicate(timeout=60)
        finally:
            if reader.poll() is None:
                reader.kill()
    assert output.strip().splitlines()[-1] == "frames", output


def test_a_transfer_whose_process_was_stopped_carries_on_when_continued(tmp_path):
    """`sagabot transfer` stopped (SIGSTOP, as a debugger or Ctrl-Z would) for longer than its
    timeouts, while the gantry runs out its queued jogs: continued, it finishes the run, and the
    summary counts the late timesteps."""
    with emulated_gantry() as (emulator, camera):
        calibration = camera.calibration.save(tmp_path / "camera.toml")
        argv = [
            *("--port", emulator.port, "--camera", camera.url, "--calibration", str(calibration)),
            *("--start", "15,3,2", "--steps", "30", "--no-compare", "--out", str(tmp_path / "out")),
            # Time for the camera stream to be reopened after the stop on a busy computer.
            *("--camera-timeout", "5"),
        ]
        run = subprocess.Popen(
            [sys.executable, "-m", "sagabot.cli", "transfer", str(EVOLVED), *argv],
            cwd=ROOT,
            env={**os.environ, "MUJOCO_GL": "egl"},
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        try:
            lines = []
            while not any("step   10" in line for line in lines):
                line = run.stdout.readline()
                assert line, "".join(lines)
                lines.append(line)
            run.send_signal(signal.SIGSTOP)
            time.sleep(STOP)
            assert not emulator.moving  # the queued jogs ran out: the head waits
            run.send_signal(signal.SIGCONT)
            output, _ = run.communicate(timeout=120)
        finally:
            if run.poll() is None:
                run.kill()
    output = "".join(lines) + output
    assert run.returncode == 0, output
    summary = json.loads((tmp_path / "out" / "transfer.json").read_text())
    assert summary["steps_done"] == 30 and "error" not in summary
    # The stopped timestep ran late, or the watchdog stopped the head while it was away.
    assert summary["overruns"] + summary["watchdog_trips"] >= 1
    assert "did not keep the control rate" in output


def test_a_device_that_stops_answering_still_fails_the_step_clearly():
    """The other side of the rule: when the device really says nothing in time (the reader has
    taken in everything there is), the wait ends at its timeout with the device named; it does
    not wait on until the late answers come."""
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.array([[0.5, 0.5]]))
        emulator.faults.latency = STOP  # everything the device says now comes STOP s late
        try:
            with pytest.raises(HalTimeout, match=r"no answer from the gantry|no status report"):
                for _ in range(40):
                    robot.step()
        finally:
            emulator.faults.latency = 0.0
            time.sleep(STOP)  # what it said meanwhile arrives, so that close() can confirm
