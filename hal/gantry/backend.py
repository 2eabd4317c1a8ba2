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
* motion is stopped on close(), on every exception in the backend's calls (Ctrl-C included), and
  as soon as the device reports an error or an alarm, resets itself, or the link breaks; the call
  that notices raises ``hal.api.HalFault`` with the meaning of the code;
* an alarm is never cleared by us after connect; at connect only as configured
  (``serial.on_alarm_at_start``): a lost position, or a lock of unknown cause, needs homing.

The session (session.py) owns the link to the device, its status and the stop sequence, which
the firmware's own behaviour decides (one jog cancel per stop); this module decides what the
motion is. A device fault noticed while waiting for a camera frame is the error raised, not the
camera's timeout.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time
from typing import TYPE_CHECKING

import numpy as np

from sagabot.hal.api import Backend, HalError, HalFault, HalTimeout, Sensors
from sagabot.hal.checks import checked_poses
from sagabot.hal.gantry import protocol, requirements
from sagabot.hal.gantry.calibration import Calibration, CalibrationError, photo_from_frame
from sagabot.hal.gantry.config import GantryConfig
from sagabot.hal.gantry.kinematics import touch, wrap_angle
from sagabot.hal.gantry.motion import jog_lines, plan_step
from sagabot.hal.gantry.session import GrblSession
from sagabot.hal.gantry.stats import GantryStats
from sagabot.model.params import MAX_CENTRE_DISTANCE, WorldParams

if TYPE_CHECKING:
    from sagabot.hal.gantry.framegrab import Frame, FrameGrabber

log = logging.getLogger(__name__)

#: How often pacing looks at the clock, seconds.
_POLL = 0.01
#: A status report older than this is refreshed before it is used as the measured pose.
STATUS_MAX_AGE = 0.05
#: A reset move has arrived when every axis is within this of its target (mm, degrees).
ARRIVED = 0.01
#: Seconds a step's read() waits for a new camera frame, by default.
CAMERA_TIMEOUT = 1.0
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
#: Seconds a reset move may come no closer to its start pose before HalTimeout.
MOVE_STALL = 2.0
#: Seconds between status polls while a reset move runs to its start pose.
_MOVE_POLL = 0.02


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
        # What the steps count (the step's thread only writes them): late timesteps; lead polls
        # and those that found the head stopped; the distance between the measured and the
        # commanded position at each read (count, sum, max).
        self._overruns = self._lead_polls = self._dry_polls = 0
        self._lag = [0, 0.0, 0.0]
        self._refused_steps = 0  # steps running with a refused jog, up to the last one
        self._last_refused = 0  # refused jogs counted by the last step
        self._lead_poll: float | None = None
        self._was_reset = False
        self._frame_index = 0
        self._step_end = -math.inf
        self._motors = np.zeros(2)
        self._commanded = np.zeros(3)
        self._heading = 0.0
        self._target = np.zeros(3)
        self._tick = time.monotonic()
        self._pixels = None
        self._grabber: FrameGrabber | None = None
        self._owns_grabber = False
        self.session: GrblSession | None = None
        try:
            self.session = GrblSession(port, self.config)
            self._check_machine()
            self.session.connected()
            self._camera(camera)
            self._set_eyes(np.array([0.5]), np.array([0.5]))
        except BaseException:
            self._release()
            raise

    @property
    def machine_settings(self) -> dict[int, float]:
        """The device's $N settings as read at connect ($$)."""
        return self.session.machine_settings

    @property
    def planner_blocks(self) -> int | None:
        """The device's planner blocks, from ``$I`` (None: not reported)."""
        return self.session.link.build.planner_blocks

    @property
    def stats(self) -> GantryStats:
        """What this backend has counted since connect: late timesteps, watchdog stops and the
        stop's times, skipped reports, refused jogs, the pose lag (``GantryStats``)."""
        count, total, most = self._lag
        lag = {"mean": total / count, "max": most, "reads": count} if count else None
        return self.session.stats(
            overruns=self._overruns,
            lead_polls=self._lead_polls,
            dry_polls=self._dry_polls,
            pose_lag=lag,
        )

    def _check_machine(self) -> None:
        """Warn where the device's settings cannot give what the controller needs."""
        s = self.session
        for warning in requirements.warnings(
            s.machine_settings, self.planner_blocks, self.config, self.world, s.pan_index
        ):
            log.warning(warning)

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

    def _raise_fault(self) -> None:
        self.session.raise_fault()

    def _halt(self) -> None:
        """Stop the motion now; never raises. The next step starts from where the head is."""
        if self.session is not None:
            self.session.halt("fault")

    def _measured(self, max_age: float = STATUS_MAX_AGE) -> np.ndarray:
        """(3,) measured machine X, Y, A, from a status report at most ``max_age`` s old."""
        return self.session.measured(max_age)

    def _arena_pose(self, machine: np.ndarray) -> np.ndarray:
        """(3,) arena x, y and wrapped heading of machine X, Y, A."""
        x, y, heading = self.config.mapping.to_arena(machine)
        return np.array([x, y, wrap_angle(heading)])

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
        configured ones, or the machine's own max rates ($110, $111, and the pan's) where
        lower."""
        m, found = self.config.motion, self.machine_settings
        pan = 110 + self.session.pan_index
        xy = min([m.move_feed] + [found[k] for k in (110, 111) if found.get(k, 0) > 0])
        a = min([m.pan_feed] + [found[k] for k in (pan,) if found.get(k, 0) > 0])
        return xy, a

    def _move_to(self, pose: np.ndarray) -> None:
        session = self.session
        session.watchdog.disarm()  # the steps are over: the watchdog must not cancel this move
        session.stop_and_wait()
        session.take_halted()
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
            session.send(protocol.jog_to(*target, feed=feed, pan_axis=pan), target)
            self._wait_arrived(target, pose)
        self._commanded = pose.copy()
        self._heading = heading
        self._target = target
        self._motors = np.zeros(2)
        self._was_reset = True
        self._tick = time.monotonic() - self.config.motion.queue_ahead
        self._step_end = time.monotonic()
        self._lead_poll = None

    def _wait_arrived(self, target: np.ndarray, pose: np.ndarray) -> None:
        """Wait until the head is at rest at ``target`` (machine X, Y, A); HalTimeout where it
        comes no closer for MOVE_STALL seconds (a machine slower than its settings only takes
        longer)."""
        best, since = math.inf, time.monotonic()
        while True:
            off = float(np.abs(self._measured(max_age=0.0) - target).max())
            if off <= ARRIVED and self.session.link.status.state == "Idle":
                return
            now = time.monotonic()
            if off < best - ARRIVED:
                best, since = off, now
            elif now - since > MOVE_STALL:
                start = ", ".join(f"{float(v):g}" for v in pose)
                raise HalTimeout(
                    f"the gantry stopped {off:.3f} short of the start pose ({start}) for "
                    f"{MOVE_STALL:g} s on its way there (state {self.session.link.status.state})"
                )
            time.sleep(_MOVE_POLL)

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
            self.session.watchdog.end()

    def _advance(self) -> None:
        m, session = self.config.motion, self.session
        session.watchdog.begin()  # commanding: waits for a stop the watchdog is making
        refused = session.tally["refused_jogs"]
        self._refused_steps = self._refused_steps + 1 if refused > self._last_refused else 0
        self._last_refused = refused
        if self._refused_steps >= 2:
            error = HalFault(
                f"the gantry on {self.port} refused jogs with error:8 "
                f"({protocol.error_meaning(8)}) in two timesteps running: it is not idle or "
                "jogging, and its state does not say why"
            )
            session.fail(error)
            raise error
        if session.take_halted():
            # The watchdog stopped the head short of its target (or a jog was refused): carry
            # on from where it is once it is at rest.
            session.stop_and_wait()
            now = self._measured()
            self._commanded = self._arena_pose(now)
            self._heading = float(self.config.mapping.to_arena(now)[2])
            self._target = np.round(now, 3)
            self._tick = time.monotonic() - m.queue_ahead
            self._lead_poll = None
        self._count_dry()
        pose, self._heading, targets = plan_step(
            self._commanded, self._heading, self._motors, config=self.config, world=self.world
        )
        lines = jog_lines(self._target, targets, m.control_dt / m.jogs_per_step, self.config)
        session.check_answers()
        for line, target in lines:
            session.send(line, target)
        if lines:
            session.watchdog.sent()
        self._commanded, self._target = pose, targets[-1]
        self._pace()

    def _pace(self) -> None:
        """Wait for the end of the control timestep (wall clock), polling the status once.

        Timesteps end ``control_dt`` apart, ``motion.queue_ahead`` seconds before the motion
        sent in them has run out (counted from the reset): the next timestep's jogs are queued
        while the machine still runs the last ones, so that its planner does not plan a stop
        between timesteps."""
        session = self.session
        deadline = self._tick + self.control_dt
        if time.monotonic() > deadline:
            self._overruns += 1
            deadline = time.monotonic()
        polled = False
        moving = bool(np.any(self._motors != 0))
        while (left := deadline - time.monotonic()) > 0:
            self._raise_fault()
            session.check_answers()
            if not polled and left <= _POLL_LEAD:
                asked = session.link.ask_status()
                if moving:
                    self._lead_poll = asked
                polled = True
            time.sleep(min(left, _POLL))
        self._tick = deadline
        self._step_end = time.monotonic()
        self._raise_fault()

    def _count_dry(self) -> None:
        """Count the last timestep's lead poll: whether the head had stopped before its end."""
        asked, self._lead_poll = self._lead_poll, None
        link = self.session.link
        status = link.status
        if asked is None or status is None or link.status_time < asked:
            return
        self._lead_polls += 1
        if status.state == "Idle" or status.feed == 0:
            self._dry_polls += 1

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
            self.session.link.poll()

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
        if self._grabber is not None and self._owns_grabber:
            self._grabber.close(wait=False)  # the camera winds down while the head stops
        try:
            self.session.close()
        finally:
            self._release()

    def _release(self) -> None:
        if self.session is not None:
            self.session.release()
        if self._grabber is not None and self._owns_grabber:
            self._grabber.close()
