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
  (``serial.on_alarm_at_start``): a lost position, or a lock of unknown cause, needs homing.

The serial link (link.py) reads and acts on what the device sends, streams lines with character
counting and times waits so that a busy computer is not taken for a silent device; this module
decides what the motion is and how to stop it. A device fault noticed while waiting for a camera
frame is the error raised, not the camera's timeout.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import time
from typing import TYPE_CHECKING

import numpy as np

from sagabot.hal.api import Backend, HalError, HalFault, HalTimeout, Sensors
from sagabot.hal.checks import checked_poses
from sagabot.hal.gantry import protocol
from sagabot.hal.gantry.calibration import Calibration, CalibrationError, photo_from_frame
from sagabot.hal.gantry.config import STOPPING_MARGIN, WATCHDOG_LIMIT, GantryConfig
from sagabot.hal.gantry.kinematics import touch, wrap_angle
from sagabot.hal.gantry.link import GrblLink
from sagabot.hal.gantry.motion import jog_lines, plan_step
from sagabot.hal.gantry.watchdog import Watchdog
from sagabot.model.params import MAX_CENTRE_DISTANCE, WorldParams

if TYPE_CHECKING:
    from sagabot.hal.gantry.framegrab import Frame, FrameGrabber

log = logging.getLogger(__name__)

#: How often the watchdog checks, seconds.
_POLL = 0.01
#: A status report older than this is refreshed before it is used as the measured pose.
STATUS_MAX_AGE = 0.05
#: Seconds past the longest deceleration (the slowest axis from its max rate) after which a
#: jog cancel is over: a head still jogging then runs a jog planned after it.
CANCEL_MARGIN = 0.02
#: Seconds between the watchdog's status polls while the head it stopped comes to rest.
_SETTLE_POLL = 0.02
#: Seconds a stop waits for a status report at a time.
_STOP_POLL = 0.1
#: Seconds a stop takes at most, when the device's rates and accelerations are not known.
_DEFAULT_STOP_TIME = 0.5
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
#: Seconds between checks for a device fault while waiting for a camera frame.
_FRAME_SLICE = 0.05
#: The shortest frame wait, seconds: the last slice of camera_timeout still asks the grabber.
_MIN_FRAME_WAIT = 1e-3
#: Seconds connect waits at least for the camera's first frame: a grabber given to the backend
#: may still be opening its source (as long as the frame grabber's own open timeout).
FIRST_FRAME_TIMEOUT = 3.0
#: A reset move may take twice its time at the feeds and this many seconds more (acceleration,
#: a machine slower than its settings) before HalTimeout.
MOVE_SLACK = 2.0
#: Seconds between status polls while a reset move runs to its start pose.
_MOVE_POLL = 0.02
#: Seconds close() waits for the watchdog's thread to end (it wakes every _POLL).
_JOIN_TIMEOUT = 1.0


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
        world: WorldParams | None = None,
        camera_timeout: float = CAMERA_TIMEOUT,
    ) -> None:
        super().__init__(1)
        self.config = GantryConfig() if config is None else config
        self.world = WorldParams() if world is None else world
        if not isinstance(self.config, GantryConfig):
            raise ValueError(f"config must be a GantryConfig, got {type(config).__name__}")
        if not isinstance(self.world, WorldParams):
            raise ValueError(f"world must be a WorldParams, got {type(world).__name__}")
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
        self._refused = False  # in the step under way
        self._refused_steps = 0  # steps running with a refused jog, up to the last one
        self.dry_polls = 0
        self._lead_poll: float | None = None
        # The distance (arena units) between the measured and the commanded position at each
        # read: count, sum, max.
        self._lag = [0, 0.0, 0.0]
        #: A jog cancel has been sent and may still be stopping the head: GRBL 1.1 must not be
        #: sent another (a cancel during a cancel can leave it deaf). When, and after how many
        #: of the link's soft resets (one voids it).
        self._cancel_sent = False
        self._cancel_time = -math.inf
        self._cancel_resets = 0
        #: Where the pan is among a status report's positions (from ``$I``'s AXS where given).
        self._pan_index = self.config.mapping.pan_index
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
        self._watchdog: threading.Thread | None = None
        self.link: GrblLink | None = None
        try:
            self.link = GrblLink(
                port,
                self.config.serial,
                on_fault=self._halt,
                on_status=self._status_seen,
                on_answer=self._answered,
            )
            self._connect()
            self._watchdog = threading.Thread(target=self._watch, name="gantry-watchdog")
            self._watchdog.daemon = True
            self._watchdog.start()
            self._camera(camera)
            self._set_eyes(np.array([0.5]), np.array([0.5]))
        except BaseException:
            self._release()
            raise

    @property
    def machine_settings(self) -> dict[int, float]:
        """The device's $N settings as read at connect ($$)."""
        return self.link.machine_settings

    @property
    def planner_blocks(self) -> int | None:
        """The device's planner blocks, from ``$I`` (None: not reported)."""
        return self.link.build.planner_blocks

    # Bringing the device up.
    def _connect(self) -> None:
        """Soft-reset to learn the device's state, check its axes, unlock or home only as
        configured, read its settings and check them against what the controller needs."""
        self.link.start()
        self._check_axes()
        if self.link.status.state == "Alarm":
            self.link.leave_start_alarm()
        self.link.read_settings()
        self._learn_axes()
        self._check_machine()
        self.link.connected()

    def _learn_axes(self) -> None:
        """Where the pan is, from ``$I``'s AXS line where the device gives one."""
        axes, pan = self.link.build.axes, self.config.mapping.pan_axis
        if axes is None:
            return
        if axes[:2] != "XY" or pan not in axes:
            raise HalFault(
                f"the device on {self.port} has the axes {axes} ($I) but the gantry needs X, Y "
                f"and the pan on {pan} (mapping.pan_axis): set pan_axis under [mapping] to one "
                f"of {list(axes[2:])}"
            )
        self._pan_index = axes.index(pan)

    def _check_axes(self) -> None:
        """HalFault, saying what to set, if the pan axis is not among the device's axes."""
        mapping, count = self.config.mapping, self.link.axes
        have = protocol.MACHINE_AXES[:count]
        if mapping.pan_index < count:
            return
        if count == 3:
            hint = (
                'for a 3-axis GRBL 1.1 whose Z drives the pan, set pan_axis = "Z" under '
                "[mapping] in the gantry config (configs/gantry_xyz.toml is the default one so "
                "changed: sagabot transfer --gantry-config configs/gantry_xyz.toml; README: "
                '"A 3-axis GRBL 1.1")'
            )
        else:
            hint = f"set pan_axis under [mapping] to one of {[a for a in have if a in 'ZABC']}"
        raise HalFault(
            f"the device on {self.port} reports {count} axes ({', '.join(have)}) but the pan "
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
                f"gantry: ${key} ({axis} {what}) is {have:g} {unit} but the controller needs "
                f"{need:g}: the head will lag the controller"
            )
        settings = self.machine_settings
        blocks, jogs = self.planner_blocks, self.config.motion.jogs_per_step
        if blocks is not None and blocks < 2 * jogs:
            log.warning(
                f"gantry: the planner holds {blocks} blocks ($I) but a timestep queued ahead of "
                f"the one running needs {2 * jogs} (twice motion.jogs_per_step = {jogs}): jogs "
                "will wait for room and the head lag"
            )
        decel = self._top_speed_stop()
        if decel > STOPPING_MARGIN:
            stopped = self.config.motion.watchdog + decel
            log.warning(
                f"gantry: the head takes {decel:.3f} s to stop from the robot's top speed at the "
                f"machine's accelerations ($120..): the watchdog stops it {stopped:.2f} s after "
                f"the last step's jogs, not within {WATCHDOG_LIMIT:g} s"
            )
        travel = self.config.travel
        for axis, key, (low, high) in (("x", 130, travel.x), ("y", 131, travel.y)):
            if key in settings and high - low > settings[key] + 1e-6:
                log.warning(
                    f"gantry: travel.{axis} spans {high - low:g} mm but the machine's ${key} max "
                    f"travel is {settings[key]:g} mm"
                )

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
        from sagabot.hal.gantry.framegrab import FrameGrabber

        if isinstance(camera, FrameGrabber):
            self._grabber = camera
        else:
            self._grabber = FrameGrabber(camera, read_timeout=self.camera_timeout)
            self._owns_grabber = True
        frame = self._grabber.read(timeout=max(self.camera_timeout, FIRST_FRAME_TIMEOUT))
        self._check_frame(frame)

    def _check_frame(self, frame: Frame) -> None:
        c = self.calibration
        if frame.image.shape[:2] != (c.height, c.width):
            h, w = frame.image.shape[:2]
            raise HalFault(
                f"the camera gives {w} x {h} frames but the calibration is for "
                f"{c.width} x {c.height}: wrong camera or wrong calibration file"
            )

    # What the link tells.
    def _status_seen(self, status: protocol.Status) -> None:
        """Each status report, as the reader takes it in (under the link's lock)."""
        if status.state != "Jog":
            self._cancel_sent = False  # a cancel, if any, is over

    def _answered(self, sent: bytes, line: protocol.Line) -> bool:
        """Each answer, as the reader takes it in (under the link's lock); whether an error
        is dealt with here. GRBL that started the jog before as a cycle (the planner ran dry
        while it was planned) refuses a step's jogs ($J=G91; a reset's move is G53) with error:8
        until that ends: nothing moved that was not commanded, and the next step stops the
        cycle and carries on from where the head is."""
        if not (line.kind == "error" and line.code == 8 and sent.startswith(b"$J=G91")):
            return False
        self.refused_jogs += 1
        self._refused = True
        self._tripped = True
        log.info("gantry: jog refused while a cycle ran (error:8): %s", sent)
        return True

    def _raise_fault(self) -> None:
        self.link.raise_fault()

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
        if self.link.lost or self.link is None:
            return
        with self.link.cond:
            if self.link.resetting:
                return
            status, now = self.link.status, time.monotonic()
            if self._cancel_sent and self.link.resets != self._cancel_resets:
                self._cancel_sent = False  # a soft reset since has stopped everything
            if self._cancel_sent:
                over = self._cancel_time + self._stop_time() + CANCEL_MARGIN
                jogging = status is not None and status.state == "Jog"
                if not (now > over and jogging and self.link.status_time > over):
                    return
            run = status is not None and status.state == "Run"
            self._cancel_sent = not run
            self._cancel_time = now
            self._cancel_resets = self.link.resets
        with contextlib.suppress(HalFault):
            self.link.write(protocol.FEED_HOLD if run else protocol.JOG_CANCEL)

    def _measured(self, max_age: float = STATUS_MAX_AGE) -> np.ndarray:
        """(3,) measured machine X, Y, A, from a status report at most ``max_age`` s old."""
        status = self.link.status
        if status is None or time.monotonic() - self.link.status_time > max_age:
            status = self.link.poll()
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
            if self._motion_watch.in_step or self.link.fault is not None or self.link.resetting:
                settling = False  # the step (or the fault's handling) stops the head itself
                continue
            with self.link.cond:
                status, fresh = self.link.status, self.link.status_time > last_poll
                done = fresh and status.state in ("Idle", "Alarm") and not self.link.pending
            if done:
                settling = False
            elif fresh and status.state in ("Jog", "Run"):
                self._cancel()  # nothing while the last cancel is still stopping the head
            if time.monotonic() - last_poll >= _SETTLE_POLL:
                last_poll = time.monotonic()
                with contextlib.suppress(HalFault):
                    self.link.write(protocol.STATUS_QUERY)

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
                status = self.link.poll(_STOP_POLL, faults=False)
            now = time.monotonic()
            state = "unknown (no status report could be read)"
            if status is None:
                # Silent since we began to ask, not merely garbled (or not asked for a while).
                quiet = now - max(self.link.last_line, started) >= self.config.serial.answer_timeout
                if self.link.critical or quiet:
                    self._reset_to_stop("it sends nothing, not even a status report")
                    return
            else:
                state = status.state
                if status.substate is not None:
                    state = f"{status.state}:{status.substate}"
                if state in ("Idle", "Alarm", "Hold:0"):
                    if self.link.pending and self.link.deafened():
                        return  # soft-reset, and the fault recorded
                    if self.link.pending:
                        continue  # their answers come; a jog they start is cancelled in turn
                    if state == "Hold:0":
                        self._reset_to_stop("a held cycle is flushed so (stopped: no alarm)")
                    return
                if state == "Run":  # a jog cancel does nothing to a cycle
                    self.link.write(protocol.FEED_HOLD)
            if now > deadline:
                escalations += 1
                deadline = now + patience
                if escalations == 1:
                    self.link.write(protocol.FEED_HOLD)
                else:
                    self._reset_to_stop(
                        f"it did not stop (state {state}) after a jog cancel and a feed hold"
                    )
                    self.link.fail(
                        HalFault(
                            f"the gantry on {self.port} did not report stopping (state {state}) "
                            "after a jog cancel and a feed hold; it was soft-reset, which stops "
                            "the steppers at once: its position may be lost, home it ($H)"
                        )
                    )
                    return

    def _reset_to_stop(self, why: str) -> None:
        """Soft-reset the device to stop it; HalTimeout if not even that gets an answer."""
        if not self.link.soft_reset(why):
            raise HalTimeout(
                f"the gantry on {self.port} sent no banner within "
                f"{self.config.serial.banner_timeout:g} s of a soft reset ({why}): it may still "
                "be moving, use its emergency stop"
            )

    def _top_speed_stop(self) -> float:
        """Seconds the head takes to stop from the robot's top speed and turn rate at the
        machine's accelerations ($120..), where they are known."""
        m, w, found = self.config.mapping, self.world, self.machine_settings
        speed, turn = w.top_speed * m.scale, math.degrees(2.0 * w.top_speed / w.wheel_base)
        speeds = {0: speed, 1: speed, self._pan_index: turn}
        times = [v / found[120 + i] for i, v in speeds.items() if found.get(120 + i, 0) > 0]
        return max(times, default=0.0)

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
            pan = self.config.mapping.pan_axis
            self.link.send(protocol.jog_to(*target, feed=feed, pan_axis=pan))
            allowed = 2.0 * seconds + MOVE_SLACK
            deadline = time.monotonic() + allowed
            while np.abs(self._measured(max_age=0.0) - target).max() > ARRIVED or (
                self.link.status.state != "Idle"
            ):
                if time.monotonic() > deadline:
                    raise HalTimeout(
                        f"the gantry did not reach the start pose {list(pose)} within "
                        f"{allowed:.1f} s"
                    )
                time.sleep(_MOVE_POLL)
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
        self._refused_steps = self._refused_steps + 1 if self._refused else 0
        self._refused = False
        if self._refused_steps >= 2:
            error = HalFault(
                f"the gantry on {self.port} refused jogs with error:8 "
                f"({protocol.error_meaning(8)}) in two timesteps running: it is not idle or "
                "jogging, and its state does not say why"
            )
            self.link.fail(error)
            raise error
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
        self.link.check_answers()
        for line in lines:
            self.link.send(line)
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
            self.link.check_answers()
            if not polled and left <= _POLL_LEAD:
                if moving:
                    self._lead_poll = time.monotonic()
                self.link.write(protocol.STATUS_QUERY)
                polled = True
            time.sleep(min(left, _POLL))
        self._tick = deadline
        self._step_end = time.monotonic()
        self._raise_fault()

    def _count_dry(self) -> None:
        """Count the last timestep's lead poll: whether the head had stopped before its end."""
        asked, self._lead_poll = self._lead_poll, None
        status = self.link.status
        if asked is None or status is None or self.link.status_time < asked:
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
            wait = min(max(left, _MIN_FRAME_WAIT), _FRAME_SLICE)
            try:
                frame = self._grabber.read(timeout=wait, newer_than=self._frame_index)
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

    def _check_link(self) -> None:
        """Raise a device fault if there is one, asking for a status report to find out; a
        device that merely does not answer in time is left to the error at hand."""
        self._raise_fault()
        with contextlib.suppress(HalTimeout):
            self.link.poll()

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
            if not self.link.lost:
                raise
        except HalTimeout as error:
            if self.link.fault is None:
                raise
            # Over a link that broke the run, the stop may be unconfirmable: say both.
            raise HalTimeout(f"{error}; this after the fault: {self.link.fault}") from error
        if self.link.lost:
            log.error(
                "gantry link lost: motion could not be stopped from here; the device stops "
                "when its planner runs dry (at most one control timestep of jogs)"
            )
        self._release()

    def _release(self) -> None:
        self._threads_stop.set()
        thread = self._watchdog
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=_JOIN_TIMEOUT)
        if self.link is not None:
            self.link.close()
        if self._grabber is not None and self._owns_grabber:
            self._grabber.close()
