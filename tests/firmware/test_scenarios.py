"""The gantry backend against GRBL 1.1h itself (grbl-sim) and, in the same scenarios, against our
emulator, so that the emulator is held to the firmware: the evolved controller's transfers,
controller pauses longer than the watchdog, ALARM:2 and ALARM:3, and the watchdog's stop.

grbl-sim runs at a third to two thirds of real time and has faults of its own (garbled bytes,
output that sits for up to a second, ../shared/peers/README.md): these tests assert outcomes
(steps done, devices that still take lines, clean and prompt closes) and print the times they
record (``pytest -s tests/firmware``); ``python -m tests.stop_timing`` measures the stops for the
docs."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
import statistics
import subprocess
import sys
import time

import numpy as np
import pytest

from sagabot.hal.api import HalFault, HalTimeout
from sagabot.hal.gantry.backend import GantryBackend
from sagabot.hal.gantry.protocol import CYCLE_START, JOG_CANCEL, SOFT_RESET
from tests.firmware.rigs import ROOT, rig

EVOLVED = ROOT / "examples" / "evolved"
#: A controller pause: longer than the watchdog (0.15 s), so that it stops the head.
PAUSE = 0.3
#: close() returns within this of the end of the firmware's alarm pause (ALARM:1/2: its [MSG:Reset
#: to continue]; ALARM:3: its banner), seconds.
CLOSE_AFTER_PAUSE = 0.15
#: Attempts of a scenario that grbl-sim's stepper freeze may cut short (FirmwareGantry.FREEZE).
ATTEMPTS = 3
#: The head is at rest once it has not moved for this long, seconds.
STILL = 0.4


def connect(r, **serial) -> GantryBackend:
    """The gantry backend on the rig, as configured (``serial`` keys changed)."""
    config = r.config
    if serial:
        config = dataclasses.replace(config, serial=dataclasses.replace(config.serial, **serial))
    return GantryBackend(r.port, camera=r.camera, calibration=r.calibration, config=config)


def at_rest(r, timeout: float = 10.0) -> float:
    """When the head came to rest (its true position's last change), once it has been still for
    STILL seconds."""
    deadline = time.monotonic() + timeout
    while True:
        last = r.last_moving()
        if last is not None and time.monotonic() - last >= STILL:
            return last
        assert time.monotonic() < deadline, "the head did not come to rest"
        time.sleep(0.02)


def surviving_freezes(r, attempt, freezes: list[float]):
    """``attempt()``'s result; where grbl-sim's stepper freeze (the simulator's own fault, which
    nothing sent clears) cut it short, the backend must have ended it with a clear error naming
    the stopped head: the simulator is then restarted and the attempt run again, ATTEMPTS times
    at most. The freezes met are appended to ``freezes``."""
    for _ in range(ATTEMPTS):
        try:
            return attempt()
        except (AssertionError, HalFault, HalTimeout) as error:
            froze = r.froze()
            if froze is None:
                raise
            assert re.search(r"stalled|short of the start pose|did not report stopping", str(error))
            freezes.append(froze)
            r.restart()
    raise AssertionError(f"grbl-sim froze in each of {ATTEMPTS} attempts")


def test_transfers_of_the_evolved_controller_run_all_100_steps(device, tmp_path):
    """Three ``sagabot transfer examples/evolved --start=15,3,2`` in a row on a 3-axis GRBL
    1.1h with the pan on Z, as a user runs them: each exits 0 after 100 steps, with E on the
    device (the camera renders the view at the device's own head position) and in the
    simulator from the same start."""
    kind, grbl_sim = device
    summaries, freezes = [], []
    with rig(kind, tmp_path / "rig", grbl_sim=grbl_sim) as r:

        def transfer(out):
            command = [
                sys.executable,
                *("-m", "sagabot.cli", "transfer", str(EVOLVED)),
                *("--port", r.port, "--camera", r.camera, "--calibration", str(r.calibration)),
                *("--gantry-config", str(r.config_file), "--start=15,3,2", "--out", str(out)),
            ]
            env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
            done = subprocess.run(
                command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
            )
            assert done.returncode == 0, done.stdout + done.stderr
            assert "status reports skipped (unreadable):" in done.stdout
            summary = json.loads((out / "transfer.json").read_text())
            assert summary["steps_done"] == 100, summary
            return summary

        for i in range(3):
            summaries.append(
                surviving_freezes(r, functools.partial(transfer, tmp_path / f"t{i}"), freezes)
            )
    print(f"{kind}: grbl-sim's stepper freeze met {len(freezes)} times")
    for s in summaries:
        print(
            f"{kind}: E = {s['score']:.2f} (simulator {s['sim_score']:.2f}); late steps "
            f"{s['overruns']}, watchdog stops {s['watchdog_trips']}, reports skipped "
            f"{s['skipped_reports']}, deaf {s['deaf_recoveries']}"
        )


def test_pauses_longer_than_the_watchdog_never_leave_the_device_deaf(device, tmp_path):
    """Seven sessions of ten controller pauses longer than the watchdog: each pause gets one jog
    cancel, and after each the device takes lines again at once (no cycle start, no reset).
    The stop's time, from the last line sent to the head at rest (its true position), is
    recorded for the docs."""
    kind, grbl_sim = device
    stops, travels, freezes = [], [], []
    with rig(kind, tmp_path / "rig", grbl_sim=grbl_sim) as r:

        def session():
            times, moved = [], []
            with connect(r) as robot:
                robot.reset(np.array([[0.0, 0.0, 0.0]]))
                connected = time.monotonic()
                for pause in range(10):
                    robot.drive(np.full((1, 2), 1.0 if pause % 2 == 0 else -1.0))
                    for _ in range(2):
                        robot.step()
                    sent, paused = robot.session.last_sent, time.monotonic()
                    time.sleep(PAUSE)
                    rest = at_rest(r)
                    cancels = [t for t, b in r.realtime() if b == JOG_CANCEL and t > paused]
                    assert len(cancels) <= 1, f"{len(cancels)} jog cancels in one stop"
                    times.append(rest - sent)
                    if cancels:
                        moved.append(_travel_after(r, cancels[0]))
            stats = robot.stats  # after close(): what the stop at close sent is counted too
            assert stats.watchdog_trips >= 10
            sent = [b for t, b in r.realtime() if t > connected]
            assert SOFT_RESET not in sent
            # Every cycle start on the line is one the backend accounted for: a line it woke
            # (deaf_recoveries) or a line whose garbled ok it took as answered (lost_answers).
            assert sent.count(CYCLE_START) == stats.deaf_recoveries + stats.lost_answers
            # Never deaf. The emulator says so itself; from the host, an answer later than
            # answer_timeout (a starved machine) looks like a device a cycle start woke, so
            # GRBL 1.1h's half, which cannot say, is judged by the backend's count.
            deafened = r.deafened()
            if deafened is not None:
                assert deafened == 0
            else:
                assert stats.deaf_recoveries == 0
            return times, moved

        for _session in range(7):
            times, moved = surviving_freezes(r, session, freezes)
            stops += times
            travels += moved
    assert len(stops) == 70
    print(
        f"{kind}: {len(stops)} stops (grbl-sim froze {len(freezes)} times), last line sent to "
        f"head at rest: median {statistics.median(stops):.3f} s, {min(stops):.3f} to "
        f"{max(stops):.3f} s; travel after the cancel: median {statistics.median(travels):.2f} "
        f"mm, max {max(travels):.2f} mm"
    )


def _travel_after(r, cancel: float) -> float:
    """How far (mm, in X and Y) the head went from where it was when the jog cancel reached the
    device to where it came to rest."""
    track = r.track()
    before = [p for p in track if p[0] <= cancel] or track[:1]
    start, end = np.array(before[-1][1:3]), np.array(track[-1][1:3])
    return float(np.linalg.norm(end - start))


def _alarmed_session(r, inject: bytes, *, moving: bool) -> tuple[float, float]:
    """Connect, step, (pause), inject; wait for the fault; close. How long close() took, and
    when it returned."""
    robot = connect(r)
    try:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        for _ in range(3):
            robot.step()
        if not moving:
            time.sleep(PAUSE)
            at_rest(r)
        r.inject(inject)
        deadline = time.monotonic() + 5.0
        while robot.session.fault is None:
            assert time.monotonic() < deadline, "the alarm never reached the backend"
            time.sleep(0.005)
        with pytest.raises(HalFault, match=r"ALARM:\d"):
            robot.step()
        began = time.monotonic()
    finally:
        robot.close()
    returned = time.monotonic()
    assert not robot.session.link.pending  # the reset voided every line in flight
    return returned - began, returned


def _alarm_pause(r, alarm: int) -> tuple[float, float]:
    """When the device sent ALARM:N, and when its pause after it ended: [MSG:Reset to continue]
    after ALARM:1/2, the banner after ALARM:3."""
    said = r.said()
    raised = max(t for t, line in said if line == f"ALARM:{alarm}")
    ends = "[MSG:Reset to continue]" if alarm in (1, 2) else "Grbl 1.1h"
    ended = min(t for t, line in said if t >= raised and line.startswith(ends))
    return raised, ended


@pytest.mark.parametrize(
    ("alarm", "limits", "inject", "moving"),
    [
        (2, "soft limits", b"G0 X10\n", False),  # an operator's move beyond the soft limits
        (3, "plain", SOFT_RESET, True),  # the device reset (its button) while the head moves
    ],
    ids=["ALARM:2", "ALARM:3"],
)
def test_after_an_alarm_close_returns_promptly_and_the_next_connect_follows_the_rule(
    device, tmp_path, alarm, limits, inject, moving
):
    """ALARM:2 (critical: GRBL 1.1h answers nothing, not even ``?``, and discards a reset sent
    in its 500 ms alarm pause) and ALARM:3 (the device reset while moving, its banner after the
    same pause): the step raises the alarm; close() returns with the head at rest within
    CLOSE_AFTER_PAUSE of the pause's end (the reset goes out as soon as the firmware takes it);
    the next connect refuses a machine locked for an unknown cause, unless told to unlock."""
    kind, grbl_sim = device
    freezes = []
    with rig(kind, tmp_path / "rig", grbl_sim=grbl_sim, limits=limits) as r:
        took, returned = surviving_freezes(
            r, lambda: _alarmed_session(r, inject, moving=moving), freezes
        )
        raised, pause_over = _alarm_pause(r, alarm)
        assert returned - pause_over <= CLOSE_AFTER_PAUSE, (
            f"close() returned {returned - pause_over:.3f} s after the alarm pause ended"
        )
        assert at_rest(r) <= returned  # the head was at rest when close() returned
        with pytest.raises(HalFault, match=r"in Alarm at connect"):
            connect(r)
        with connect(r, on_alarm_at_start="unlock") as robot:
            robot.reset(np.array([[1.0, 0.0, 0.0]]))
            np.testing.assert_allclose(robot.pose()[0, :2], [1.0, 0.0], atol=0.02)
    print(
        f"{kind}: ALARM:{alarm}: close() returned {returned - raised:.3f} s after the alarm "
        f"line ({took:.3f} s in close()); the firmware's pause {pause_over - raised:.3f} s"
    )
