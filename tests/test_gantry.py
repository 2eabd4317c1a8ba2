"""The gantry backend against the emulated GRBL gantry and camera: the HAL conformance suite,
bringing the device up, and the safety behaviour (watchdog, Ctrl-C, alarms, refusals)."""

import dataclasses
import os
import signal
import threading
import time

import numpy as np
import pytest
import serial

from sagabot.hal.api import HalError, HalFault, HalTimeout
from sagabot.hal.conformance import BackendConformance
from sagabot.hal.emulator.settings import MachineSettings
from sagabot.hal.gantry.backend import GantryBackend
from sagabot.hal.gantry.calibration import Calibration
from sagabot.hal.gantry.config import SerialParams
from sagabot.hal.gantry.framegrab import FrameGrabber
from sagabot.hal.gantry.protocol import (
    ALARMS,
    BAUD,
    CYCLE_START,
    ERRORS,
    JOG_CANCEL,
    SOFT_RESET,
    STATUS_QUERY,
    alarm_meaning,
    error_meaning,
)
from tests.gantry_rig import (
    CENTRE,
    CONFIG,
    connect,
    emulated_gantry,
    wait_at_rest,
    wait_for,
    wait_stopped,
)


@pytest.fixture(scope="module")
def rig():
    with emulated_gantry() as pair:
        yield pair


class TestGantryConformance(BackendConformance):
    """The same suite as the simulator's, on hardware through the emulator."""

    sizes = (1,)

    @pytest.fixture(autouse=True)
    def _rig(self, rig):
        self.emulator, self.camera = rig

    def make_backend(self, n):
        assert n == 1
        return connect(self.emulator, self.camera)

    def motors_stopped(self, backend):
        return wait_stopped(self.emulator, 0.05) and self.emulator.state == "Idle"


def _config(**serial_settings):
    return dataclasses.replace(CONFIG, serial=SerialParams(**serial_settings))


def test_a_device_in_alarm_at_connect_is_refused_and_left_locked():
    with emulated_gantry(start_alarmed=True) as (emulator, camera):
        with pytest.raises(HalFault, match=r"in Alarm at connect.*on_alarm_at_start"):
            connect(emulator, camera)
        assert emulator.state == "Alarm"
        assert "$X" not in emulator.lines and "$H" not in emulator.lines


@pytest.mark.parametrize(("action", "command"), [("unlock", "$X"), ("home", "$H")])
def test_a_device_in_alarm_is_unlocked_or_homed_only_as_configured(action, command):
    config = _config(on_alarm_at_start=action)
    with (
        emulated_gantry(start_alarmed=True) as (emulator, camera),
        connect(emulator, camera, config=config) as robot,
    ):
        assert command in emulator.lines
        assert emulator.state == "Idle"
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        np.testing.assert_allclose(robot.pose()[0, :2], 0.0, atol=0.01)


def test_a_lost_position_is_never_just_unlocked():
    """Reset while moving (ALARM:3) loses the position: unlocking is not enough, homing is."""
    with emulated_gantry() as (emulator, camera):
        link = serial.Serial(emulator.port, BAUD, timeout=1)
        link.write(b"$J=G91 X100 F1000\n")
        time.sleep(0.2)
        link.close()
        with pytest.raises(HalFault, match=r"ALARM:3.*position is lost"):
            connect(emulator, camera, config=_config(on_alarm_at_start="unlock"))
        assert "$X" not in emulator.lines


def test_a_reconnect_after_an_earlier_alarm_3_needs_homing_or_an_explicit_unlock(caplog):
    """An earlier session reset the device while it moved (ALARM:3); GRBL does not repeat the
    cause after a reset, so the next connection sees only a lock of unknown cause: refused as
    needing homing by default, unlocked only when asked, with a warning."""
    with emulated_gantry() as (emulator, camera):
        link = serial.Serial(emulator.port, BAUD, timeout=1)
        link.write(b"$J=G91 X100 F1000\n")
        time.sleep(0.2)
        link.write(SOFT_RESET)  # the earlier session's reset: ALARM:3
        assert wait_for(lambda: emulator.state == "Alarm", 2.0)
        time.sleep(0.6)  # the alarm's report and the banner go to the earlier session
        link.close()
        with pytest.raises(HalFault, match=r"no ALARM line.*position is unknown.*needs homing"):
            connect(emulator, camera)
        assert "$X" not in emulator.lines
        with connect(emulator, camera, config=_config(on_alarm_at_start="unlock")):
            assert "$X" in emulator.lines
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any("unknown cause: the machine position is unknown" in w for w in warnings), warnings


def test_a_port_without_a_grbl_device_times_out_with_a_clear_error():
    master, slave = os.openpty()
    try:
        start = time.monotonic()
        with pytest.raises(HalTimeout, match="no GRBL banner"):
            GantryBackend(
                os.ttyname(slave),
                camera="http://127.0.0.1:9/none",
                calibration=Calibration.emulated(),
                config=_config(banner_timeout=0.5),
            )
        # It gives up instead of hanging (the margin is for a busy machine, not the promise).
        assert time.monotonic() - start < 10.0
    finally:
        os.close(master)
        os.close(slave)


def test_a_missing_port_is_a_clear_error():
    with pytest.raises(HalFault, match="cannot open the gantry's serial port '/dev/nonexistent"):
        GantryBackend("/dev/nonexistent-gantry", camera=0, calibration=Calibration.emulated())


def test_a_camera_that_does_not_match_the_calibration_is_refused(rig):
    emulator, camera = rig
    with pytest.raises(HalFault, match="192 x 192 frames but the calibration is for 128 x 128"):
        GantryBackend(emulator.port, camera=camera.url, calibration=Calibration.emulated(tile=64))


def test_the_gantry_cannot_change_its_walls(rig):
    with connect(*rig) as robot, pytest.raises(ValueError, match="wall_heights must be the gantry"):
        robot.reset(np.zeros((1, 3)), wall_heights=20.0)


def test_reset_moves_the_head_to_the_start_pose_by_the_short_way_round(rig):
    emulator, _ = rig
    with connect(*rig) as robot:
        robot.reset(np.array([[10.0, -5.0, 3.0]]))
        np.testing.assert_allclose(robot.pose()[0], [10.0, -5.0, 3.0], atol=0.01)
        a_before = emulator.position[3]
        robot.reset(np.array([[0.0, 0.0, -3.0]]))  # 6.28 - 6 rad: a short turn, not 6 rad
        assert abs(emulator.position[3] - a_before) < 20.0
        np.testing.assert_allclose(robot.pose()[0], [0.0, 0.0, -3.0], atol=0.01)


def test_the_head_follows_the_commanded_arc(rig):
    """Measured and commanded poses agree once the machine has caught up."""
    with connect(*rig) as robot:
        robot.reset(np.array([[-5.0, 0.0, 0.0]]))
        robot.drive(np.array([[1.0, 0.5]]))
        for _ in range(8):
            robot.step()
        commanded = robot._commanded.copy()
        robot.drive(np.zeros((1, 2)))
        robot.step()
        robot.step()
        np.testing.assert_allclose(robot.pose()[0], commanded, atol=0.02)


def test_a_lagging_machine_is_streamed_no_deeper_than_the_queue_limit_and_stopped_short():
    """A machine at a third of the commanded speed: the steps wait for its planner instead of
    filling it (a line that waits for room in GRBL's planner runs the whole flushed queue again
    after a cancel), so the head is never more than the queue limit's jogs behind; when the
    steps stop, the watchdog's jog cancel ends the motion short of the queue's end. (The rule
    itself, on a clock of its own: tests/test_watchdog.py.)"""
    slow = MachineSettings(start=CENTRE, max_rate=(900.0, 900.0, 1000.0, 36000.0))
    with emulated_gantry(settings=slow) as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[-15.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        m = CONFIG.motion
        jog = robot.world.top_speed * CONFIG.mapping.scale * m.control_dt / m.jogs_per_step
        for _ in range(6):
            began = time.monotonic()
            robot.step()
            behind = robot._target[0] - emulator.position[0]
            assert behind <= robot.session.queue_limit * jog + 0.01, behind
        assert robot.stats.overruns >= 3  # the steps waited for the machine
        queued_x = robot._target[0]  # where the queued jogs end
        assert emulator.moving  # it still had queued motion when the steps stopped
        assert wait_at_rest(emulator, 5.0)
        assert robot.stats.watchdog_trips >= 1
        assert wait_for(lambda: any(b == JOG_CANCEL and t > began for t, b in emulator.realtime), 5)
        cancels = [t for t, b in emulator.realtime if b == JOG_CANCEL and t > began]
        # Not before the watchdog's limit, counted from the last step's sends (after it began).
        assert cancels[0] - began >= CONFIG.motion.watchdog - 0.005
        assert emulator.position[0] < queued_x - jog
        # The next step carries on from where the head stopped.
        stopped = robot.pose()[0]
        robot.drive(np.zeros((1, 2)))
        robot.step()
        np.testing.assert_allclose(robot._commanded, stopped, atol=0.01)


def test_a_stop_sends_one_jog_cancel_however_long_the_head_takes_to_stop():
    """GRBL 1.1 must not get a jog cancel while one is still stopping the head (a second one
    has left a real device deaf to lines): a machine that takes half a second to decelerate
    gets one cancel from the watchdog and close() together, and no other stop byte."""
    sluggish = MachineSettings(start=CENTRE, acceleration=(90.0, 90.0, 200.0, 30000.0))
    with emulated_gantry(settings=sluggish) as (emulator, camera):
        robot = connect(emulator, camera)
        try:
            robot.reset(np.array([[0.0, 0.0, 0.0]]))
            robot.drive(np.ones((1, 2)))
            for _ in range(8):
                robot.step()
            last_step = time.monotonic()
        finally:
            robot.close()
        assert not emulator.moving
        stops = [b for t, b in emulator.realtime if t > last_step and b != STATUS_QUERY]
        assert stops == [JOG_CANCEL]


def test_ctrl_c_in_a_step_stops_the_motion_at_once(rig):
    emulator, _ = rig
    with connect(*rig) as robot:
        robot.reset(np.array([[-10.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        fired = []

        def interrupt():
            fired.append(time.monotonic())
            os.kill(os.getpid(), signal.SIGINT)

        threading.Timer(0.25, interrupt).start()
        with pytest.raises(KeyboardInterrupt):
            for _ in range(20):
                robot.step()
        # The jog was cancelled after the signal came: the emulator notes the byte when it
        # reads it, after the backend sent it.
        assert wait_for(
            lambda: any(b == JOG_CANCEL and t >= fired[0] for t, b in emulator.realtime), 5.0
        )
        assert wait_stopped(emulator, 2.0)


def test_a_device_error_stops_motion_and_names_the_error(rig):
    emulator, _ = rig
    with connect(*rig) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        robot.step()
        emulator.faults.error = 20
        try:
            with pytest.raises(HalFault, match=r"error:20 \(unsupported or invalid G-code"):
                for _ in range(5):
                    robot.step()
        finally:
            emulator.faults.error = None
        assert wait_stopped(emulator, 2.0)
        with pytest.raises(HalFault, match="error:20"):  # it stays failed: no silent recovery
            robot.read()


def test_jogs_refused_with_error_8_in_two_timesteps_running_are_a_fault():
    """A jog refused with error:8 once (GRBL ran the one before as a cycle) is skipped and the
    next step carries on; refused step after step, it is a fault that names the code."""
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        robot.step()
        emulator.faults.error = 8
        try:
            with pytest.raises(HalFault, match=r"refused jogs with error:8 .* two timesteps"):
                for _ in range(6):
                    robot.step()
        finally:
            emulator.faults.error = None
        assert robot.stats.refused_jogs >= 2
        assert wait_stopped(emulator, 2.0)


def test_a_device_that_resets_itself_is_a_fault():
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        robot.step()
        emulator.reset_button()
        with pytest.raises(HalFault, match=r"reset itself|ALARM:3 \(reset while moving"):
            for _ in range(3):
                robot.step()
        assert wait_stopped(emulator, 2.0)


@pytest.mark.parametrize(
    "report",
    [
        b"<Jog|FS:3000,0>",  # the MPos field lost
        b"<Jog|MPos:100.000,100.000,0.000|FS:3000,0>",  # an axis lost
        b"<Jog|MPos:100.000,100.000,0.000,0.000,5.000|FS:3000,0>",  # one axis too many
        b"<Jog|MPos:100.000,10k.000,0.000,0.000|FS:3000,0>",  # a byte replaced
    ],
)
def test_a_status_report_that_cannot_be_read_is_skipped_and_three_in_a_row_are_a_fault(rig, report):
    """Line noise can leave a status report without all four axes or with a byte replaced: one
    is counted and skipped (the next poll carries on), three in a row are a fault naming the
    report, never a crash where the position is read."""
    emulator, _ = rig
    with connect(*rig) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        robot.step()
        link = robot.session.link
        link.take_line(report + b"\r\n")  # as the reader thread would take it in
        robot.step()
        assert robot.pose().shape == (1, 3)
        assert robot.stats.skipped_reports == 1
        for _ in range(3):
            link.take_line(report + b"\r\n")
        with pytest.raises(HalFault, match=r"3 status reports in a row .* cannot be read"):
            robot.pose()
        assert wait_stopped(emulator, 2.0)


def test_a_reset_right_after_steps_is_not_cancelled_by_the_watchdog(rig):
    """The watchdog guards the steps' motion: a reset's move, begun within its limit of the last
    step and taking longer, must still reach the start pose."""
    with connect(*rig) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        for _ in range(3):
            robot.step()
        far = np.array([[-12.0, 8.0, -2.0]])  # about 70 mm: over a second at the move feed
        robot.reset(far)
        np.testing.assert_allclose(robot.pose()[0], far[0], atol=0.02)
        assert robot.stats.watchdog_trips == 0


def test_a_reset_waits_as_long_as_the_machine_needs_at_its_own_max_rate():
    """A machine slower than the configured move feed ($110 at 600 mm/min, a fifth of it) still
    reaches a far start pose: the wait is counted at the rate the machine can move."""
    slow = MachineSettings(start=CENTRE, max_rate=(600.0, 600.0, 1000.0, 36000.0))
    with emulated_gantry(settings=slow) as (emulator, camera), connect(emulator, camera) as robot:
        far = np.array([[-15.0, 0.0, 0.0]])
        robot.reset(far)
        np.testing.assert_allclose(robot.pose()[0], far[0], atol=0.02)
        assert not emulator.moving


XYZ_CONFIG = dataclasses.replace(CONFIG, mapping=dataclasses.replace(CONFIG.mapping, pan_axis="Z"))


def test_a_3_axis_grbl_turns_the_pan_with_z():
    """Classic GRBL 1.1h has X, Y and Z only (an A word is error:20): with pan_axis = "Z" the
    head follows the commanded arc and the pan turns on Z."""
    three = MachineSettings(axes="XYZ", start=(200.0, 200.0, 0.0))
    with emulated_gantry(settings=three, config=XYZ_CONFIG) as (emulator, camera):
        with connect(emulator, camera, config=XYZ_CONFIG) as robot:
            robot.reset(np.array([[0.0, 0.0, 0.5]]))
            robot.drive(np.array([[0.3, 0.6]]))  # an arc: the heading turns
            for _ in range(10):
                robot.step()
            assert wait_stopped(emulator, 2.0)
            pose = robot.pose()[0]
            # Idle, the head ends within 0.001 of the commanded pose; on a busy computer (eight
            # of these beside each other on two cores) it was seen up to 0.14 short, with or
            # without a watchdog trip: within one step's travel.
            reach = robot.world.top_speed * robot.world.control_dt
            assert np.hypot(*(pose[:2] - robot._commanded[:2])) < reach
            assert abs(pose[2] - robot._commanded[2]) < 0.1
        assert robot._commanded[2] > 0.6
        jogs = [line for line in emulator.lines if line.startswith("$J=G91")]
        assert jogs and all("Z" in line and "A" not in line for line in jogs)


def test_a_pan_on_an_axis_the_device_does_not_have_is_refused_saying_what_to_set():
    three = MachineSettings(axes="XYZ", start=(200.0, 200.0, 0.0))
    with emulated_gantry(settings=three, config=XYZ_CONFIG) as (emulator, camera):
        with pytest.raises(HalFault, match=r'reports 3 axes \(X, Y, Z\).*pan_axis = "Z"'):
            connect(emulator, camera)  # the default config: the pan on A
        assert not any(line.startswith("$J") for line in emulator.lines)  # nothing moved


def test_a_planner_too_small_for_a_timestep_queued_ahead_is_reported(caplog):
    small = MachineSettings(start=CENTRE, planner_blocks=6)
    with emulated_gantry(settings=small) as (emulator, camera), connect(emulator, camera) as robot:
        assert robot.planner_blocks == 6
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any("the planner holds 6 blocks ($I)" in w and "needs 8" in w for w in warnings)


def test_the_rx_buffer_is_learnt_from_the_device():
    """$I says the device's RX buffer is 64 bytes while the config says 128: character counting
    uses the device's, so nothing it is sent overflows."""
    small = MachineSettings(start=CENTRE, rx_buffer=64)
    with emulated_gantry(settings=small) as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.array([[1.0, -0.5]]))
        for _ in range(10):
            robot.step()
        assert emulator.overflows == 0
        np.testing.assert_allclose(robot.pose()[0], robot._commanded, atol=0.5)


def test_after_a_limit_alarm_close_returns_promptly_with_a_soft_reset():
    """After ALARM:1 GRBL answers nothing, not even a status query, until a soft reset: close()
    resets it, returns and releases the backend; the device stays locked in Alarm."""
    with emulated_gantry() as (emulator, camera):
        robot = connect(emulator, camera)
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        robot.step()
        emulator.alarm(1)
        with pytest.raises(HalFault, match=r"ALARM:1 \(hard limit"):
            for _ in range(20):
                robot.step()
        began = time.monotonic()
        robot.close()
        took = time.monotonic() - began
        assert robot.closed
        assert any(b == SOFT_RESET for t, b in emulator.realtime if t >= began)
        assert emulator.state == "Alarm"  # never unlocked behind the user's back
        # Promptly: within the waits the config allows, not after a stop that cannot come.
        limit = CONFIG.serial.answer_timeout + CONFIG.serial.banner_timeout
        assert took < limit, took


def test_a_device_deaf_after_a_repeated_cancel_is_woken_by_a_cycle_start():
    """A GRBL 1.1h fed a second jog cancel while the first decelerates answers status queries
    but takes no lines (the emulator has the firmware's fault): the backend finds it out within
    the answer timeout, wakes it with a cycle start, and the steps go on, no reset."""
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        robot.step()
        link = robot.session.link
        link.write(JOG_CANCEL)  # a host that repeats the cancel while the first decelerates
        link.write(JOG_CANCEL)
        assert wait_for(lambda: emulator.machine.deaf, 2.0)
        for _ in range(15):
            robot.step()
        assert not emulator.machine.deaf
        assert robot.stats.deaf_recoveries == 1
        assert any(b == CYCLE_START for _, b in emulator.realtime)
        assert not any(b == SOFT_RESET for t, b in emulator.realtime if t > emulator.run_started)


def test_a_device_that_a_cycle_start_does_not_wake_is_soft_reset_and_named():
    """A line lost on the way leaves one line in flight that no answer will come for: once the
    stream stops long enough for it to be overdue, the device is at rest, the cycle start
    changes nothing, and no unreadable line could have been its answer, so the device is
    soft-reset (no alarm at rest) and the fault named."""
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        port = robot.session.link._serial
        write = port.write
        port.write = len  # a line that never reaches the device
        try:
            robot.session.send(b"$J=G91 X1.000 F600.0\n", np.array([201.0, 200.0, 0.0]))
        finally:
            port.write = write
        for _ in range(3):
            robot.step()  # the answers that come are taken in order: one stays owed
        time.sleep(1.5 * CONFIG.serial.answer_timeout)  # the controller pauses
        with pytest.raises(HalFault, match=r"a cycle start did not wake it.*soft-reset"):
            robot.step()
        assert any(b == CYCLE_START for _, b in emulator.realtime)
        assert emulator.state == "Idle"  # at rest: the reset raised no alarm
        assert wait_stopped(emulator, 1.0)


def test_an_answer_lost_to_line_noise_is_taken_as_answered_once_the_device_rests():
    """An ``ok`` with a byte replaced is skipped, never taken for an ok; one line then stays
    owed. Once the device is at rest with it overdue, the cycle start changes nothing, and the
    unreadable short line is taken as its answer: counted, and the run goes on."""
    with emulated_gantry() as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        link = robot.session.link
        take, garbled = link.take_line, []

        def noisy(raw):
            if raw == b"ok" and not garbled:
                garbled.append(raw)
                raw = b"oX"  # as a noisy line would leave it
            take(raw)

        link.take_line = noisy
        for _ in range(3):
            robot.step()
        time.sleep(1.5 * CONFIG.serial.answer_timeout)  # the controller pauses
        for _ in range(3):
            robot.step()
        stats = robot.stats
        assert garbled and stats.skipped_lines == 1 and stats.lost_answers == 1
        assert not any(b == SOFT_RESET for t, b in emulator.realtime if t > emulator.run_started)


def test_one_cancel_per_stop_keeps_a_deafening_device_answering():
    """The same fault never strikes from the backend's own stops: steps, pauses that let the
    watchdog stop the head, a reset's stop and close()."""
    sluggish = MachineSettings(start=CENTRE, acceleration=(150.0, 150.0, 200.0, 30000.0))
    with emulated_gantry(settings=sluggish) as (emulator, camera):
        with connect(emulator, camera) as robot:
            for start in ([0.0, 0.0, 0.0], [2.0, -1.0, 1.0]):
                robot.reset(np.array([start]))
                robot.drive(np.array([[1.0, 0.7]]))
                for _ in range(6):
                    robot.step()
                time.sleep(0.4)  # the watchdog stops the head
                assert robot.stats.watchdog_trips >= 1
                for _ in range(3):
                    robot.step()
            assert not emulator.machine.deaf
            assert robot.stats.deaf_recoveries == 0
        assert not emulator.machine.deaf


def test_the_wall_keeps_the_head_in_the_arena(rig):
    """A controller cannot drive the head past the wall: the commanded pose is kept inside."""
    emulator, _ = rig
    with connect(*rig) as robot:
        robot.reset(np.array([[16.0, 0.0, 0.0]]))
        robot.drive(np.ones((1, 2)))
        # Two steps reach the wall; the rest push against it. (On a busy computer a late step
        # lets the watchdog stop the head short, and the next step carries on from there.)
        for _ in range(10):
            robot.step()
        assert wait_stopped(emulator, 5.0)
        x, y, _ = robot.pose()[0]
        assert np.hypot(x, y) <= 18.0 + 1e-6
        assert robot.read().tactile[0, 0] == 1  # the front bumper feels the wall
        travel_x = CONFIG.mapping.origin[0] + 18.0 * CONFIG.mapping.scale
        assert emulator.position[0] <= travel_x + 0.002


def test_a_closed_gantry_refuses_and_the_port_is_released(rig):
    emulator, camera = rig
    robot = connect(emulator, camera)
    robot.close()
    with pytest.raises(HalError):
        robot.step()
    # The port is free again: another backend connects.
    connect(emulator, camera).close()


def test_bad_configs_are_refused_before_anything_opens():
    with pytest.raises(ValueError, match="config must be a GantryConfig"):
        GantryBackend("/dev/null", camera=0, calibration=Calibration.emulated(), config={})
    with pytest.raises(ValueError, match="camera_timeout"):
        GantryBackend("/dev/null", camera=0, calibration=Calibration.emulated(), camera_timeout=0)


def test_jog_lines_are_cut_to_the_character_counting_budget(rig):
    """Nothing the backend sends overflows the device's RX buffer (the emulator counts)."""
    emulator, _ = rig
    with connect(*rig) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        rng = np.random.default_rng(3)
        for _ in range(10):
            robot.drive(rng.uniform(-1, 1, (1, 2)))
            robot.step()
    assert emulator.overflows == 0


def test_every_error_and_alarm_code_reaches_the_user_with_its_meaning():
    """Each error:N the device may answer, and each ALARM:N it may raise, ends the run with a
    HalFault that names the code and says what it means (unknown codes say so)."""
    with emulated_gantry() as (emulator, camera), FrameGrabber(camera.url) as grabber:
        for code in [*ERRORS, 99]:
            with connect(emulator, camera, grabber=grabber) as robot:
                emulator.faults.error = code
                try:
                    with pytest.raises(HalFault) as fault:
                        robot.reset(np.array([[1.0, 0.0, 0.0]]))
                finally:
                    emulator.faults.error = None
            assert f"error:{code} ({error_meaning(code)})" in str(fault.value)
        home = _config(on_alarm_at_start="home")
        for code in [*ALARMS, 99]:
            with connect(emulator, camera, grabber=grabber, config=home) as robot:
                emulator.alarm(code)
                deadline = time.monotonic() + 10.0
                with pytest.raises(HalFault) as fault:
                    while time.monotonic() < deadline:
                        robot.pose()
                        time.sleep(0.01)
            assert f"ALARM:{code} ({alarm_meaning(code)})" in str(fault.value)
            assert emulator.state == "Alarm"  # never unlocked behind the user's back


def test_boot_noise_and_startup_block_echoes_do_not_upset_the_connection():
    noisy = MachineSettings(
        start=CENTRE,
        boot_noise=b"ets Jun  8 2016 00:22:57\r\nrst:0x1 (POWERON_RESET)\r\n\xff\xfe\r\nok\r\n",
        startup_blocks=("G21G90",),
    )
    with emulated_gantry(settings=noisy) as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[2.0, 1.0, 0.5]]))
        robot.drive(np.ones((1, 2)))
        robot.step()
        assert robot.pose().shape == (1, 3)


def test_interrupts_that_the_caller_survives_do_not_lose_track_of_the_head():
    """Each interrupt cancels the jog short of its target; the next step must start from where
    the head is, or the arena limits would be checked against positions it never reached."""
    slow = MachineSettings(start=CENTRE, max_rate=(1800.0, 1800.0, 1000.0, 36000.0))
    with emulated_gantry(settings=slow) as (emulator, camera), connect(emulator, camera) as robot:
        robot.reset(np.array([[0.0, 0.0, 0.0]]))
        robot.drive(np.array([[1.0, 1.0]]))
        for _ in range(3):
            threading.Timer(0.15, os.kill, (os.getpid(), signal.SIGINT)).start()
            with pytest.raises(KeyboardInterrupt):
                for _ in range(10):
                    robot.step()
        for _ in range(40):  # on into the wall
            robot.step()
        assert wait_stopped(emulator, 5.0)  # the last jogs run out
        x, y, _, _ = emulator.position
        centre = CONFIG.mapping.origin
        reach = np.hypot(x - centre[0], y - centre[1]) / CONFIG.mapping.scale
        assert reach <= 18.0 + 1e-3
        np.testing.assert_allclose(robot.pose()[0, :2], robot._commanded[:2], atol=0.5)


def test_the_frame_grabber_on_the_emulated_camera_never_repeats_and_recovers(rig):
    """Against the emulator's own MJPEG stream: fresh frames only, of the head's view, and a
    frozen camera that comes back is read again after a reconnect."""
    _, camera = rig
    with FrameGrabber(camera.url, read_timeout=0.3, stall_timeout=0.3, dead_after=5.0) as grabber:
        frames = [grabber.read(timeout=5.0) for _ in range(5)]
        indices = [frame.index for frame in frames]
        assert indices == sorted(set(indices))
        assert frames[0].image.shape == (192, 192, 3)
        assert {0, 255} <= set(np.unique(frames[0].image))  # black wall, white floor
        camera.freeze()
        # A frame or two may be on the way at the freeze; after those, nothing for longer than
        # the read timeout, so the stream is reopened.
        with pytest.raises(HalTimeout):
            for _ in range(10):
                grabber.read(timeout=0.8)
        camera.freeze(False)
        later = grabber.read(timeout=5.0)
        assert later.index > indices[-1] and grabber.reconnects >= 1


def test_machine_settings_that_cannot_keep_up_are_reported(caplog):
    """The device's $110.. rates, $120.. accelerations and $130.. travel are read at connect and
    checked against the configuration and what the controller needs."""
    slow = MachineSettings(
        start=CENTRE,
        max_rate=(1800.0, 6000.0, 1000.0, 36000.0),
        acceleration=(300.0, 1500.0, 200.0, 30000.0),
        max_travel=(300.0, 400.0, 100.0, 1e9),
    )
    with emulated_gantry(settings=slow) as (emulator, camera), connect(emulator, camera) as robot:
        assert robot.machine_settings[110] == 1800.0
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any(
        "$120 (X acceleration) is 300 mm/s^2 but the controller needs 450" in w for w in warnings
    ), warnings
    # 45 mm/s at 300 mm/s^2: 0.15 s of deceleration after the watchdog's cancel.
    assert any("takes 0.150 s to decelerate" in w and "more than 0.05 s" in w for w in warnings), (
        warnings
    )
    assert any(
        "$110 (X max rate) is 1800 mm/min but the controller needs 2700" in w for w in warnings
    ), warnings
    assert any(
        "travel.x spans 400 mm but the machine's $130 max travel is 300" in w for w in warnings
    ), warnings
    assert not any("$111" in w for w in warnings)
