"""The GRBL 1.1 / grblHAL protocol pieces, on real report strings."""

import re

import numpy as np
import pytest

from sagabot.hal.gantry.protocol import (
    ALARMS,
    ERRORS,
    CharacterCounter,
    alarm_meaning,
    classify,
    error_meaning,
    jog_line,
    jog_to,
    parse_build_info,
    parse_status,
)


@pytest.mark.parametrize(
    ("line", "state", "mpos", "feed"),
    [
        ("<Idle|MPos:0.000,0.000,0.000|FS:0,0>", "Idle", (0.0, 0.0, 0.0), 0.0),
        ("<Jog|MPos:10.500,-3.250,0.000|FS:600,0|WCO:0.000,0.000,0.000>", "Jog",
         (10.5, -3.25, 0.0), 600.0),
        ("<Run|MPos:1.000,2.000,3.000|Bf:15,128|FS:500,8000|Ov:100,100,100>", "Run",
         (1.0, 2.0, 3.0), 500.0),
        ("<Idle|MPos:5.000,6.000,0.000,90.000|Bf:35,1023|FS:0,0|Pn:XP>", "Idle",
         (5.0, 6.0, 0.0, 90.0), 0.0),  # grblHAL, four axes
        ("<Alarm|MPos:0.000,0.000,0.000|F:0>", "Alarm", (0.0, 0.0, 0.0), 0.0),
    ],
)  # fmt: skip
def test_status_reports_of_grbl_and_grblhal_parse(line, state, mpos, feed):
    status = parse_status(line)
    assert (status.state, status.mpos, status.feed) == (state, mpos, feed)


def test_status_optional_fields():
    status = parse_status("<Hold:1|MPos:1.000,1.000,0.000|Bf:15,120|FS:0,0|Pn:XYP|Ov:100,50,100>")
    assert status.state == "Hold" and status.substate == 1
    assert (status.planner_free, status.rx_free) == (15, 120)
    assert status.pins == "XYP" and status.fields["Ov"] == "100,50,100"


def test_wpos_reports_become_machine_positions_with_the_last_work_offset():
    first = parse_status("<Idle|WPos:1.000,2.000,0.000|FS:0,0|WCO:10.000,20.000,0.000>")
    assert first.mpos == (11.0, 22.0, 0.0)
    later = parse_status("<Idle|WPos:2.000,2.000,0.000|FS:0,0>", wco=(10.0, 20.0, 0.0))
    assert later.mpos == (12.0, 22.0, 0.0) and later.wpos == (2.0, 2.0, 0.0)
    assert parse_status("<Idle|WPos:2.000,2.000,0.000|FS:0,0>").mpos is None


@pytest.mark.parametrize(
    "bad",
    ["Idle|MPos:0,0,0", "<Dancing|MPos:0,0,0>", "<Idle|MPos:0,zero,0>", "<Idle|MPos>"],
)
def test_malformed_reports_are_refused(bad):
    with pytest.raises(ValueError):
        parse_status(bad)


@pytest.mark.parametrize(
    ("raw", "kind", "code"),
    [
        ("ok\r\n", "ok", None),
        ("error:15", "error", 15),
        ("ALARM:2", "alarm", 2),
        ("<Idle|MPos:0.000,0.000,0.000|FS:0,0>", "status", None),
        ("Grbl 1.1h ['$' for help]", "banner", None),
        ("GrblHAL 1.1f ['$' or '$HELP' for help]", "banner", None),
        ("[MSG:'$H'|'$X' to unlock]", "message", None),
        ("[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]", "message", None),
        ("$130=200.000", "setting", None),
        ("error:x", "other", None),
    ],
)
def test_every_line_the_device_sends_is_classified(raw, kind, code):
    line = classify(raw)
    assert (line.kind, line.code) == (kind, code)


def test_every_error_and_alarm_has_a_meaning():
    assert all(error_meaning(code) == text for code, text in ERRORS.items())
    assert "travel" in error_meaning(15) and "locked" in error_meaning(9)
    assert "soft limit" in alarm_meaning(2) and "hard limit" in alarm_meaning(1)
    assert set(range(1, 10)) <= set(ALARMS)
    assert error_meaning(999) == "unknown error code"


def test_jog_lines_are_incremental_with_feed_and_skip_zero_axes():
    assert jog_line(1.5, 0.0, -2.25, 600.0) == b"$J=G91 X1.500 A-2.250 F600.0\n"
    with pytest.raises(ValueError, match="feed"):
        jog_line(1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="dx"):
        jog_line(float("nan"), 0.0, 0.0, 100.0)
    with pytest.raises(ValueError, match="non-zero"):
        jog_line(0.0, 0.0004, 0.0, 100.0)


@pytest.mark.parametrize("axis", ["A", "B", "C", "Z"])
def test_the_pan_goes_on_the_configured_axis(axis):
    assert jog_line(1.0, 0.0, 90.0, 600.0, pan_axis=axis) == (
        f"$J=G91 X1.000 {axis}90.000 F600.0\n".encode()
    )
    assert jog_to(1.0, 2.0, 3.0, 600.0, pan_axis=axis) == (
        f"$J=G53 X1.000 Y2.000 {axis}3.000 F600.0\n".encode()
    )


def test_a_pan_axis_that_is_not_rotary_or_extra_is_refused():
    with pytest.raises(ValueError, match=r"pan_axis must be one of \['A', 'B', 'C', 'Z'\]"):
        jog_line(1.0, 0.0, 1.0, 600.0, pan_axis="Y")


@pytest.mark.parametrize(
    ("lines", "version", "blocks", "rx", "axes"),
    [
        # GRBL 1.1h as built from its sources, and a release build's
        (["[VER:1.1h.20190830:]", "[OPT:V,15,128]"], "1.1h.20190830", 15, 128, None),
        (["[VER:1.1h.20190825:my gantry]", "[OPT:VL,15,128]"], "1.1h.20190825", 15, 128, None),
        # grblHAL: extended OPT (axes, tools), AXS and more lines
        (
            [
                "[VER:1.1f.20230917:]",
                "[OPT:VNMSL,35,1024,4,0]",
                "[AXS:4:XYZA]",
                "[NEWOPT:ENUMS,RT+,HOME,TC,SED]",
                "[FIRMWARE:grblHAL]",
            ],
            "1.1f.20230917",
            35,
            1024,
            "XYZA",
        ),
        ([], None, None, None, None),  # a device that says nothing of itself
    ],
)
def test_build_info_gives_the_planner_rx_buffer_and_axes(lines, version, blocks, rx, axes):
    info = parse_build_info(lines)
    told = (info.version, info.planner_blocks, info.rx_buffer, info.axes)
    assert told == (version, blocks, rx, axes)


@pytest.mark.parametrize("bad", ["[OPT:V,15]", "[OPT:V,x,128]", "[AXS:4:XYZ]", "[AXS:n:XYZA]"])
def test_build_info_that_cannot_be_read_is_refused_naming_the_line(bad):
    with pytest.raises(ValueError, match=re.escape(bad)):
        parse_build_info(["[VER:1.1h.20190830:]", bad])


def test_character_counting_never_overflows_the_rx_buffer():
    rng = np.random.default_rng(0)
    counter = CharacterCounter(128)
    peak = 0
    for _ in range(20_000):
        if counter.lines_in_flight and rng.random() < 0.5:
            counter.answered()
            continue
        line = b"x" * int(rng.integers(1, 60)) + b"\n"
        if counter.fits(line):
            counter.sent(line)
        peak = max(peak, counter.in_flight)
        assert counter.in_flight <= 128
    assert peak > 100, "the buffer was actually used"


def test_character_counting_refuses_what_cannot_be_right():
    counter = CharacterCounter(16)
    with pytest.raises(RuntimeError, match="no line in flight"):
        counter.answered()
    counter.sent(b"0123456789\n")
    with pytest.raises(RuntimeError, match="overflow"):
        counter.sent(b"0123456789\n")
    with pytest.raises(ValueError, match="never fit"):
        counter.fits(b"x" * 17)
    counter.reset()
    assert counter.in_flight == 0
