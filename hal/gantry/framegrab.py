"""The frame grabber: the newest image of a camera through OpenCV, never a stale one, and a camera
that stalls or dies noticed and reported instead of blocking the caller.

``cv2.VideoCapture`` backends buffer frames, and their ``read()`` can block for a long time when a
device or stream goes away (GANTRY.md, "Camera"). So a daemon reader thread reads continuously and
keeps only the newest frame, numbered and timed; :meth:`FrameGrabber.read` waits for a frame newer
than the last one it returned, up to a timeout, and so never hands back the same frame twice.

Sources:

- a device index (int): a V4L2 camera, asked to buffer one frame;
- a URL (``http://.../stream.mjpg``, ``rtsp://...``): opened with the FFMPEG backend, whose open
  and read timeouts are set from ``open_timeout`` and ``read_timeout``, so that a silent source
  does not block for FFMPEG's default 30 s;
- a video file: opened with the FFMPEG backend and played as a camera would show it: paced at the
  file's own frame rate (``CAP_PROP_FPS``; ``DEFAULT_FILE_FPS`` where that is missing or bogus),
  and looping: after its last frame it starts again from its first.

Faults: a source that gives no frame for ``stall_timeout`` seconds is released and reopened, as
often as it takes (``reconnects`` counts the times frames came back on a reopened capture); one
that gives no frame for ``dead_after`` seconds is dead for good, and ``read`` raises ``HalFault``.
That verdict needs evidence: an attempt to open or read the source that began after the
``dead_after`` seconds had passed, and failed. So a process that was stopped, or a reader thread
that was not run, for longer than ``dead_after`` does not condemn a camera that works: its next
read decides.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import re
import sys
import threading
import time
from collections.abc import Callable

import cv2
import numpy as np

from hal.api import BackendClosed, HalFault, HalTimeout

logger = logging.getLogger(__name__)

DEFAULT_OPEN_TIMEOUT = 3.0
DEFAULT_READ_TIMEOUT = 1.0
DEFAULT_STALL_TIMEOUT = 1.0
DEFAULT_DEAD_AFTER = 5.0
#: The frame rate of a video file whose CAP_PROP_FPS is missing or outside ``FILE_FPS_RANGE``.
DEFAULT_FILE_FPS = 30.0
FILE_FPS_RANGE = (0.1, 1000.0)
#: Pause after a failed read before the next try on the same capture, seconds.
RETRY_DELAY = 0.02
#: Pauses between failed open attempts: doubling from the first to the last, seconds.
REOPEN_BACKOFF = (0.05, 0.5)
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")


@dataclasses.dataclass(frozen=True)
class Frame:
    """One grabbed image.

    Attributes:
      image: (H, W, 3) uint8 RGB, read-only (the same array goes to every reader).
      index: 1, 2, 3, ...: the frames this grabber grabbed, counted across reconnects.
      time: when it was grabbed, seconds on the grabber's clock (``time.monotonic()`` unless
        given another).
    """

    image: np.ndarray
    index: int
    time: float


class FrameGrabber:
    """The newest frame of a camera, grabbed continuously by a daemon thread until :meth:`close`.

    Args:
      source: a device index (V4L2), a video file's path, or a URL (MJPEG over HTTP, RTSP).
      open_timeout: seconds the first frame may take to arrive, here and after each reopen.
      read_timeout: seconds one read of the backend may block (FFMPEG honours it; V4L2 has its
        own, of about 10 s).
      stall_timeout: seconds without a frame after which the source is released and reopened.
        Failed reads before that are retried on the same capture: one bad frame is no reason to
        reconnect.
      dead_after: seconds without a frame after which the camera counts as dead, >=
        ``stall_timeout``, once an attempt begun after that has failed too.
      clock: the time of day in seconds, monotonic; every interval above is measured on it.
        Tests give their own to make time jump.

    Raises:
      HalFault: no frame within ``open_timeout`` (everything is released first).
      ValueError: a source of the wrong type, or a timeout that is not a finite number > 0.
    """

    def __init__(
        self,
        source: int | str,
        *,
        open_timeout: float = DEFAULT_OPEN_TIMEOUT,
        read_timeout: float = DEFAULT_READ_TIMEOUT,
        stall_timeout: float = DEFAULT_STALL_TIMEOUT,
        dead_after: float = DEFAULT_DEAD_AFTER,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if isinstance(source, os.PathLike):
            source = os.fspath(source)
        if isinstance(source, bool) or not isinstance(source, int | str):
            raise ValueError(
                f"source must be a device index (int), a file path or a URL (str), got {source!r}"
            )
        if isinstance(source, int) and source < 0:
            raise ValueError(f"a device index must be >= 0, got {source}")
        if isinstance(source, str) and not source:
            raise ValueError("source must not be an empty string")
        for name, value in (
            ("open_timeout", open_timeout),
            ("read_timeout", read_timeout),
            ("stall_timeout", stall_timeout),
            ("dead_after", dead_after),
        ):
            _check_seconds(name, value, allow_zero=False)
        if dead_after < stall_timeout:
            raise ValueError(
                f"dead_after must be >= stall_timeout, got dead_after={dead_after} "
                f"and stall_timeout={stall_timeout}"
            )
        self.source = source
        self._kind = (
            "device" if isinstance(source, int) else "url" if _URL.match(source) else "file"
        )
        self._open_timeout = float(open_timeout)
        self._read_timeout = float(read_timeout)
        self._stall_timeout = float(stall_timeout)
        self._dead_after = float(dead_after)
        self._clock = clock

        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._latest: Frame | None = None
        self._last_read = 0  # the index of the last frame read() returned
        self._last_frame_time = clock()
        self._attempts = 0  # open attempts since the last frame
        self._last_error = "none yet"
        self._fatal: str | None = None  # why the first open can never succeed (a file)
        self._dead: str | None = None  # the HalFault message, once dead
        self._closed = False
        #: When the reader entered the OpenCV call it is in, or None between calls.
        self._in_call_since: float | None = None
        self.reconnects = 0

        self._thread = threading.Thread(target=self._run, name=f"framegrab {source!r}", daemon=True)
        self._thread.start()
        with self._cond:
            self._cond.wait_for(
                lambda: self._latest is not None or self._fatal is not None, self._open_timeout
            )
            first, why = self._latest, self._fatal or self._last_error
        if first is None:
            self.close()
            raise HalFault(
                f"camera source {source!r} gave no frame within open_timeout="
                f"{self._open_timeout:g} s ({self._attempts} open attempt(s)); last error: {why}"
            )

    @property
    def latest(self) -> Frame | None:
        """The newest frame grabbed, without waiting; None before the first."""
        return self._latest

    def read(self, timeout: float = 1.0, newer_than: int | None = None) -> Frame:
        """The newest frame, once there is one newer than ``newer_than``.

        Args:
          timeout: seconds to wait for it, >= 0.
          newer_than: a frame index; by default the index of the last frame this method
            returned, so that it never returns the same frame twice. Readers that share a
            grabber each pass the index of their own last frame.

        Raises:
          HalTimeout: no such frame within ``timeout``.
          HalFault: the camera is dead (no frame for ``dead_after`` seconds).
          BackendClosed: the grabber was closed.
        """
        _check_seconds("timeout", timeout, allow_zero=True)
        if newer_than is not None and (
            isinstance(newer_than, bool) or not isinstance(newer_than, int | np.integer)
        ):
            raise ValueError(f"newer_than must be a frame index (int) or None, got {newer_than!r}")
        start = time.monotonic()
        with self._cond:
            after = self._last_read if newer_than is None else int(newer_than)
            while True:
                if self._closed:
                    raise BackendClosed(f"the frame grabber of {self.source!r} is closed")
                frame = self._latest
                if frame is not None and frame.index > after:
                    self._last_read = frame.index
                    return frame
                if self._dead is not None:
                    raise HalFault(self._dead)
                left = start + timeout - time.monotonic()
                if left <= 0:
                    raise HalTimeout(
                        f"no new frame from camera source {self.source!r} within {timeout:.3g} s "
                        f"(last frame {self._clock() - self._last_frame_time:.2f} s ago, "
                        f"{self.reconnects} reconnect(s) so far{self._blocked()})"
                    )
                self._cond.wait(left)

    def close(self) -> None:
        """Stop the reader thread and release the capture. Safe to call again."""
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._cond.notify_all()
        self._stop.set()
        self._thread.join(self._open_timeout + self._read_timeout + 1.0)
        if self._thread.is_alive():
            logger.warning(
                "camera source %r: the reader thread is still blocked in OpenCV; it releases "
                "the capture when that call returns",
                self.source,
            )

    def __enter__(self) -> FrameGrabber:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _blocked(self) -> str:
        """For a timeout's message: how long the reader has been inside one OpenCV call, if
        that is longer than the read timeout. The caller holds the lock."""
        since = self._in_call_since
        if since is None or self._clock() - since <= self._read_timeout:
            return ""
        return f"; the reader has been inside one OpenCV call for {self._clock() - since:.1f} s"

    def _judge(self, attempt_began: float) -> None:
        """After a failed attempt to open or read the source: declare the camera dead where
        the attempt began ``dead_after`` or more after the last frame. The caller holds the
        lock."""
        if self._dead is not None or self._latest is None:
            return  # before the first frame, the constructor's open_timeout decides
        silent = attempt_began - self._last_frame_time
        if silent >= self._dead_after:
            self._dead = (
                f"camera source {self.source!r} stayed dead for {silent:.1f} s "
                f"(dead_after={self._dead_after:g} s): {self._attempts} reopen attempt(s), "
                f"{self.reconnects} reconnect(s) before; last error: {self._last_error}"
            )
            logger.error("%s", self._dead)
            self._stop.set()
            self._cond.notify_all()

    # The reader thread: the only one that touches the capture.
    def _run(self) -> None:
        capture: cv2.VideoCapture | None = None
        period = 0.0  # a file's seconds per frame; 0 for a camera
        due = 0.0  # when a file's next frame is shown
        good = 0  # frames from this capture since it was opened or rewound
        lost = False  # a capture was released for a stall: frames from the next are a reconnect
        backoff = REOPEN_BACKOFF[0]
        try:
            while not self._stop.is_set():
                if capture is None:
                    began = self._call_began()
                    capture = self._open()
                    self._in_call_since = None
                    if capture is None:
                        self._failed_attempt(began)
                        if self._fatal is not None or self._stop.wait(backoff):
                            return
                        backoff = min(2 * backoff, REOPEN_BACKOFF[1])
                        continue
                    good = 0
                    if self._kind == "file":
                        period = 1.0 / _file_fps(capture.get(cv2.CAP_PROP_FPS))
                began = self._call_began()
                try:
                    ok, image = capture.read()
                except cv2.error as error:
                    ok, image = False, None
                    self._last_error = f"cv2.VideoCapture.read raised {error}"
                else:
                    if not ok:
                        self._last_error = "read() gave no frame (read timeout, or stream broke)"
                self._in_call_since = None
                if self._stop.is_set():
                    return
                if ok and image is not None and image.size:
                    if period:
                        due = max(due + period, self._clock())
                        if self._stop.wait(due - self._clock()):
                            return
                    self._publish(image, reconnected=lost)
                    good, lost, backoff = good + 1, False, REOPEN_BACKOFF[0]
                    continue
                if self._kind == "file" and good:
                    # The end of the file: start again from its first frame.
                    good = 0
                    if not capture.set(cv2.CAP_PROP_POS_FRAMES, 0):
                        capture.release()
                        capture = None
                    continue
                self._failed_attempt(began)
                silent = self._clock() - self._last_frame_time
                if good == 0:
                    # Opened but gave nothing: try again, later each time.
                    logger.debug("camera source %r: %s", self.source, self._last_error)
                    capture.release()
                    capture, lost = None, self._latest is not None
                    if self._stop.wait(backoff):
                        return
                    backoff = min(2 * backoff, REOPEN_BACKOFF[1])
                elif silent >= self._stall_timeout:
                    logger.warning(
                        "camera source %r stalled (no frame for %.2f s; %s); reopening",
                        self.source,
                        silent,
                        self._last_error,
                    )
                    capture.release()
                    capture, lost = None, True
                else:
                    self._stop.wait(RETRY_DELAY)
        finally:
            if capture is not None:
                capture.release()

    def _open(self) -> cv2.VideoCapture | None:
        """A capture of the source, or None (with ``_last_error`` saying why)."""
        with self._cond:
            self._attempts += 1
        try:
            if self._kind == "device":
                api = cv2.CAP_V4L2 if sys.platform.startswith("linux") else cv2.CAP_ANY
                capture = cv2.VideoCapture(self.source, api)
                if capture.isOpened():
                    capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # ignored by some drivers
            else:
                params = [
                    cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
                    round(1000 * self._open_timeout),
                    cv2.CAP_PROP_READ_TIMEOUT_MSEC,
                    round(1000 * self._read_timeout),
                ]
                capture = cv2.VideoCapture(self.source, cv2.CAP_FFMPEG, params)
        except cv2.error as error:
            return self._failed(f"cv2.VideoCapture raised {error}", fatal=False)
        if capture.isOpened():
            return capture
        capture.release()
        if self._kind == "device":
            device = f"/dev/video{self.source}" if sys.platform.startswith("linux") else "it"
            why = f"cv2.VideoCapture could not open {device} with the V4L2 backend"
        elif self._kind == "file" and not os.path.exists(self.source):
            why = f"no such file {self.source!r}"
        else:
            why = "cv2.VideoCapture could not open it with the FFMPEG backend"
        # A file that does not open at the start will not open on a retry.
        return self._failed(why, fatal=self._kind == "file" and self._latest is None)

    def _failed(self, error: str, *, fatal: bool) -> None:
        with self._cond:
            self._last_error = error
            if fatal:
                self._fatal = error
                self._cond.notify_all()
        return None

    def _publish(self, image: np.ndarray, *, reconnected: bool) -> None:
        if image.ndim == 2:
            rgb = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        elif image.shape[2] == 4:
            rgb = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
        else:
            rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        rgb.flags.writeable = False
        now = self._clock()
        with self._cond:
            if self._dead is not None:
                return
            if reconnected:
                self.reconnects += 1
                logger.info(
                    "camera source %r is back after %.2f s (%d reopen attempt(s))",
                    self.source,
                    now - self._last_frame_time,
                    self._attempts,
                )
            index = 1 if self._latest is None else self._latest.index + 1
            self._latest = Frame(image=rgb, index=index, time=now)
            self._last_frame_time = now
            self._attempts = 0
            self._cond.notify_all()

    def _call_began(self) -> float:
        """Note that the reader enters an OpenCV call now; its start time."""
        began = self._clock()
        self._in_call_since = began
        return began

    def _failed_attempt(self, began: float) -> None:
        with self._cond:
            self._judge(began)


def _check_seconds(name: str, value: object, *, allow_zero: bool) -> None:
    ok = isinstance(value, int | float | np.floating | np.integer) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        expected = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number of seconds {expected}, got {value!r}")


def _file_fps(reported: float) -> float:
    """A video file's frame rate: what it reports, unless that is missing or bogus."""
    low, high = FILE_FPS_RANGE
    return reported if math.isfinite(reported) and low <= reported <= high else DEFAULT_FILE_FPS
