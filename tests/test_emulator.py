"""The emulated GRBL gantry, spoken to over its pseudo-terminal with pyserial."""

import time

import pytest
import serial

from hal.emulator import machine as emulator_module
from hal.emulator.machine import GrblEmulator
from hal.gantry.protocol import (
    CYCLE_START,
    FEED_HOLD,
    JOG_CANCEL,
    SOFT_RESET,
    STATUS_QUERY,
    classify,
    parse_status,
)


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
    ask(link, "$J=G91 X200 F3000")  # 4 s of motion
    time.sleep(0.2)
    link.write(JOG_CANCEL)
    report = wait_idle(link)
    assert 0 < report.mpos[0] < 199  # stopped on the way, however late the cancel was read


def test_errors_for_bad_lines(device):
    _, link = device
    assert ask(link, "$J=G91 Q1 F100") == ["error:16"]
    assert ask(link, "$J=G91 X1") == ["error:22"]
    assert ask(link, "$NOPE") == ["error:3"]
    assert ask(link, "M3000") == ["error:20"]


def test_the_received_line_and_real_time_byte_logs_keep_only_the_newest(monkeypatch):
    """A long-running emulator's logs are bounded by LOG_LENGTH (made small here)."""
    monkeypatch.setattr(emulator_module, "LOG_LENGTH", 3)
    with GrblEmulator() as emulator:
        link = serial.Serial(emulator.port, 115200, timeout=2)
        try:
            for line in ("G90", "G91", "G21", "G94", "G17"):
                ask(link, line)
            # The real-time bytes received: ! ~ ! ~, then status()'s ?, whose answer means
            # every byte before it was received.
            link.write(FEED_HOLD + CYCLE_START + FEED_HOLD + CYCLE_START)
            status(link)
        finally:
            link.close()
        assert emulator.lines == ["G21", "G94", "G17"]
        realtime = emulator.realtime
        assert [b for _, b in realtime] == [FEED_HOLD, CYCLE_START, STATUS_QUERY]
        times = [t for t, _ in realtime]
        assert times == sorted(times)
