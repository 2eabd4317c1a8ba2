"""The gantry backend: the HAL API over a GRBL 1.1 / grblHAL cartesian gantry and a camera.

Motion: the controller's wheel commands go through the wheeled robot's kinematics (kinematics.py:
same wheel base and top speed as the simulator); the resulting pose is followed by the gantry's X
and Y axes and the camera's pan axis (A, B, C or Z: the mapping in config.py). Each control
timestep is cut into a few short incremental ``$J=G91`` jogs (motion.py), streamed with character
counting, and paced by the wall clock. Sensing: the photoreceptors are read off the camera frame
at the projected sample directions (calibration.py); bumpers and whiskers come from the measured
pose and the arena's geometry.

Safety, in this code and not only in the firmware:

* no target outside the configured travel or the arena is ever sent (checked before any line of
  a step goes out);
* a watchdog cancels the jog when no new step's jogs follow the last ones sent for
  ``motion.watchdog`` seconds, and never inside a step() (one that waits for room in the device's
  buffer is still commanding: hal/gantry/watchdog.py); the next step continues from where the head
  stopped;
* motion is stopped (jog cancel; a feed hold if the head keeps moving) on close(), on every
  exception in the backend's calls (Ctrl-C included), and as soon as the device reports an error
  or an alarm, sends something we cannot parse, resets itself, or the link breaks; the call that
  notices raises :class:`hal.api.HalFault` with the meaning of the code;
* an alarm is never cleared by us after connect; at connect only as configured
  (``serial.on_alarm_at_start``), and a lost position (ALARM:1 or 3) always needs homing.

Timeouts on a busy computer: a wait for the device (an answer, a status report, room in its
buffer) times out only once the reader thread has taken in everything the device sent before the
deadline, so a reader that the operating system did not run for a while is not mistaken for a
silent device; and a device fault noticed while waiting for a camera frame is the error raised,
not the camera's timeout.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import os
import threading
import time
from typing import TYPE_CHECKING

import numpy as np
import serial

from hal.api import Backend, HalError, HalFault, HalTimeout, Sensors
from hal.checks import checked_poses
from hal.gantry import protocol
from hal.gantry.calibration import Calibration, CalibrationError, photo_from_frame
from hal.gantry.config import GantryConfig
from hal.gantry.kinematics import touch, wrap_angle
from hal.gantry.motion import jog_lines, plan_step
from hal.gantry.watchdog import Watchdog
from model.config import MAX_CENTRE_DISTANCE, WorldConfig

if TYPE_CHECKING:
    from hal.gantry.framegrab import Frame, FrameGrabber

log = logging.getLogger(__name__)

#: How often the reader thread wakes without data, and the watchdog checks, seconds.
_POLL = 0.01
#: A status report older than this is refreshed before it is used as the measured pose.
STATUS_MAX_AGE = 0.05
#: Alarms after which the machine's position is lost: only homing makes it trustworthy again.
POSITION_LOST_ALARMS = frozenset({1, 3, 6, 7, 8, 9, 10, 11})
#: Alarms after which GRBL answers nothing, not even a status query, until a soft reset.
CRITICAL_ALARMS = frozenset({1, 2})
#: Soft resets sent, banner_timeout / RESET_TRIES apart, before a device is given up as silent.
RESET_TRIES = 3
#: Seconds past the longest deceleration (the slowest axis from its max rate) after which a
#: jog cancel is over: a head still jogging then runs a jog planned after it.
CANCEL_MARGIN = 0.05
#: Seconds between the watchdog's status polls while the head it stopped comes to rest.
_SETTLE_POLL = 0.05
#: Seconds a stop waits for a status report at a time.
_STOP_POLL = 0.1
#: Seconds a stop takes at most, when the device's rates and accelerations are not known.
_DEFAULT_STOP_TIME = 0.5
#: Seconds without a line from the device after its reset banner before connecting goes on.
QUIET = 0.1
#: Seconds a homing cycle at connect may take.
HOMING_TIMEOUT = 60.0
#: A reset move has arrived when every axis is within this of its target (mm, degrees).
ARRIVED = 0.01
#: Seconds a step's read() waits for a new camera frame, by default.
CAMERA_TIMEOUT = 1.0
#: Seconds a stop may take before a feed hold follows the jog cancel, and before giving up.
STOP_TIMEOUT = 1.0
#: A reset turns the pan back toward its offset once it has wound up more than this, radians
#: (two turns), so that a controller that keeps spinning never runs A out of travel.
PAN_UNWIND = 4 * math.pi
#: Seconds before the end of a control timestep at which the status is polled.
_POLL_LEAD = 0.02
#: Seconds past a deadline that a wait gives the reader thread to take in what the device has
#: sent; a reader that stays behind for longer is an error of its own.
READER_GRACE = 5.0
#: Seconds between checks for a device fault while waiting for a camera frame.
_FRAME_SLICE = 0.05


class GantryBackend(Backend):
    """One robot on a GRBL gantry, seen through a camera.

    Args:
      port: the serial port (a device path, or any pyserial URL such as ``socket://host:port``).
      camera: a FrameGrabber, or a source for one (device index, file, URL).
      calibration: the camera's calibration (or the path of its file).
      config: the gantry's configuration (``configs/gantry.toml``); defaults to GantryConfig().
      world: the simulated robot whose kinematics the gantry follows (wheel base, top speed).
      camera_timeout: seconds to wait for a camera frame.

    Raises:
      HalFault, HalTimeout: the device or the camera cannot be brought up; nothing is left open.
    """

    pose_source = "measured"

    def __init__(
        self,
        port: str,
        *,
        camera: FrameGrabber | int | str,
        calibration: Calibration | str | os.PathLike[str],
        config: GantryConfig | None = None,
        world: WorldConfig | None = None,
        camera_timeout: float = CAMERA_TIMEOUT,
    ) -> None:
        super().__init__(1)
        self.config = GantryConfig() if config is None else config
        self.world = WorldConfig() if world is None else world
        if not isinstance(self.config, GantryConfig):
            raise ValueError(f"config must be a GantryConfig, got {type(config).__name__}")
        if not isinstance(self.world, WorldConfig):
            raise ValueError(f"world must be a WorldConfig, got {type(world).__name__}")
        if not camera_timeout > 0:
            raise ValueError(f"camera_timeout must be > 0 seconds, got {camera_timeout!r}")
        if not isinstance(calibration, Calibration):
            calibration = Calibration.load(calibration)
        self.calibration = calibration
        self.control_dt = self.config.motion.control_dt
        self.port = port
        self.camera_timeout = camera_timeout
        #: Times the watchdog stopped the head, and control timesteps that ran late.
        self.watchdog_trips = 0
        self.overruns = 0
        #: Status polls taken _POLL_LEAD s before a moving timestep ended, and those of them that
        #: found the head stopped (the planner had run dry: the machine stopped between steps).
        self.lead_polls = 0
        #: Jogs the device refused (error:8) because it ran the one before as a cycle (Run).
        self.refused_jogs = 0
        self._refused = False  # in the last step
        self._refused_before = False  # and in the one before it
        self.dry_polls = 0
        self._lead_poll: float | None = None
        # The distance (arena units) between the measured and the commanded position at each
        # read: count, sum, max.
        self._lag = [0, 0.0, 0.0]
        self._cond = threading.Condition()
        self._write_lock = threading.Lock()
        self._pending: collections.deque[tuple[bytes, float]] = collections.deque()
        self._counter = protocol.CharacterCounter(self.config.serial.rx_buffer)
        self._status: protocol.Status | None = None
        self._status_time = -math.inf
        self._fault: HalError | None = None
        self._link_lost = False
        self._banners = 0
        #: A soft reset of ours is under way: its banner, and what the device says before it,
        #: are expected.
        self._resetting = False
        #: A jog cancel has been sent and no status report since has shown the state leave Jog:
        #: GRBL 1.1 must not be sent another (a cancel during a cancel can leave it deaf).
        self._cancel_sent = False
        self._cancel_time = -math.inf
        #: The device raised ALARM:1 or 2 and answers nothing, not even ``?``, until reset.
        self._critical = False
        #: The device's planner blocks, from ``$I`` (None: not reported).
        self.planner_blocks: int | None = None
        #: Where the pan is among a status report's positions (from ``$I``'s AXS where given).
        self._pan_index = self.config.mapping.pan_index
        self._messages: list[str] = []  # the [...] lines while connecting
        #: The device's $N settings as read at connect ($$).
        self.machine_settings: dict[int, float] = {}
        self._last_line = time.monotonic()
        #: When the reader thread last found nothing more to take in from the link: everything
        #: the device sent before then has been read and acted on.
        self._drained_at = -math.inf
        self._wco: tuple[float, ...] | None = None
        self._axes = 0  # how many axes the device's status reports give, learnt at connect
        self._alarms: list[int] = []
        self._connecting = True
        self._motion_watch = Watchdog(self.config.motion.watchdog)
        self._tripped = False
        self._was_reset = False
        self._frame_index = 0
        self._step_end = -math.inf
        self._motors = np.zeros(2)
        self._commanded = np.zeros(3)
        self._heading = 0.0
        self._target = np.zeros(3)
        self._tick = time.monotonic()
        self._pixels = None
        self._threads_stop = threading.Event()
        self._grabber: FrameGrabber | None = None
        self._owns_grabber = False
        self._link = None
        try:
            self._link = self._open(port)
            self._link.reset_input_buffer()  # what the device said before we came is stale
            self._reader = threading.Thread(target=self._read_loop, name="gantry-reader")
            self._reader.daemon = True
            self._reader.start()
            self._connect()
            self._watchdog = threading.Thread(target=self._watch, name="gantry-watchdog")
            self._watchdog.daemon = True
            self._watchdog.start()
            self._camera(camera)
            self._set_eyes(np.array([0.5]), np.array([0.5]))
        except BaseException:
            self._release()
            raise

    # Bringing the device up.
    def _open(self, port: str) -> serial.SerialBase:
        try:
            link = serial.serial_for_url(port, self.config.serial.baud, timeout=_POLL)
            # A device that stops reading must not block a write (a stop included) for ever.
            link.write_timeout = self.config.serial.answer_timeout
            return link
        except (serial.SerialException, OSError, ValueError) as error:
            raise HalFault(f"cannot open the gantry's serial port {port!r}: {error}") from error

    def _connect(self) -> None:
        """Soft-reset to learn the device's state, then unlock or home only as configured."""
        s = self.config.serial
        self._write(protocol.SOFT_RESET)
        self._wait(lambda: self._banners > 0, s.banner_timeout,
                   f"no GRBL banner from {self.port} within {s.banner_timeout:g} s of a soft "
                   f"reset: is a GRBL device at {s.baud} baud on this port?")  # fmt: skip
        # Let the reset's output (ALARM:3, messages, a banner that crossed our reset) settle.
        deadline = time.monotonic() + s.banner_timeout
        while time.monotonic() - self._last_line < QUIET and time.monotonic() < deadline:
            time.sleep(_POLL)
        with self._cond:  # answers to lines sent before we came are not ours
            self._pending.clear()
            self._counter.reset()
        status = self._poll()
        if status.mpos is None:
            raise HalFault(
                "the device reports work positions (WPos) without a work offset: set $10=1 "
                "so that its status reports give machine positions (MPos)"
            )
        self._axes = len(status.mpos)
        self._check_axes()
        if status.state == "Alarm":
            self._leave_start_alarm()
        self._send(b"$$\n")
        self._wait_answered(timeout=s.answer_timeout)
        with self._cond:
            self._messages.clear()
        self._send(b"$I\n")
        self._wait_answered(timeout=s.answer_timeout)
        self._learn_build()
        self._check_machine()
        self._connecting = False
        self._raise_fault()

    def _leave_start_alarm(self) -> None:
        action = self.config.serial.on_alarm_at_start
        seen = ", ".join(f"ALARM:{c} ({protocol.alarm_meaning(c)})" for c in self._alarms) or (
            "no ALARM line since we connected: locked at power-up with homing enabled, or by an "
            "alarm before a reset (GRBL does not repeat an alarm's cause after a reset: an "
            "ALARM:3 of an earlier session loses the position too)"
        )
        lost = POSITION_LOST_ALARMS.intersection(self._alarms)
        if action == "refuse" or (action == "unlock" and lost):
            if lost:
                why = "its position is lost, so it must be homed"
            else:
                why = "its position is unknown, so it needs homing; nothing is unlocked"
            raise HalFault(
                f"the gantry on {self.port} is in Alarm at connect: {seen}; {why} unless "
                "configured. Check the machine, then home ($H) it yourself, or set "
                'serial.on_alarm_at_start = "home" in the gantry config (sagabot transfer '
                "--on-alarm home)"
                + ("." if lost else '; "unlock" ($X, --on-alarm unlock) if you know where it is.')
            )
        log.warning("gantry in Alarm at connect (%s): %s as configured", seen, action)
        if action == "unlock" and not self._alarms:
            log.warning(
                "gantry: unlocking a lock of unknown cause: the machine position is unknown, "
                "and the soft limits are only as good as where the head really is; home it if "
                "unsure"
            )
        if action == "home":
            self._send(b"$H\n")
            try:
                self._wait_answered(timeout=HOMING_TIMEOUT)
            except BaseException:
                self._write(protocol.SOFT_RESET)  # a feed hold does not stop a homing cycle
                raise
        else:
            self._send(b"$X\n")
            self._wait_answered(timeout=self.config.serial.answer_timeout)
        status = self._poll()
        if status.state == "Alarm":
            codes = ", ".join(f"ALARM:{c}" for c in self._alarms) or "no alarm code"
            raise HalFault(f"the gantry stayed in Alarm after {action} ({codes} seen)")

    def _learn_build(self) -> None:
        """What ``$I`` told: the RX buffer and planner sizes, and where the axes are."""
        try:
            info = protocol.parse_build_info(self._messages)
        except ValueError as error:
            raise HalFault(f"the gantry on {self.port}: {error}") from error
        rx = info.rx_buffer
        if rx is not None and rx != self.config.serial.rx_buffer:
            log.info(
                "gantry: the device's RX buffer is %d bytes ($I), not serial.rx_buffer = %d: "
                "using the device's", rx, self.config.serial.rx_buffer
            )  # fmt: skip
        if rx is not None:
            with self._cond:
                self._counter = protocol.CharacterCounter(rx)
        self.planner_blocks = info.planner_blocks
        pan = self.config.mapping.pan_axis
        if info.axes is not None:
            if info.axes[:2] != "XY" or pan not in info.axes:
                raise HalFault(
                    f"the device on {self.port} has the axes {info.axes} ($I) but the gantry "
                    f"needs X, Y and the pan on {pan} (mapping.pan_axis): set pan_axis under "
                    f"[mapping] to one of {list(info.axes[2:])}"
                )
            self._pan_index = info.axes.index(pan)

    def _check_axes(self) -> None:
        """HalFault, saying what to set, if the pan axis is not among the device's axes."""
        mapping = self.config.mapping
        have = protocol.MACHINE_AXES[: self._axes]
        if mapping.pan_index < self._axes:
            return
        if self._axes == 3:
            hint = (
                'for a 3-axis GRBL 1.1 whose Z drives the pan, set pan_axis = "Z" under '
                '[mapping] in the gantry config (README: "A 3-axis GRBL 1.1")'
            )
        else:
            hint = f"set pan_axis under [mapping] to one of {[a for a in have if a in 'ZABC']}"
        raise HalFault(
            f"the device on {self.port} reports {self._axes} axes ({', '.join(have)}) but the pan "
            f"is configured on {mapping.pan_axis} (mapping.pan_axis): {hint}"
        )

    def _check_machine(self) -> None:
        """Warn where the device's own settings cannot give what the configuration asks: max
        rates ($110.., units/min) below the robot's top speed and turn rate, accelerations
        ($120.., units/s^2) that cannot reach them within one control timestep (the head would
        lag the controller), or max travel ($130..) shorter than our own travel (the firmware
        would refuse moves)."""
        for key, axis, what, need, have, unit in self._shortfalls():
            log.warning(
                "gantry: $%d (%s %s) is %g %s but the controller needs %g: the head will lag "
                "the controller", key, axis, what, have, unit, need
            )  # fmt: skip
        settings = self.machine_settings
        for axis, key, (low, high) in (("X", 130, self.config.travel.x),
                                       ("Y", 131, self.config.travel.y)):  # fmt: skip
            if key in settings and high - low > settings[key] + 1e-6:
                log.warning(
                    "gantry: travel.%s spans %g mm but the machine's $%d max travel is %g mm",
                    axis.lower(), high - low, key, settings[key],
                )  # fmt: skip

    def _shortfalls(self) -> list[tuple[int, str, str, float, float, str]]:
        """The device's rate and acceleration settings that fall short of the controller's
        needs: (setting, axis, what, needed, set, unit) each. The top speed and turn rate need
        $110, $111 and the pan's max rate; reaching them from rest within one control timestep
        needs the accelerations."""
        m, w, dt = self.config.mapping, self.world, self.config.motion.control_dt
        speed = w.top_speed * m.scale  # mm/s
        turn = math.degrees(2.0 * w.top_speed / w.wheel_base)  # degrees/s
        pan = self._pan_index
        wanted = [
            (110, "X", "max rate", speed * 60.0, "mm/min"),
            (111, "Y", "max rate", speed * 60.0, "mm/min"),
            (110 + pan, m.pan_axis, "max rate", turn * 60.0, "degrees/min"),
            (120, "X", "acceleration", speed / dt, "mm/s^2"),
            (121, "Y", "acceleration", speed / dt, "mm/s^2"),
            (120 + pan, m.pan_axis, "acceleration", turn / dt, "degrees/s^2"),
        ]
        settings = self.machine_settings
        return [
            (key, axis, what, need, settings[key], unit)
            for key, axis, what, need, unit in wanted
            if key in settings and settings[key] < need - 1e-9
        ]

    def _camera(self, camera: FrameGrabber | int | str) -> None:
        from hal.gantry.framegrab import FrameGrabber

        if isinstance(camera, FrameGrabber):
            self._grabber = camera
        else:
            self._grabber = FrameGrabber(camera, read_timeout=self.camera_timeout)
            self._owns_grabber = True
        frame = self._grabber.read(timeout=max(self.camera_timeout, 3.0))
        self._check_frame(frame)

    def _check_frame(self, frame: Frame) -> None:
        c = self.calibration
        if frame.image.shape[:2] != (c.height, c.width):
            h, w = frame.image.shape[:2]
            raise HalFault(
                f"the camera gives {w} x {h} frames but the calibration is for "
                f"{c.width} x {c.height}: wrong camera or wrong calibration file"
            )

    # The link: one reader thread parses everything the device sends.
    def _read_loop(self) -> None:
        buffer = bytearray()
        while not self._threads_stop.is_set():
            try:
                data = self._link.read(max(1, self._link.in_waiting))
                checked = time.monotonic()
                drained = not self._link.in_waiting
            except (serial.SerialException, OSError, TypeError, AttributeError) as error:
                if not self._threads_stop.is_set():
                    self._link_lost = True
                    self._fail(HalFault(f"the serial link to {self.port} broke: {error}"))
                return
            buffer += data
            while b"\n" in buffer:
                raw, _, rest = bytes(buffer).partition(b"\n")
                buffer = bytearray(rest)
                self._on_line(raw)
            if drained:
                with self._cond:
                    self._drained_at = checked
                    self._cond.notify_all()

    def _on_line(self, raw: bytes) -> None:
        problem = self._classify_line(raw)
        if problem is not None:
            self._fail(problem)

    def _classify_line(self, raw: bytes) -> HalError | None:
        """Act on one line from the device; what is wrong with it, if anything. Until the
        connection is up, what the device says before our reset's banner is ignored."""
        self._last_line = time.monotonic()
        try:
            text = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            text = None
        if not text:
            if text is None and not self._connecting:
                return HalFault(f"garbled bytes from the device: {raw!r}")
            return None
        line = protocol.classify(text)
        with self._cond:
            self._cond.notify_all()
            if line.kind == "banner":
                self._banners += 1
                if self._resetting:
                    self._resetting = False
                    self._critical = False
                    return None
                if not self._connecting:
                    return HalFault(
                        f"the device reset itself ({text!r}): queued motion was dropped and its "
                        "position may be lost"
                    )
                return None
            if line.kind == "alarm" and (self._connecting or self._resetting):
                self._alarms.append(line.code)  # GRBL reports ALARM:3 before its banner
                return None
            if self._connecting and self._banners == 0:
                return None  # boot noise or the end of someone else's session
            if line.kind in ("ok", "error"):
                if not self._pending:
                    if self._connecting or self._resetting:
                        return None  # the answer to a line our reset has voided
                    return HalFault(f"{text!r} arrived with no line in flight: stream lost")
                sent, _ = self._pending.popleft()
                self._counter.answered()
                jog = sent.startswith(b"$J=G91")  # a step's (a reset's move is G53)
                if jog and line.kind == "error" and line.code == 8:
                    # GRBL started the jog before it as a cycle (the planner ran dry while it
                    # was planned): it refuses jogs until that ends. Nothing moved that was not
                    # commanded; the next step stops the cycle and carries on from the head.
                    self.refused_jogs += 1
                    self._refused = True
                    self._tripped = True
                    log.info("gantry: jog refused while a cycle ran (error:8): %s", sent)
                    return None
                if line.kind == "error":
                    return HalFault(
                        f"the device answered error:{line.code} "
                        f"({protocol.error_meaning(line.code)}) to {sent.decode().strip()!r}"
                    )
            elif line.kind == "status":
                try:
                    status = protocol.parse_status(text, wco=self._wco)
                except ValueError as error:
                    return HalFault(f"garbled status report from the device: {error}")
                if "WCO" in status.fields:
                    self._wco = tuple(float(v) for v in status.fields["WCO"].split(","))
                if self._axes and (status.mpos is None or len(status.mpos) != self._axes):
                    return HalFault(
                        f"garbled status report from the device: {text!r} gives no machine "
                        f"position of {self._axes} axes"
                    )
                self._status = status
                self._status_time = time.monotonic()
                if status.state != "Jog":
                    self._cancel_sent = False  # a cancel, if any, is over
            elif line.kind == "alarm":
                self._alarms.append(line.code)
                self._critical = line.code in CRITICAL_ALARMS
                return HalFault(
                    f"the device raised ALARM:{line.code} ({protocol.alarm_meaning(line.code)}); "
                    "it is locked until an operator unlocks ($X) or homes ($H) it - never "
                    "done automatically"
                )
            elif line.kind in ("message", "startup"):
                log.info("gantry: %s", text)
                if self._connecting and line.kind == "message":
                    self._messages.append(text)
            elif line.kind == "setting":
                key, _, value = text[1:].partition("=")
                with contextlib.suppress(ValueError):
                    self.machine_settings[int(key)] = float(value)
            elif not self._connecting:
                return HalFault(f"unexpected line from the device (garbled?): {text!r}")
        return None

    def _fail(self, error: HalError) -> None:
        """Record the first fault, stop the motion at once, wake every waiter."""
        with self._cond:
            if self._fault is None:
                self._fault = error
                log.info("gantry fault: %s", error)  # the next call raises it
            self._cond.notify_all()
        self._halt()

    def _raise_fault(self) -> None:
        if self._fault is not None:
            raise self._fault

    def _write(self, data: bytes) -> None:
        with self._write_lock:
            try:
                self._link.write(data)
            except (serial.SerialException, OSError) as error:
                self._link_lost = True
                raise HalFault(f"the serial link to {self.port} broke: {error}") from error

    def _halt(self) -> None:
        """Stop the motion now (a real-time byte skips the line queue); never raises. The head
        may stop short of the target last sent, so the next step starts from where it is."""
        self._tripped = True
        self._motion_watch.disarm()
        self._cancel()

    def _cancel(self) -> None:
        """One jog cancel per jog: none while one sent may still be stopping the head (GRBL 1.1
        ignores a second at best; a device went deaf to lines after one). Once the longest
        deceleration is over, a head still reported in Jog runs a jog planned after the cancel
        (a line that was waiting for room in the planner runs to the target it was parsed with,
        gnea/grbl#95), and gets a cancel of its own. A jog that GRBL started as a cycle (state
        Run) ignores a jog cancel: it gets a feed hold. Never raises."""
        if self._link_lost or self._link is None:
            return
        with self._cond:
            if self._resetting:
                return
            status, now = self._status, time.monotonic()
            if self._cancel_sent:
                over = self._cancel_time + self._stop_time() + CANCEL_MARGIN
                jogging = status is not None and status.state == "Jog"
                if not (now > over and jogging and self._status_time > over):
                    return
            run = status is not None and status.state == "Run"
            self._cancel_sent = not run
            self._cancel_time = now
        with contextlib.suppress(HalFault):
            self._write(protocol.FEED_HOLD if run else protocol.JOG_CANCEL)

    def _wait(self, ready, timeout: float, message: str, *, faults: bool = True) -> None:
        """Wait until ``ready()`` (under the lock), the timeout (HalTimeout), or, with
        ``faults``, a fault (raised). The timeout holds only once the reader has taken in what
        the device sent before it (:meth:`_overdue`)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                if self._fault is not None and (faults or self._link_lost):
                    raise self._fault
                if ready():
                    return
                if self._overdue(deadline, message):
                    raise HalTimeout(message)
                self._cond.wait(min(max(deadline - time.monotonic(), 0.005), 0.05))

    def _overdue(self, deadline: float, message: str) -> bool:
        """Whether a wait with this deadline has timed out: the deadline has passed and the
        reader has drained the link since, so nothing the device said in time is still unread.
        HalTimeout (naming the reader) if the reader stays behind for ``READER_GRACE``. The
        caller holds the lock."""
        now = time.monotonic()
        if now < deadline:
            return False
        if self._drained_at >= deadline or self._link_lost:
            return True
        if now >= deadline + READER_GRACE:
            raise HalTimeout(
                f"{message}; the gantry's reader thread has not taken in what the device sent for "
                f"{now - max(self._drained_at, deadline - READER_GRACE):.1f} s: is this computer "
                "overloaded?"
            )
        return False

    def _send(self, line: bytes) -> None:
        """Send one line once the device's RX buffer has room for it (character counting)."""
        timeout = self.config.serial.answer_timeout
        for attempt in range(2):
            try:
                with self._cond:
                    # Under the lock, so that no line follows a fault the reader has just seen.
                    self._wait(lambda: self._counter.fits(line), timeout, self._no_answer_message())
                    self._send_now(line)
                    return
            except HalTimeout:
                if attempt:
                    raise
                self._check_answers()  # a deaf device is reset and named; a busy one waited for

    def _send_now(self, line: bytes) -> None:
        """Send a line that fits the device's RX buffer (the caller holds the lock)."""
        self._counter.sent(line)
        self._pending.append((line, time.monotonic()))
        self._write(line)

    def _no_answer_message(self) -> str:
        oldest = self._pending[0][0].decode().strip() if self._pending else "?"
        return (
            f"no answer from the gantry on {self.port} within "
            f"{self.config.serial.answer_timeout:g} s to {oldest!r}"
        )

    def _check_answers(self) -> None:
        """If the oldest unanswered line has waited longer than answer_timeout (and the reader
        has drained the link since): HalTimeout where the device answers no status query
        either; where it does and is moving, the line waits for room in the planner and gets
        one more answer_timeout; a stopped device that takes no lines is soft-reset and the
        fault raised."""
        timeout = self.config.serial.answer_timeout
        with self._cond:
            if not self._pending:
                return
            since = self._pending[0][1]
            message = self._no_answer_message()
            if not self._overdue(since + timeout, message):
                return
        try:
            status = self._poll(min(_STOP_POLL * 2, timeout))
        except HalTimeout:
            raise HalTimeout(message) from None
        if status.state in ("Jog", "Run", "Hold"):
            if time.monotonic() < since + 2 * timeout:
                return
            raise HalTimeout(f"{message}, while the device is in {status.state}")
        if self._deafened():
            self._raise_fault()

    def _wait_answered(self, timeout: float) -> None:
        self._wait(lambda: not self._pending, timeout, self._no_answer_message())

    def _poll(self, timeout: float | None = None, *, faults: bool = True) -> protocol.Status:
        """A fresh status report (``?``), or HalTimeout after ``timeout`` (answer_timeout)."""
        asked = time.monotonic()
        self._write(protocol.STATUS_QUERY)
        timeout = self.config.serial.answer_timeout if timeout is None else timeout
        self._wait(lambda: self._status_time >= asked, timeout,
                   f"no status report from the gantry on {self.port} within {timeout:g} s",
                   faults=faults)  # fmt: skip
        return self._status

    def _measured(self, max_age: float = STATUS_MAX_AGE) -> np.ndarray:
        """(3,) measured machine X, Y, A, from a status report at most ``max_age`` s old."""
        status = self._status
        if status is None or time.monotonic() - self._status_time > max_age:
            status = self._poll()
        mpos = status.mpos
        return np.array([mpos[0], mpos[1], mpos[self._pan_index]])

    def _arena_pose(self, machine: np.ndarray) -> np.ndarray:
        """(3,) arena x, y and wrapped heading of machine X, Y, A."""
        x, y, heading = self.config.mapping.to_arena(machine)
        return np.array([x, y, wrap_angle(heading)])

    def _watch(self) -> None:
        """The watchdog's thread: no new step's jogs for ``motion.watchdog`` seconds after the
        last ones were sent cancels the jog. Until the head has stopped with every line
        answered, or a step takes over, it then watches the status: a jog line that was waiting
        for room in the planner runs after the cancel, to the target it was parsed with
        (gnea/grbl#95), and gets a cancel of its own once the first one is over."""
        settling = False
        last_poll = -math.inf
        while not self._threads_stop.wait(_POLL):
            if self._motion_watch.check(self._halt):
                self.watchdog_trips += 1
                settling = True
                log.info(
                    "gantry watchdog: no new jogs %.2f s after the last step's, jog cancelled",
                    self._motion_watch.limit,
                )
            if not settling:
                continue
            if self._motion_watch.in_step or self._fault is not None or self._resetting:
                settling = False  # the step (or the fault's handling) stops the head itself
                continue
            with self._cond:
                status, fresh = self._status, self._status_time > last_poll
                done = fresh and status.state in ("Idle", "Alarm") and not self._pending
            if done:
                settling = False
            elif fresh and status.state in ("Jog", "Run"):
                self._cancel()  # nothing while the last cancel is still stopping the head
            if time.monotonic() - last_poll >= _SETTLE_POLL:
                last_poll = time.monotonic()
                with contextlib.suppress(HalFault):
                    self._write(protocol.STATUS_QUERY)

    def _stop_and_wait(self) -> None:
        """Stop the motion and wait until the device reports it stopped (Idle, Alarm or
        Hold:0) with every line answered, or has been soft-reset (which stops the steppers at
        once and voids every line in flight).

        One jog cancel per jog (:meth:`_cancel`), and nothing else decided until the state has
        left Jog: lines still in the device's buffer run after a cancel, and their jog is
        cancelled in turn, as is a jog still running after the longest deceleration. A
        jog that GRBL started as a cycle (Run, which ignores a jog cancel) is held, and the hold
        soft-reset once the head has stopped (no alarm, position kept). A device that sends
        nothing for answer_timeout (GRBL after ALARM:1 or 2 answers nothing until reset) is
        soft-reset, and so is one that answers status queries but takes no more lines (the
        fault is recorded). If the head has not stopped STOP_TIMEOUT after any deceleration
        would have ended, a feed hold follows, and after as long again a soft reset: the fault
        is recorded, as the position may be lost. HalTimeout where not even a soft reset gets
        an answer."""
        patience = self._stop_time() + STOP_TIMEOUT
        started = time.monotonic()
        deadline = started + patience
        escalations = 0
        while True:
            self._cancel()
            status = None
            with contextlib.suppress(HalTimeout):
                status = self._poll(_STOP_POLL, faults=False)
            now = time.monotonic()
            state = "unknown (no status report could be read)"
            if status is None:
                # Silent since we began to ask, not merely garbled (or not asked for a while).
                quiet = now - max(self._last_line, started) >= self.config.serial.answer_timeout
                if self._critical or quiet:
                    self._reset_to_stop("it sends nothing, not even a status report")
                    return
            else:
                state = status.state
                if status.substate is not None:
                    state = f"{status.state}:{status.substate}"
                if state in ("Idle", "Alarm", "Hold:0"):
                    if self._pending and self._deafened():
                        return  # soft-reset, and the fault recorded
                    if self._pending:
                        continue  # their answers come; a jog they start is cancelled in turn
                    if state == "Hold:0":
                        self._reset_to_stop("a held cycle is flushed so (stopped: no alarm)")
                    return
                if state == "Run":  # a jog cancel does nothing to a cycle
                    self._write(protocol.FEED_HOLD)
            if now > deadline:
                escalations += 1
                deadline = now + patience
                if escalations == 1:
                    self._write(protocol.FEED_HOLD)
                else:
                    self._reset_to_stop(
                        f"it did not stop (state {state}) after a jog cancel and a feed hold"
                    )
                    self._fail(
                        HalFault(
                            f"the gantry on {self.port} did not report stopping (state {state}) "
                            "after a jog cancel and a feed hold; it was soft-reset, which stops "
                            "the steppers at once: its position may be lost, home it ($H)"
                        )
                    )
                    return

    def _reset_to_stop(self, why: str) -> None:
        """Soft-reset the device to stop it; HalTimeout if not even that gets an answer."""
        if not self._soft_reset(why):
            raise HalTimeout(
                f"the gantry on {self.port} sent no banner within "
                f"{self.config.serial.banner_timeout:g} s of a soft reset ({why}): it may still "
                "be moving, use its emergency stop"
            )

    def _stop_time(self) -> float:
        """Seconds the slowest axis takes to stop from its max rate at its acceleration, from
        the device's settings ($110.., $120..)."""
        found = self.machine_settings
        times = [
            found[110 + i] / 60.0 / found[120 + i]
            for i in (0, 1, self._pan_index)
            if found.get(110 + i, 0) > 0 and found.get(120 + i, 0) > 0
        ]
        return max(times) if times else _DEFAULT_STOP_TIME

    def _soft_reset(self, why: str) -> bool:
        """Soft-reset the device (0x18) and wait for its banner; whether it came. The reset
        voids the device's RX buffer, its planner and every line in flight; it keeps the machine
        position, and raises ALARM:3 only if the head was moving."""
        log.warning("gantry on %s: soft reset: %s", self.port, why)
        with self._cond:
            banners = self._banners
            self._resetting = True
            self._pending.clear()
            self._counter.reset()
            self._cancel_sent = False
        timeout = self.config.serial.banner_timeout / RESET_TRIES
        for _ in range(RESET_TRIES):  # the byte, or the banner, may be lost on the way
            try:
                self._write(protocol.SOFT_RESET)
                self._wait(lambda: self._banners > banners, timeout, "no banner", faults=False)
                break
            except HalTimeout:
                continue
            except HalFault:
                break
        if self._banners == banners:
            with self._cond:
                self._resetting = False
            return False
        # Let what follows the banner (the unlock message, startup blocks) come in.
        deadline = time.monotonic() + self.config.serial.banner_timeout
        while time.monotonic() - self._last_line < QUIET and time.monotonic() < deadline:
            time.sleep(_POLL)
        return True

    def _deafened(self) -> bool:
        """If the oldest line in flight has gone unanswered for ``answer_timeout`` while the
        device is stopped and answers status queries, soft-reset it and record the fault;
        whether it was."""
        with self._cond:
            if not self._pending:
                return False
            sent, since = self._pending[0]
            message = self._no_answer_message()
            if not self._overdue(since + self.config.serial.answer_timeout, message):
                return False
        reset = self._soft_reset(f"no answer to {sent.decode().strip()!r} while stopped")
        error = HalFault(
            f"{message}, though it answers status queries and is not moving: the line was lost on "
            "the way, or the device stopped taking lines (GRBL 1.1 has been seen to after jog "
            "cancels); it was soft-reset"
            + ("" if reset else " but sent no banner after it")
            + ": motion is stopped and the machine position kept"
        )
        self._fail(error)
        return True

    # The HAL API.
    def _reset(self, poses: object, wall_heights: object, seeds: object) -> None:
        poses = checked_poses("poses", poses, 1, MAX_CENTRE_DISTANCE)
        if wall_heights is not None:
            heights = np.atleast_1d(np.asarray(wall_heights, dtype=np.float64))
            if heights.shape != (1,) or not math.isclose(heights[0], self.config.wall_height):
                raise ValueError(
                    f"wall_heights must be the gantry arena's {self.config.wall_height:g} "
                    f"(arena.wall_height in the gantry config) or None, got {wall_heights!r}: "
                    "the gantry cannot change its walls"
                )
        # seeds: the gantry has no noise of its own to seed.
        self._raise_fault()
        self._guarded(self._move_to, poses[0])

    def _reset_feeds(self) -> tuple[float, float]:
        """The X/Y and A feeds (mm/min, degrees/min) a move to a start pose can reach: the
        configured ones, or the machine's own max rates ($110, $111, $113) where lower."""
        m, found = self.config.motion, self.machine_settings
        pan = 110 + self._pan_index
        xy = min([m.move_feed] + [found[k] for k in (110, 111) if found.get(k, 0) > 0])
        a = min([m.pan_feed] + [found[k] for k in (pan,) if found.get(k, 0) > 0])
        return xy, a

    def _move_to(self, pose: np.ndarray) -> None:
        self._motion_watch.disarm()  # the steps are over: the watchdog must not cancel this move
        self._stop_and_wait()
        now = self._measured()
        mapping = self.config.mapping
        current = float(mapping.to_arena(now)[2])
        if abs(current) > PAN_UNWIND:
            current = float(wrap_angle(current))  # unwind a wound-up pan
        heading = current + float(wrap_angle(pose[2] - current))
        target = np.round(mapping.to_machine(pose[:2], heading), 3)
        jog_lines(now, target[None], 1.0, self.config)  # the soft-limit check, nothing sent
        xy = float(np.hypot(*(target[:2] - now[:2])))
        da = abs(float(target[2] - now[2]))
        xy_feed, a_feed = self._reset_feeds()
        seconds = max(xy / xy_feed, da / a_feed) * 60.0
        feed = math.hypot(xy, da) / seconds * 60.0 if seconds > 0 else xy_feed
        if xy > ARRIVED or da > ARRIVED:
            self._send(protocol.jog_to(*target, feed=feed, pan_axis=self.config.mapping.pan_axis))
            deadline = time.monotonic() + 2.0 * seconds + 2.0
            while np.abs(self._measured(max_age=0.0) - target).max() > ARRIVED or (
                self._status.state != "Idle"
            ):
                if time.monotonic() > deadline:
                    raise HalTimeout(
                        f"the gantry did not reach the start pose {list(pose)} within "
                        f"{2.0 * seconds + 2.0:.1f} s"
                    )
                time.sleep(0.02)
        self._commanded = pose.copy()
        self._heading = heading
        self._target = target
        self._motors = np.zeros(2)
        self._tripped = False
        self._was_reset = True
        self._tick = time.monotonic() - self.config.motion.queue_ahead
        self._step_end = time.monotonic()
        self._lead_poll = None

    def _set_eyes(self, mount: np.ndarray, accept: np.ndarray) -> None:
        eyes = (float(mount[0]), float(accept[0]))
        try:  # the far-away directions: what any pose in the arena needs, roughly
            self._pixels = self.calibration.eye_pixels(*eyes)
        except CalibrationError as error:
            raise ValueError(str(error)) from error
        self._eyes = eyes

    def _eye_pixels(self, pose: np.ndarray) -> np.ndarray:
        """The samples' pixels at the measured pose, corrected for the camera's offset from the
        photoreceptors (calibration.py); the far-away ones where a near point leaves the views."""
        try:
            return self.calibration.eye_pixels(
                *self._eyes, pose=pose, wall_height=self.config.wall_height
            )
        except CalibrationError:
            return self._pixels

    def _drive(self, motors: np.ndarray) -> None:
        self._motors = motors[0].copy()

    def _step(self) -> None:
        if not self._was_reset:
            raise HalError("reset() must be called before the first step()")
        self._raise_fault()
        try:
            self._guarded(self._advance)
        finally:
            self._motion_watch.end()

    def _advance(self) -> None:
        m = self.config.motion
        self._motion_watch.begin()  # commanding: waits for a stop the watchdog is making
        if self._refused:
            self._refused = False
            if self._refused_before:
                raise self._fault_now(
                    HalFault(
                        f"the gantry on {self.port} refused jogs with error:8 "
                        f"({protocol.error_meaning(8)}) in two timesteps running: it is not "
                        "idle or jogging, and its state does not say why"
                    )
                )
            self._refused_before = True
        else:
            self._refused_before = False
        if self._tripped:
            # The watchdog stopped the head short of its target (or a jog was refused): carry
            # on from where it is.
            self._stop_and_wait()
            now = self._measured()
            self._commanded = self._arena_pose(now)
            self._heading = float(self.config.mapping.to_arena(now)[2])
            self._target = np.round(now, 3)
            self._tripped = False
            self._tick = time.monotonic() - m.queue_ahead
            self._lead_poll = None
        self._count_dry()
        pose, self._heading, targets = plan_step(
            self._commanded, self._heading, self._motors, config=self.config, world=self.world
        )
        lines = jog_lines(self._target, targets, m.control_dt / m.jogs_per_step, self.config)
        self._check_answers()
        for line in lines:
            self._send(line)
        if lines:
            self._motion_watch.sent()
        self._commanded, self._target = pose, targets[-1]
        self._pace()

    def _pace(self) -> None:
        """Wait for the end of the control timestep (wall clock), polling the status once.

        Timesteps end ``control_dt`` apart, ``motion.queue_ahead`` seconds before the motion
        sent in them has run out (counted from the reset): the next timestep's jogs are queued
        while the machine still runs the last ones, so that its planner does not plan a stop
        between timesteps."""
        deadline = self._tick + self.control_dt
        if time.monotonic() > deadline:
            self.overruns += 1
            deadline = time.monotonic()
        polled = False
        moving = bool(np.any(self._motors != 0))
        while (left := deadline - time.monotonic()) > 0:
            self._raise_fault()
            self._check_answers()
            if not polled and left <= _POLL_LEAD:
                if moving:
                    self._lead_poll = time.monotonic()
                self._write(protocol.STATUS_QUERY)
                polled = True
            time.sleep(min(left, _POLL))
        self._tick = deadline
        self._step_end = time.monotonic()
        self._raise_fault()

    def _count_dry(self) -> None:
        """Count the last timestep's lead poll: whether the head had stopped before its end."""
        asked, self._lead_poll = self._lead_poll, None
        status = self._status
        if asked is None or status is None or self._status_time < asked:
            return
        self.lead_polls += 1
        if status.state == "Idle" or status.feed == 0:
            self.dry_polls += 1

    @property
    def pose_lag(self) -> dict[str, float] | None:
        """How far (arena units) the measured position was from the commanded one at each
        read since connect: mean and max, and the reads counted; None before the first."""
        count, total, most = self._lag
        if not count:
            return None
        return {"mean": total / count, "max": most, "reads": count}

    def _read(self) -> Sensors:
        self._raise_fault()
        return self._guarded(self._sense)

    def _sense(self) -> Sensors:
        frame = self._next_frame()
        self._check_frame(frame)
        pose = self._pose_now()
        if self._was_reset:
            lag = float(np.hypot(*(pose[0, :2] - self._commanded[:2])))
            self._lag = [self._lag[0] + 1, self._lag[1] + lag, max(self._lag[2], lag)]
        pixels = self._eye_pixels(pose[0])
        photo = photo_from_frame(frame.image, pixels, self.calibration.threshold)
        return Sensors(tactile=touch(pose, self.world), photo=photo[None])

    def _next_frame(self) -> Frame:
        """The first frame grabbed after the last control timestep ended, within
        ``camera_timeout``. A device fault that turns up meanwhile is raised instead, and so is
        one that turns up when the link is checked after the camera failed: the device, not the
        camera, is then what stopped the run."""
        deadline = time.monotonic() + self.camera_timeout
        while True:
            self._raise_fault()
            left = deadline - time.monotonic()
            try:
                frame = self._grabber.read(
                    timeout=min(max(left, 1e-3), _FRAME_SLICE), newer_than=self._frame_index
                )
            except HalTimeout as error:
                if left > _FRAME_SLICE:
                    continue
                self._check_link()
                latest = self._grabber.latest
                age = f", last frame {time.monotonic() - latest.time:.2f} s ago" if latest else ""
                raise HalTimeout(
                    f"no new frame from camera source {self._grabber.source!r} within "
                    f"{self.camera_timeout:g} s of the end of the control timestep{age}"
                ) from error
            except HalError:
                self._check_link()
                raise
            self._frame_index = frame.index
            if frame.time >= self._step_end:
                return frame

    def _fault_now(self, error: HalError) -> HalError:
        """Record ``error`` as the backend's fault (stopping the motion) and return it."""
        self._fail(error)
        return error

    def _check_link(self) -> None:
        """Raise a device fault if there is one, asking for a status report to find out; a
        device that merely does not answer in time is left to the error at hand."""
        self._raise_fault()
        with contextlib.suppress(HalTimeout):
            self._poll()

    def _pose_now(self) -> np.ndarray:
        return self._arena_pose(self._measured())[None]

    def _pose(self) -> np.ndarray:
        self._raise_fault()
        return self._guarded(self._pose_now)

    def _guarded(self, call, *args):
        """Run ``call``; on any exception (Ctrl-C included) stop the motion, then re-raise."""
        try:
            return call(*args)
        except BaseException:
            self._halt()
            raise

    def _close(self) -> None:
        try:
            self._stop_and_wait()
        except HalFault:
            if not self._link_lost:
                raise
        except HalTimeout as error:
            if self._fault is None:
                raise
            # Over a link that broke the run, the stop may be unconfirmable: say both.
            raise HalTimeout(f"{error}; this after the fault: {self._fault}") from error
        if self._link_lost:
            log.error(
                "gantry link lost: motion could not be stopped from here; the device stops "
                "when its planner runs dry (at most one control timestep of jogs)"
            )
        self._release()

    def _release(self) -> None:
        self._threads_stop.set()
        for name in ("_watchdog", "_reader"):
            thread = getattr(self, name, None)
            if thread is not None and thread is not threading.current_thread():
                thread.join(timeout=1.0)
        if self._link is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self._link.close()
        if self._grabber is not None and self._owns_grabber:
            self._grabber.close()
