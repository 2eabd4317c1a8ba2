"""The emulated GRBL machine on its own clock (hal/emulator/machine.py): bytes in, advance(dt),
bytes out, and what GRBL 1.1h does with them: reply timing, the planner, jog cancel, the Jog to
Run window, alarms, the 3- and 4-axis modes and the deaf-after-repeated-cancel fault. No wall
clock anywhere: every time here is the machine's."""

import math

import pytest

from sagabot.hal.emulator.faults import Faults
from sagabot.hal.emulator.machine import GrblMachine
from sagabot.hal.emulator.settings import AXIS_DEFAULTS, ROTARY, MachineSettings
from sagabot.hal.gantry.protocol import (
    CYCLE_START,
    FEED_HOLD,
    JOG_CANCEL,
    SOFT_RESET,
    STATUS_QUERY,
    parse_status,
)

#: Reply times fixed, so that tests can count milliseconds.
FIXED = {"line_time": (0.002, 0.002), "report_time": (0.001, 0.001)}
#: Seconds a hold lets the step segments already prepared run before it decelerates.
HOLD = MachineSettings().hold_latency
GRBLHAL_BANNER = "GrblHAL 1.1f ['$' or '$HELP' for help]"
GRBL_BANNER = "Grbl 1.1h ['$' for help]"
UNLOCK = "[MSG:'$H'|'$X' to unlock]"


def machine(faults=None, **settings):
    """A machine with fixed reply times, its power-up banner taken."""
    m = GrblMachine(MachineSettings(**{**FIXED, **settings}), faults=faults)
    m.take_output()
    return m


def lines(out: bytes) -> list[str]:
    return [line.strip() for line in out.decode().split("\n") if line.strip()]


def run(m, seconds):
    """Advance the machine; the lines it sent meanwhile."""
    m.advance(seconds)
    return lines(m.take_output())


def send(m, text):
    m.receive(text.encode() if isinstance(text, str) else text)


def until(m, condition, limit=10.0, step=0.001):
    """Advance in steps until ``condition()``; the lines sent meanwhile."""
    out = []
    start = m.now
    while not condition():
        assert m.now - start < limit, f"not within {limit} s of machine time"
        out += run(m, step)
    return out


def next_output(m, limit=10.0, step=0.001):
    """Advance in steps until the machine says something; what it said."""
    out = []
    start = m.now
    while not out:
        assert m.now - start < limit, f"nothing said within {limit} s of machine time"
        out = run(m, step)
    return out


def ask(m, line, limit=5.0):
    """Send a line and advance until its ok or error; the lines sent up to it."""
    send(m, line + "\n")
    out = []
    start = m.now
    while not out or not (out[-1] == "ok" or out[-1].startswith("error:")):
        assert m.now - start < limit, f"no answer to {line!r}: {out}"
        out += run(m, 0.0005)
    return out


def report(m):
    """The status report ``?`` gets (advancing the machine by the report time)."""
    send(m, STATUS_QUERY)
    out = run(m, 0.0011)
    assert len(out) == 1 and out[0].startswith("<"), out
    return parse_status(out[0])


def speeds(m, seconds, step=0.001):
    """Speed (units/s) along the move after each step for ``seconds``."""
    samples = []
    for _ in range(round(seconds / step)):
        m.advance(step)
        samples.append(m.speed)
    return samples


# Reply timing.
def test_an_ok_comes_the_line_time_after_the_line_arrives():
    m = machine(line_time=(0.003, 0.003))
    send(m, "$J=G91X1F600\n")
    assert run(m, 0.0029) == []
    assert run(m, 0.0002) == ["ok"]


def test_lines_are_taken_up_one_at_a_time():
    m = machine(line_time=(0.003, 0.003))
    send(m, "G90\nG91\nG21\n")
    assert [run(m, 0.0031), run(m, 0.003), run(m, 0.003), run(m, 0.01)] == [["ok"]] * 3 + [[]]


def test_reply_times_are_drawn_from_their_range_and_repeat_for_a_seed():
    def answer_times(seed):
        m = GrblMachine(MachineSettings(), seed=seed)
        m.take_output()
        times = []
        for _ in range(20):
            send(m, "G90\n")
            sent = m.now
            while not m.take_output():
                m.advance(0.0001)
            times.append(m.now - sent)
        return times

    times = answer_times(1)
    assert times == answer_times(1)
    assert times != answer_times(2)
    assert all(0.001 <= t <= 0.0051 for t in times) and max(times) - min(times) > 0.002


def test_an_ok_waits_while_the_planner_is_full():
    """15 blocks queued (10 mm each at 10 mm/s): the 16th line's ok comes when the first block
    has been run, not before."""
    m = machine()
    for _ in range(15):
        assert ask(m, "$J=G91X10F600") == ["ok"]
    assert m.planner_free == 0
    send(m, "$J=G91X10F600\n")
    assert run(m, 0.5) == []
    assert next_output(m) == ["ok"] and m.planner_free == 0
    assert 10.0 <= m.position[0] < 10.01  # the first block had just ended


def test_a_status_query_is_answered_the_report_time_later_and_once_for_several():
    m = machine(report_time=(0.002, 0.002))
    send(m, STATUS_QUERY * 3)
    assert run(m, 0.0019) == []
    out = run(m, 0.0002)
    assert len(out) == 1 and out[0].startswith("<Idle|MPos:0.000,0.000,0.000,0.000|Bf:15,128")


def test_each_alarm_line_is_followed_by_half_a_second_of_nothing():
    """1.1h's report_alarm_message prints ALARM:N, then waits 500 ms (a lock-only alarm here:
    probe fail), during which not even ? is answered."""
    assert MachineSettings().alarm_delay == 0.5
    m = GrblMachine(MachineSettings(report_time=(0.001, 0.001)))
    m.take_output()
    m.alarm(4)
    assert lines(m.take_output()) == ["ALARM:4"]
    send(m, STATUS_QUERY)
    assert run(m, 0.499) == []
    out = run(m, 0.002)
    assert len(out) == 1 and out[0].startswith("<Alarm|")


# Alarms.
def jogging(m, line="$J=G91X100F3000", seconds=0.2):
    assert ask(m, line) == ["ok"]
    run(m, seconds)
    assert m.state == "Jog" and m.speed > 0


def test_a_hard_limit_leaves_the_device_deaf_until_a_soft_reset_which_discards_what_came():
    m = machine()
    jogging(m)
    m.alarm(1)
    assert lines(m.take_output()) == ["ALARM:1"]
    stopped = m.position
    assert m.speed == 0 and not m.moving  # at once, no deceleration
    assert run(m, 0.5) == ["[MSG:Reset to continue]"]
    send(m, STATUS_QUERY + b"$J=G91X1F600\n$X\n" + JOG_CANCEL + FEED_HOLD + b"~")
    assert run(m, 5.0) == []  # not even the status report
    assert m.rx_free == 128 - len(b"$J=G91X1F600\n$X\n")
    send(m, SOFT_RESET)
    assert run(m, 0.01) == [GRBLHAL_BANNER, UNLOCK]
    assert run(m, 1.0) == []  # the lines that came meanwhile were discarded unanswered
    assert m.rx_free == 128 and m.state == "Alarm" and m.position == stopped


def test_a_reset_during_the_critical_alarms_delay_is_lost():
    """The limit's own reset flag is still set then, and is cleared after the delay."""
    m = machine()
    m.alarm(1)
    run(m, 0.2)
    send(m, SOFT_RESET)
    assert run(m, 1.0) == ["[MSG:Reset to continue]"]
    send(m, SOFT_RESET)
    assert run(m, 0.01) == [GRBLHAL_BANNER, UNLOCK]


def test_a_g_code_move_beyond_travel_stops_the_run_then_is_a_critical_alarm_2():
    m = machine()
    assert ask(m, "G1X50F3000") == ["ok"]
    run(m, 0.3)
    assert m.state == "Run" and m.speed == pytest.approx(50.0)
    send(m, "G0X900\n")
    out = run(m, 0.002)
    assert out == [] and m.state == "Hold"  # a feed hold first: a controlled stop
    held = m.position[0]
    out += until(m, lambda: m.speed == 0)
    assert out == ["ALARM:2"] and m.state == "Alarm"
    # The segments already prepared run at speed, then it decelerates at 1500 mm/s^2.
    stopping = 50.0 * HOLD + 50.0**2 / (2 * 1500.0)
    assert m.position[0] - held == pytest.approx(stopping, abs=0.004)
    assert run(m, 0.5) == ["[MSG:Reset to continue]"]
    assert report_silence(m)
    send(m, SOFT_RESET)
    # The line that raised it returns from its parse once the reset aborts it: ok, then GRBL
    # restarts.
    assert run(m, 0.01) == ["ok", GRBLHAL_BANNER, UNLOCK]


def report_silence(m, seconds=2.0):
    send(m, STATUS_QUERY)
    return run(m, seconds) == []


def test_a_soft_reset_while_jogging_is_alarm_3_once_then_the_banner_and_the_unlock_message():
    m = machine()
    jogging(m)
    where = m.position
    send(m, SOFT_RESET)
    assert lines(m.take_output()) == ["ALARM:3"]
    assert m.position == pytest.approx(where, abs=0.004) and m.speed == 0  # no deceleration
    assert run(m, 0.499) == []
    assert run(m, 0.002) == [GRBLHAL_BANNER, UNLOCK]
    assert report(m).state == "Alarm"
    send(m, STATUS_QUERY)
    assert all("ALARM" not in line for line in run(m, 2.0))  # the cause is not repeated


def test_a_soft_reset_during_a_jog_cancels_deceleration_is_alarm_3():
    m = machine()
    jogging(m)
    send(m, JOG_CANCEL)
    run(m, 0.01)
    assert m.state == "Jog" and m.speed > 0
    send(m, SOFT_RESET)
    assert lines(m.take_output()) == ["ALARM:3"]


@pytest.mark.parametrize("stopped", ["Idle", "Hold:0"])
def test_a_soft_reset_of_a_machine_at_rest_raises_no_alarm(stopped):
    m = machine()
    if stopped == "Hold:0":
        assert ask(m, "G1X10F3000") == ["ok"]
        run(m, 0.1)
        send(m, FEED_HOLD)
        run(m, 0.1)
    assert m.status_report().startswith(f"<{stopped}|")
    send(m, SOFT_RESET)
    assert run(m, 0.01) == [GRBLHAL_BANNER]
    assert m.state == "Idle" and not m.moving


def test_in_alarm_a_jog_is_error_8_g_code_error_9_and_unlock_says_caution():
    """1.1h checks the state before anything else in a $J= line, so even a jog it could never
    run (an A word on a 3-axis machine) is error:8 in Alarm."""
    m = machine(axes="XYZ")
    m.alarm(9)  # a homing failure: reset, then locked
    assert run(m, 0.51) == ["ALARM:9", GRBL_BANNER, UNLOCK]
    assert report(m).state == "Alarm"
    assert ask(m, "$J=G91X1F600") == ["error:8"]
    assert ask(m, "$J=G91A1F600") == ["error:8"]
    assert ask(m, "G1X1F600") == ["error:9"]
    assert ask(m, "$X") == ["[MSG:Caution: Unlocked]", "ok"]
    assert m.state == "Idle"
    assert ask(m, "$J=G91A1F600") == ["error:20"]
    assert ask(m, "$J=G91X1F600") == ["ok"]


# Jog cancel.
def test_a_jog_cancel_decelerates_in_jog_then_flushes_the_planner_and_is_idle():
    m = machine()  # X: 1500 mm/s^2
    jogging(m)
    assert ask(m, "$J=G91Y10F3000") == ["ok"]
    assert m.planner_free == 13
    start = m.position[0]
    send(m, JOG_CANCEL)
    prepared = speeds(m, HOLD - 0.001)  # the step segments already prepared run at speed
    assert prepared == pytest.approx([50.0] * len(prepared))
    slowing = speeds(m, 0.02)
    assert slowing == sorted(slowing, reverse=True) and 0 < slowing[-1] < 50
    assert report(m).state == "Jog"
    until(m, lambda: m.state == "Idle")
    assert m.speed == 0 and m.planner_free == 15
    assert m.position[0] - start == pytest.approx(50.0 * HOLD + 50.0**2 / 3000.0, abs=0.01)
    assert m.position[1] == 0.0  # the queued Y jog was flushed


def test_no_line_is_parsed_while_a_jog_cancel_decelerates_and_the_rx_buffer_is_kept():
    m = machine()
    jogging(m)
    send(m, JOG_CANCEL)
    send(m, b"$J=G91Y1F600\n")
    run(m, 0.002)
    assert report(m).state == "Jog"  # ? is answered meanwhile
    assert run(m, 0.02) == []  # no ok while it decelerates
    assert m.rx_free == 128 - len(b"$J=G91Y1F600\n")
    assert until(m, lambda: m.state == "Idle") == []
    stopped_x = m.position[0]
    assert next_output(m) == ["ok"]
    until(m, lambda: m.state == "Idle" and not m.moving)
    assert m.position == pytest.approx([stopped_x, 1.0, 0.0, 0.0])  # from where it stopped


def test_a_jog_cancel_outside_jog_is_dropped():
    m = machine()
    send(m, JOG_CANCEL)
    assert run(m, 0.1) == [] and m.state == "Idle"
    assert ask(m, "G1X10F3000") == ["ok"]
    run(m, 0.05)
    assert m.state == "Run"
    send(m, JOG_CANCEL)
    until(m, lambda: not m.moving)
    assert m.position[0] == 10.0  # the Run went on to its end


def test_a_second_jog_cancel_while_decelerating_does_nothing_on_a_device_without_the_fault():
    def cancelled(twice):
        m = machine(faults=Faults(deaf_on_repeated_cancel=False))
        jogging(m)
        send(m, JOG_CANCEL)
        run(m, 0.01)
        if twice:
            send(m, JOG_CANCEL)
        out = until(m, lambda: m.state == "Idle")
        return m, out

    once, out_once = cancelled(False)
    twice, out_twice = cancelled(True)
    assert twice.position == once.position and out_twice == out_once == []
    assert ask(twice, "$J=G91X1F600") == ["ok"]


def test_a_feed_hold_in_jog_is_a_jog_cancel():
    m = machine()
    jogging(m)
    send(m, FEED_HOLD)
    run(m, 0.01)
    assert m.state == "Jog" and m.speed > 0  # not Hold
    until(m, lambda: m.state == "Idle")
    assert m.planner_free == 15
    assert ask(m, "$J=G91X1F600") == ["ok"]  # no Hold:0 left to resume


def test_a_jog_in_flight_at_a_cancel_runs_afterwards_to_the_target_it_was_parsed_with():
    """gnea/grbl#95: a $J= line being parsed when 0x85 comes waits out the cancel, then runs
    from the stopped machine to where the old queue would have ended plus its own move."""
    m = machine(line_time=(0.01, 0.01))
    jogging(m, "$J=G91X20F3000", seconds=0.1)
    send(m, "$J=G91X5F3000\n")
    run(m, 0.002)  # taken up: its target is 20 + 5
    cancelled_at = m.position[0]
    send(m, JOG_CANCEL)
    # Its ok comes once the cancel has stopped the machine, and it starts a jog from there.
    assert next_output(m) == ["ok"] and m.state == "Jog"
    stopping = 50.0 * HOLD + 50.0**2 / (2 * 1500.0)
    assert m.position[0] == pytest.approx(cancelled_at + stopping, abs=0.01)
    until(m, lambda: m.state == "Idle")
    assert m.position[0] == 25.0


# The planner.
def test_a_lone_jog_accelerates_cruises_and_stops_at_its_end():
    m = machine(line_time=(0.0, 0.0))
    send(m, "$J=G91X20F3000\n")
    profile = speeds(m, 0.5)
    assert max(profile) == pytest.approx(50.0)
    moving = [v for v in profile if v > 0]
    assert len(moving) * 0.001 == pytest.approx(20 / 50 + 50 / 1500, abs=0.003)
    assert m.position[0] == 20.0 and m.speed == 0 and m.state == "Idle"


def test_short_jogs_that_arrive_late_stop_between_them():
    m = machine(line_time=(0.0, 0.0))
    for _ in range(3):
        send(m, "$J=G91X1F3000\n")
        profile = speeds(m, 0.1)  # a new jog every 0.1 s; each takes about 0.05 s
        assert profile[-1] == 0 and m.state == "Idle"
        # 1 mm is too short to reach 50 mm/s and stop again: it peaks at sqrt(a * d).
        assert max(profile) == pytest.approx(math.sqrt(1500 * 1.0), rel=0.05)
    assert m.position[0] == 3.0


def test_short_jogs_queued_in_time_blend_without_stopping():
    m = machine()
    send(m, "$J=G91X1F3000\n" * 5)
    until(m, lambda: m.speed > 0)
    profile = speeds(m, 0.2)
    ran = profile[: profile.index(0.0)]
    assert min(ran) > 0 and max(ran) == pytest.approx(50.0)
    assert m.position[0] == 5.0


def test_every_axis_limits_the_move_along_its_direction():
    m = machine(line_time=(0.0, 0.0), max_rate=(600.0, 1200.0, 1000.0, 36000.0))
    send(m, "$J=G91X10Y10F100000\n")
    profile = speeds(m, 0.5)
    # Along (1, 1)/sqrt(2), X's 600 mm/min is the limit: 10 mm/s of X, 14.1 mm/s of path.
    assert max(profile) == pytest.approx(10.0 * math.sqrt(2))


def test_a_corner_is_taken_at_the_junction_deviation_speed():
    m = machine(line_time=(0.0, 0.0))
    send(m, "$J=G91X10F3000\n$J=G91Y10F3000\n")
    near = []
    while m.position[1] < 1.0:
        m.advance(0.0002)
        if m.position[0] > 9.0:
            near.append(m.speed)
    corner = min(near)
    # GRBL: v^2 = a * $11 * sin(theta/2) / (1 - sin(theta/2)), a along the corner's bisector.
    half = math.sin(math.pi / 4)
    expected = math.sqrt(1500 / half * 0.01 * half / (1 - half))
    assert corner == pytest.approx(expected, rel=0.15)


def test_moves_end_on_whole_steps():
    m = machine(line_time=(0.0, 0.0))  # 250 steps/mm: 0.004 mm
    send(m, "$J=G91X0.001F600\n")
    run(m, 0.1)
    assert m.position[0] == 0.0 and m.state == "Idle"  # no whole step: nothing planned
    send(m, "$J=G91X0.001F600\n")  # the parser's position went on: 0.002 rounds to a step
    run(m, 0.1)
    assert m.position[0] == 0.004


# The window between Jog and Run.
def jog_end_time(settings):
    """When a lone 1 mm jog at 10 mm/s, sent at time 0, ends (a twin machine finds out)."""
    twin = machine(**settings)
    send(twin, "$J=G91X1F600\n")
    until(twin, lambda: twin.state == "Jog", step=0.0001)
    until(twin, lambda: twin.state == "Idle", step=0.0001)
    return twin.now


@pytest.mark.parametrize(
    ("before_end", "state"),
    [(0.008, "Jog"), (0.0045, "Run"), (0.002, "Jog")],
    ids=["planned in time", "planned as it runs dry", "parsed after it stopped"],
)
def test_a_jog_planned_as_the_previous_one_runs_dry_starts_as_run(before_end, state):
    """The next line's answer comes 5 ms after it is taken up, the last 2 ms of them spent
    planning: a jog ending in those 2 ms leaves GRBL believing it still jogs, so the new block
    is started by auto cycle start, as Run."""
    settings = {"line_time": (0.005, 0.005), "plan_time": 0.002}
    end = jog_end_time(settings)
    m = machine(**settings)
    send(m, "$J=G91X1F600\n")
    assert run(m, end - before_end) == ["ok"]
    send(m, "$J=G91X1F600\n")
    assert run(m, 0.0051) == ["ok"]
    assert m.state == state and m.moving


def test_while_a_jog_runs_as_run_jogs_are_error_8_and_jog_cancel_is_ignored():
    settings = {"line_time": (0.005, 0.005), "plan_time": 0.002}
    end = jog_end_time(settings)
    m = machine(**settings)
    send(m, "$J=G91X1F600\n")
    run(m, end - 0.0045)
    send(m, "$J=G91X1F600\n")
    run(m, 0.0051)
    assert report(m).state == "Run"
    send(m, JOG_CANCEL)
    assert ask(m, "$J=G91X1F600") == ["error:8"]
    assert m.state == "Run" and m.speed > 0
    until(m, lambda: m.state == "Idle")
    assert m.position[0] == 2.0  # the cancel was ignored
    assert ask(m, "$J=G91X1F600") == ["ok"] and m.state == "Jog"


# The deaf-after-repeated-cancel fault: GRBL 1.1h's own, so on by default.
def deafened(m):
    """Two jog cancels 10 ms apart while a jog decelerates: at rest, deaf."""
    jogging(m)
    send(m, JOG_CANCEL)
    run(m, 0.01)
    send(m, JOG_CANCEL)
    until(m, lambda: m.state == "Idle")
    assert report(m).state == "Idle" and m.deaf


def test_a_repeated_jog_cancel_leaves_the_device_deaf_until_a_soft_reset_which_loses_the_line():
    m = machine()
    deafened(m)
    send(m, "$J=G91X1F600\n")
    assert run(m, 5.0) == []
    assert m.rx_free == 128 - len(b"$J=G91X1F600\n")
    assert report(m).state == "Idle"
    send(m, SOFT_RESET)
    assert run(m, 0.01) == [GRBLHAL_BANNER] and not m.deaf
    assert m.rx_free == 128  # the waiting line is gone with the reset
    assert ask(m, "$J=G91X1F600") == ["ok"]


def test_a_cycle_start_wakes_a_deaf_device_and_the_waiting_line_runs():
    m = machine()
    deafened(m)
    before = m.position[0]
    send(m, "$J=G91X1F600\n")
    assert run(m, 1.0) == []
    send(m, CYCLE_START)
    assert next_output(m) == ["ok"] and not m.deaf
    until(m, lambda: m.state == "Idle")
    assert m.position[0] == pytest.approx(before + 1.0)
    assert m.deafened == 1  # the machine's own count of the times it went deaf
    deafened(m)
    assert m.deafened == 2


@pytest.mark.parametrize("second_cancel", ["never", "after the stop"])
def test_a_single_jog_cancel_leaves_the_device_hearing(second_cancel):
    m = machine()
    jogging(m)
    send(m, JOG_CANCEL)
    until(m, lambda: m.state == "Idle")
    if second_cancel == "after the stop":
        send(m, JOG_CANCEL)
    assert ask(m, "$J=G91X1F600") == ["ok"] and not m.deaf
    assert m.deafened == 0


# The two axis modes.
def test_the_three_axis_mode_is_classic_grbl_1_1h():
    m = GrblMachine(MachineSettings(axes="XYZ", **FIXED))
    assert lines(m.take_output()) == [GRBL_BANNER]
    assert report(m).mpos == (0.0, 0.0, 0.0)
    assert ask(m, "$J=G91A10F100") == ["error:20"]
    assert ask(m, "$I") == ["[VER:1.1h.20190830:]", "[OPT:V,15,128]", "ok"]
    settings = ask(m, "$$")
    keys = [int(line[1:].partition("=")[0]) for line in settings[:-1]]
    for base in (100, 110, 120, 130):
        assert [base, base + 1, base + 2] == [k for k in keys if base <= k < base + 10]
    assert "$122=30000.000" in settings and "$132=1000000000.000" in settings  # Z is the pan


def test_the_four_axis_mode_presents_as_grblhal():
    m = GrblMachine(MachineSettings(**FIXED))
    assert lines(m.take_output()) == [GRBLHAL_BANNER]
    assert report(m).mpos == (0.0, 0.0, 0.0, 0.0)
    assert ask(m, "$I") == [
        "[VER:1.1f.20240222:]",
        "[OPT:V,15,128,4,0]",
        "[AXS:4:XYZA]",
        "[FIRMWARE:grblHAL]",
        "ok",
    ]
    settings = ask(m, "$$")
    for key in (100, 103, 110, 113, 120, 123, 130, 133):
        assert any(line.startswith(f"${key}=") for line in settings)
    assert ask(m, "$J=G91X1A-90F6000") == ["ok"]
    until(m, lambda: not m.moving)
    assert m.position == [1.0, 0.0, 0.0, -90.0]  # the pan turns both ways


def test_machine_settings_follow_the_axes():
    xyz = MachineSettings(axes="XYZ")
    assert len(xyz.max_travel) == len(xyz.max_rate) == len(xyz.acceleration) == 3
    rotary = (ROTARY.travel, ROTARY.rate, ROTARY.acceleration)
    assert (xyz.max_travel[2], xyz.max_rate[2], xyz.acceleration[2]) == rotary
    assert MachineSettings().max_rate == tuple(d.rate for d in AXIS_DEFAULTS["XYZA"])
    assert MachineSettings(axes="XYZ", start=(1, 2, 3)).start == (1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match=r"max_rate must have 3 values .*'XYZ'.*got 4"):
        MachineSettings(axes="XYZ", max_rate=(1.0, 2.0, 3.0, 4.0))
    with pytest.raises(ValueError, match="axes must be one of"):
        MachineSettings(axes="XY")


def test_rate_and_travel_settings_can_be_changed_with_dollar_lines():
    m = machine()
    assert ask(m, "$104=10") == ["error:3"]  # no fifth axis
    assert ask(m, "$110=600") == ["ok"]
    assert "$110=600.000" in ask(m, "$$")
    assert ask(m, "$J=G91X900F600") == ["error:15"]
    assert ask(m, "$130=1000") == ["ok"]
    assert ask(m, "$J=G91X900F600") == ["ok"]


# Lines as GRBL reads them.
def test_a_line_ended_with_cr_lf_gets_two_answers():
    m = machine()
    send(m, "G90\r\n")
    assert run(m, 0.01) == ["ok", "ok"]


def test_a_line_longer_than_grbls_line_buffer_is_error_11():
    m = machine()
    assert ask(m, "G1X1" + "0" * 80) == ["error:11"]
    assert ask(m, "G1 X1 (comment) F600 ; and spaces do not count" + " " * 40) == ["ok"]


def test_bytes_that_do_not_fit_the_rx_buffer_are_lost():
    m = machine()
    jogging(m)
    send(m, JOG_CANCEL)
    run(m, 0.01)
    send(m, JOG_CANCEL)
    until(m, lambda: m.deaf and m.state == "Idle")
    send(m, b"G90\n" * 40)
    assert m.rx_free == 0 and m.overflows == 160 - 128


def test_the_machine_does_not_depend_on_how_its_time_is_cut_up():
    def script(step):
        m = machine(line_time=(0.001, 0.005), report_time=(0.001, 0.003))
        out = b""
        for t, data in (
            (0.0, b"$J=G91X5Y2F3000\n"),
            (0.05, b"?$J=G91A90F9000\n"),
            (0.1, JOG_CANCEL),
            (0.3, b"?G1X1F600\n?"),
        ):
            while m.now < t - 1e-12:
                m.advance(min(step, t - m.now))
                out += m.take_output()
            m.receive(data)
        while m.now < 1.0 - 1e-12:
            m.advance(min(step, 1.0 - m.now))
            out += m.take_output()
        return out, m.position

    coarse, fine = script(0.05), script(0.0007)
    assert coarse == fine
    assert coarse[0].count(b"ok") == 3
