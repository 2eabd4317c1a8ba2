"""The emulated GRBL gantry, spoken to over its pseudo-terminal with pyserial: the transport
(hal/emulator/pty.py) carries the machine's behaviour (pinned on its own clock in
tests/test_grbl_machine.py) to a real serial client."""

import re
import time

import pytest
import serial

from sagabot.hal.emulator import machine as machine_module
from sagabot.hal.emulator.faults import Faults
from sagabot.hal.emulator.options import machine_settings, parse_faults
from sagabot.hal.emulator.pty import GrblEmulator
from sagabot.hal.emulator.settings import MachineSettings
from sagabot.hal.gantry.config import GantryConfig, MappingParams, SerialParams, TravelParams
from sagabot.hal.gantry.protocol import (
    BAUD,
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
        link = serial.Serial(emulator.port, BAUD, timeout=2)
        # Opening a port does not reset the device: a client resets it to know its state.
        link.write(SOFT_RESET)
        assert classify(read_line(link)).kind == "banner"
        yield emulator, link
        link.close()


def read_line(link):
    """The next line that is not empty (GRBL's banner starts with an empty one), or ""."""
    while True:
        raw = link.readline()
        if not raw or raw.strip():
            return raw.decode().strip()


def ask(link, line):
    """Send a line; return the lines up to and including its ok or error."""
    link.write(line.encode() + b"\n")
    lines = []
    while True:
        text = read_line(link)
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


def test_a_move_beyond_travel_is_a_critical_alarm_2_until_a_soft_reset():
    """GRBL 1.1h answers nothing after a soft-limit alarm, not even ?, until 0x18; then it
    stays locked: a jog is error:8 (the state is checked first) until $X."""
    with GrblEmulator(MachineSettings(alarm_delay=0.05)) as emulator:
        link = serial.Serial(emulator.port, BAUD, timeout=1)
        try:
            link.write(b"G0 X900\n")
            assert [read_line(link), read_line(link)] == ["ALARM:2", "[MSG:Reset to continue]"]
            link.write(STATUS_QUERY + b"$X\n")
            assert read_line(link) == ""  # a second of silence
            link.write(SOFT_RESET)
            # The line that raised it returns from its parse (ok), then GRBL restarts.
            assert [read_line(link) for _ in range(3)] == [
                "ok",
                "GrblHAL 1.1f ['$' or '$HELP' for help]",
                "[MSG:'$H'|'$X' to unlock]",
            ]
            assert status(link).state == "Alarm"
            assert ask(link, "$J=G91 X1 F100") == ["error:8"]
            assert ask(link, "G1 X1 F100") == ["error:9"]
            assert ask(link, "$X") == ["[MSG:Caution: Unlocked]", "ok"]
            assert ask(link, "$J=G91 X1 F600") == ["ok"]
        finally:
            link.close()


def test_soft_reset_while_moving_loses_position_with_alarm_3(device):
    _, link = device
    ask(link, "$J=G91 X100 F3000")
    time.sleep(0.1)
    link.write(SOFT_RESET)
    lines = [read_line(link) for _ in range(3)]
    assert lines[0] == "ALARM:3" and classify(lines[1]).kind == "banner"
    assert lines[2] == "[MSG:'$H'|'$X' to unlock]"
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
    assert ask(link, "$J=G91 Q1 F100") == ["error:20"]  # a letter 1.1h does not know
    assert ask(link, "$J=G91 G1 X1 F100") == ["error:16"]  # a motion command in a jog
    assert ask(link, "$J=G91 X1") == ["error:22"]
    assert ask(link, "$NOPE") == ["error:3"]
    assert ask(link, "M3000") == ["error:20"]


def test_the_received_line_and_real_time_byte_logs_keep_only_the_newest(monkeypatch):
    """A long-running emulator's logs are bounded by LOG_LENGTH (made small here)."""
    monkeypatch.setattr(machine_module, "LOG_LENGTH", 3)
    with GrblEmulator() as emulator:
        link = serial.Serial(emulator.port, BAUD, timeout=2)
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


def test_a_three_axis_machine_is_classic_grbl_1_1h_over_the_pty():
    with GrblEmulator(MachineSettings(axes="XYZ")) as emulator:
        link = serial.Serial(emulator.port, BAUD, timeout=2)
        try:
            link.write(SOFT_RESET)
            assert read_line(link) == "Grbl 1.1h ['$' for help]"
            assert ask(link, "$I") == ["[VER:1.1h.20190830:]", "[OPT:V,15,128]", "ok"]
            assert ask(link, "$J=G91 A10 F100") == ["error:20"]
            assert ask(link, "$J=G91 X1 Z-90 F6000") == ["ok"]  # Z is the pan, both ways
            report = wait_idle(link)
            assert report.mpos == pytest.approx((1.0, 0.0, -90.0))
        finally:
            link.close()


def test_the_emulate_gantry_command_refuses_a_three_axis_machine_without_a_pan_on_z(
    tmp_path, capsys
):
    from sagabot.cli import main

    assert main(["emulate-gantry", "--axes", "XYZ", "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert 'pan_axis = "Z"' in error and "configs/gantry_xyz.toml" in error
    assert not (tmp_path / "out").exists()


def test_fault_options_become_the_devices_faults_and_the_cameras():
    device = ["drop=0.1", "error=3", "error-after=2", "deaf_on_repeated_cancel=1"]
    faults = parse_faults([*device, "camera_die_after=4"])
    assert faults.given == {
        "drop": 0.1,
        "error": 3.0,
        "error_after": 2.0,
        "deaf_on_repeated_cancel": 1.0,
        "camera_die_after": 4.0,
    }
    assert faults.device == Faults(drop=0.1, error=3, error_after=2, deaf_on_repeated_cancel=True)
    assert type(faults.device.error) is int and faults.device.deaf_on_repeated_cancel is True
    assert faults.camera == {"freeze_after": None, "die_after": 4.0}


@pytest.mark.parametrize(
    ("items", "says"),
    [
        (["speed=3"], "--fault must be KEY=VALUE with KEY one of ['drop', "),
        (["drop"], "--fault must be KEY=VALUE"),
        (["drop=x"], "--fault drop needs a number, got 'x'"),
        (["alarm=2.5"], "--fault alarm needs a whole number, got 2.5"),
        (["deaf_on_repeated_cancel=2"], "--fault deaf_on_repeated_cancel is 0 or 1, got 2"),
        (["camera_freeze_after=-1"], "--fault camera_freeze_after must be >= 0 seconds, got -1"),
        (["garble=1.5"], "fault garble is a probability in [0, 1], got 1.5"),
    ],
)
def test_fault_options_that_make_no_sense_are_refused_by_name(items, says):
    with pytest.raises(ValueError, match=re.escape(says)):
        parse_faults(items)


def test_the_emulated_machine_takes_its_travel_start_and_rx_buffer_from_the_gantry_config():
    config = GantryConfig(
        serial=SerialParams(rx_buffer=256),
        mapping=MappingParams(origin=(150.0, 120.0)),
        travel=TravelParams(x=(0.0, 300.0), y=(0.0, 250.0)),
    )
    settings = machine_settings(config, "XYZA")
    default = MachineSettings()
    assert settings.max_travel == (300.0, 250.0, *default.max_travel[2:])
    assert settings.start == (150.0, 120.0, 0.0, 0.0)
    assert settings.rx_buffer == 256
    assert settings.max_rate == default.max_rate


def test_the_emulated_machine_counts_its_travel_from_zero():
    config = GantryConfig(travel=TravelParams(x=(-10.0, 300.0)))
    with pytest.raises(ValueError, match=r"counts machine positions from 0 .* g\.toml has travel"):
        machine_settings(config, "XYZA", "g.toml")
