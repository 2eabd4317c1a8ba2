"""The emulated GRBL gantry, spoken to over its pseudo-terminal with pyserial."""

import time

import pytest
import serial

from hal.emulator import GrblEmulator
from hal.grbl import JOG_CANCEL, SOFT_RESET, classify, parse_status


@pytest.fixture
def device():
    with GrblEmulator() as emulator:
        link = serial.Serial(emulator.port, 115200, timeout=2)
        # Opening a port does not reset the device: a client resets it to know its state.
        link.write(SOFT_RESET)
        banner = link.readline().decode().strip()
        assert classify(banner).kind == "banner"
        yield emulator, link
        link.close()


def ask(link, line):
    """Send a line; return the lines up to and including its ok or error."""
    link.write(line.encode() + b"\n")
    lines = []
    while True:
        text = link.readline().decode().strip()
        assert text, f"no answer to {line!r}"
        lines.append(text)
        if classify(text).kind in ("ok", "error"):
            return lines


def status(link):
    link.write(b"?")
    while True:
        line = classify(link.readline().decode())
        if line.kind == "status":
            return parse_status(line.text)


def wait_idle(link, timeout=5.0):
    deadline = time.monotonic() + timeout
    while (report := status(link)).state != "Idle":
        assert time.monotonic() < deadline, report
        time.sleep(0.02)
    return report


def test_jogs_move_the_machine_and_status_reports_follow(device):
    _, link = device
    assert ask(link, "$J=G91 X10 Y5 F3000") == ["ok"]
    assert status(link).state == "Jog"
    report = wait_idle(link)
    assert report.mpos[:2] == pytest.approx((10.0, 5.0))


def test_a_jog_beyond_travel_is_error_15_and_changes_nothing(device):
    _, link = device
    assert ask(link, "$J=G91 X-5 F1000") == ["error:15"]
    assert status(link).state == "Idle" and status(link).mpos[0] == 0


def test_a_move_beyond_travel_is_alarm_2_and_locks_until_unlocked(device):
    _, link = device
    answer = ask(link, "G0 X900")
    assert "ALARM:2" in answer
    assert status(link).state == "Alarm"
    assert ask(link, "$J=G91 X1 F100") == ["error:9"]
    assert ask(link, "$X")[-1] == "ok"
    assert ask(link, "$J=G91 X1 F600") == ["ok"]


def test_soft_reset_while_moving_loses_position_with_alarm_3(device):
    _, link = device
    ask(link, "$J=G91 X100 F3000")
    time.sleep(0.1)
    link.write(SOFT_RESET)
    lines = [link.readline().decode().strip() for _ in range(2)]
    assert lines[0] == "ALARM:3" and classify(lines[1]).kind == "banner"
    assert status(link).state == "Alarm"


def test_jog_cancel_stops_the_motion(device):
    _, link = device
    ask(link, "$J=G91 X200 F3000")
    time.sleep(0.2)
    link.write(JOG_CANCEL)
    report = wait_idle(link)
    assert 0 < report.mpos[0] < 50


def test_errors_for_bad_lines(device):
    _, link = device
    assert ask(link, "$J=G91 Q1 F100") == ["error:16"]
    assert ask(link, "$J=G91 X1") == ["error:22"]
    assert ask(link, "$NOPE") == ["error:3"]
    assert ask(link, "M3000") == ["error:20"]
