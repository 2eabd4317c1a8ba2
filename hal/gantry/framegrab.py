"""The frame grabber: the newest image of a camera through OpenCV, never a stale one, and a camera
that stalls or dies noticed and reported instead of blocking the caller.

``cv2.VideoCapture`` backends buffer frames, and their ``read()`` can block for a long time when a
device or stream goes away (docs/guides/gantry-internals.md). So a daemon reader thread reads
continuously and keeps only the newest frame, numbered and timed; ``FrameGrabber.read`` waits
for a frame newer than the last one it returned, up to a timeout, and so never hands back the same
frame twice.

Sources:

- a device index (int): a V4L2 camera, asked to buffer one frame;
- a URL (``http://.../stream.mjpg``, ``rtsp://...``): opened with the FFMPEG backend, whose open
  and read timeouts are set from ``open_timeout`` and ``read_timeout``, so that a silent source
  does not block for FFMPEG's default 30 s;
- a video file: opened with the FFMPEG backend and played as a camera would show it: paced at the
  file's own frame rate (``CAP_PROP_FPS``; ``DEFAULT_FILE_FPS`` where that is missing or bogus),
  and looping: after its last frame it starts again from its first, rewound or, where rewinding
  brings nothing back (a raw ``.mjpeg`` of concatenated JPEGs: OpenCV says the seek worked, then
  reads nothing), opened again. A loop is not a reconnect.

Faults. A network stream whose read times out is released and reopened at once: after an FFMPEG
read timeout the capture gives no further frame, whatever the server sends next. A read that fails
without timing out (a frame that does not decode) is retried on the same capture, up to
``FAILED_READS`` in a row; a device's failed reads are retried until it has given no frame for
``stall_timeout``. Then the source is reopened, as often as it takes. A reopened connection's first
frame is not handed out, for a server may send each new client its last frame, however old; frames
from its second on are, and count as a reconnect (``reconnects``, and "is back" in the log).

A camera that shows no sign of life for ``dead_after`` seconds is dead for good, and ``read``
raises ``HalFault``. A sign of life is a frame on a connection that has kept giving frames for
``stall_timeout`` (and the very first frame): a live camera streams, so a server that gives each
new connection a frame or a few and then nothing is dead after ``dead_after`` however often it is
reopened, and one that comes back and streams is alive again ``stall_timeout`` later. What the
frames show is not judged: an image that does not change is no sign of death, since a still scene
from a rendered or noise-free camera (the emulated one at rest) repeats exactly. The verdict needs
evidence: an attempt to open or read the source that began after the ``dead_after`` seconds had
passed, and failed. So a process that was stopped, or a reader thread that was not run, for longer
than ``dead_after`` does not condemn a camera that works: its next read decides.

Errors say what happened: a file that is not there or cannot be read fails at once, saying so; a
stream that gives no first frame fails once the open or read under way at ``open_timeout`` has
ended, with how it ended (refused, timed out, no frame).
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

from sagabot.hal.api import BackendClosed, HalFault, HalTimeout

logger = logging.getLogger(__name__)

#: Seconds the first frame may take by default: an FFMPEG stream's open and first read.
DEFAULT_OPEN_TIMEOUT = 3.0
#: Seconds one read of the backend may block by default: a camera streams far faster.
DEFAULT_READ_TIMEOUT = 1.0
#: Seconds without a frame after which a failing source is reopened, by default.
DEFAULT_STALL_TIMEOUT = 1.0
#: Seconds without a sign of life after which a camera is dead for good, by default.
DEFAULT_DEAD_AFTER = 5.0
#: Seconds ``FrameGrabber.read`` waits for a new frame, by default.
DEFAULT_FRAME_WAIT = 1.0
#: The frame rate of a video file whose CAP_PROP_FPS is missing or outside ``FILE_FPS_RANGE``.
DEFAULT_FILE_FPS = 30.0
FILE_FPS_RANGE = (0.1, 1000.0)
#: Pause after a failed read before the next try on the same capture, seconds.
RETRY_DELAY = 0.02
#: Failed reads in a row, none of them a timeout, after which a network stream is reopened.
FAILED_READS = 3
#: Pauses between failed open attempts, and between connections that failed before showing
#: life: doubling from the first to the last, seconds.
REOPEN_BACKOFF = (0.05, 0.5)
#: How much longer than its own timeouts a wait for the open or read under way lasts, seconds:
#: the constructor's at ``open_timeout`` (so that its error can say how that ended) and close's.
CALL_GRACE = 1.0
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")


@dataclasses.dataclass(frozen=True)
class Frame:
    """One grabbed image.

    Attributes:
      image: (H, W, 3) uint8 RGB, read-only (the same array goes to every reader).
      index: 1, 2, 3, ...: the frames this grabber handed out, counted across reconnects.
      time: when it was grabbed, seconds on the grabber's clock (``time.monotonic()`` unless
        given another).
    """

    image: np.ndarray
    index: int
    time: float


class FrameGrabber:
    """The newest frame of a camera, grabbed continuously by a daemon thread until ``close``.

    Args:
      source: a device index (V4L2), a video file's path, or a URL (MJPEG over HTTP, RTSP).
      open_timeout: seconds the first frame may take to arrive (an open or read under way then
        is waited for, up to its own timeout, so that the error says how it ended); also
        FFMPEG's timeout for each open.
      read_timeout: seconds one read of the backend may block (FFMPEG honours it; V4L2 has its
        own, of about 10 s). A network stream whose read times out is reopened at once.
      stall_timeout: seconds without a frame after which a source whose reads fail is released
        and reopened (a network stream is reopened sooner: see the module's docstring); also
        how long a connection must keep giving frames to show the camera is live.
      dead_after: seconds without a sign of life after which the camera counts as dead, >=
        ``stall_timeout``, once an attempt begun after that has failed too.
      clock: the time of day in seconds, monotonic; every interval above is measured on it
        (FFMPEG's own timeouts run on the wall clock). Tests give their own to make time jump.

    Raises:
      HalFault: a file that is not there or cannot be read, or no frame within
        ``open_timeout`` (everything is released first).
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
        self._last_frame_time = clock()  # when the newest frame was handed out
        self._alive_at = self._last_frame_time  # the last sign of life: the dead clock
        self._attempts = 0  # open attempts since the last sign of life
        self._brief = 0  # of those, connections whose frames stopped before showing life
        self._failures = 0  # failed attempts to open or read: the constructor waits on it
        self._last_error: str | None = None
        self._fatal: str | None = None  # why the first open can never succeed (a file)
        self._dead: str | None = None  # the HalFault message, once dead
        self._closed = False
        #: The OpenCV call the reader is in ("open" or "read") and when it entered it, or None
        #: between calls.
        self._in_call: tuple[str, float] | None = None
        #: Times frames came back on a reopened connection (not counting a file's loops).
        self.reconnects = 0

        self._thread = threading.Thread(target=self._run, name=f"framegrab {source!r}", daemon=True)
        self._thread.start()
        with self._cond:

            def ready() -> bool:
                return self._latest is not None or self._fatal is not None

            self._cond.wait_for(ready, self._open_timeout)
            if not ready() and self._in_call is not None:
                # The open (or first read) under way began within open_timeout and has its own
                # timeout: how it ends is what the error should say, not "nothing yet".
                failures = self._failures
                self._cond.wait_for(
                    lambda: ready() or self._failures != failures,
                    self._open_timeout + self._read_timeout + CALL_GRACE,
                )
            first, fatal = self._latest, self._fatal
            why = (self._last_error or "none") + self._blocked()
        if first is None:
            self.close()
            if fatal is not None:
                raise HalFault(f"camera source {source!r}: {fatal}")
            raise HalFault(
                f"camera source {source!r} gave no frame within open_timeout="
                f"{self._open_timeout:g} s ({self._attempts} open attempt(s)); last error: {why}"
            )

    @property
    def latest(self) -> Frame | None:
        """The newest frame grabbed, without waiting; None before the first."""
        return self._latest

    def read(self, timeout: float = DEFAULT_FRAME_WAIT, newer_than: int | None = None) -> Frame:
        """The newest frame, once there is one newer than ``newer_than``.

        Args:
          timeout: seconds to wait for it, >= 0.
          newer_than: a frame index; by default the index of the last frame this method
            returned, so that it never returns the same frame twice. Readers that share a
            grabber each pass the index of their own last frame.

        Raises:
          HalTimeout: no such frame within ``timeout``.
          HalFault: the camera is dead (no sign of life for ``dead_after`` seconds).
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

    def close(self, *, wait: bool = True) -> None:
        """Stop the reader thread and release the capture; with ``wait`` False, only tell the
        reader to stop (a later close() waits for it). Safe to call again."""
        with self._cond:
            first = not self._closed
            self._closed = True
            self._cond.notify_all()
        self._stop.set()
        if not wait or (not first and not self._thread.is_alive()):
            return
        self._thread.join(self._open_timeout + self._read_timeout + CALL_GRACE)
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
        """For an error message: how long the reader has been inside one OpenCV call, if that
        is longer than the call's own timeout. The caller holds the lock."""
        call = self._in_call
        if call is None:
            return ""
        name, since = call
        held = self._clock() - since
        if held <= (self._open_timeout if name == "open" else self._read_timeout):
            return ""
        return f"; the reader has been inside one OpenCV call ({name}) for {held:.1f} s"

    def _judge(self, attempt_began: float) -> None:
        """After a failed attempt to open or read the source: declare the camera dead where
        the attempt began ``dead_after`` or more after the last sign of life. The caller holds
        the lock."""
        if self._dead is not None or self._latest is None:
            return  # before the first frame, the constructor's open_timeout decides
        silent = attempt_began - self._alive_at
        if silent >= self._dead_after:
            brief = (
                f", {self._brief} of which gave frames for less than that" if self._brief else ""
            )
            self._dead = (
                f"camera source {self.source!r} stayed dead for {silent:.1f} s "
                f"(dead_after={self._dead_after:g} s without a connection that kept giving "
                f"frames for stall_timeout={self._stall_timeout:g} s): {self._attempts} reopen "
                f"attempt(s){brief}, {self.reconnects} reconnect(s) before; "
                f"last error: {self._last_error}"
            )
            logger.error("%s", self._dead)
            self._stop.set()

    # The reader thread: the only one that touches the capture.
    def _run(self) -> None:
        capture: cv2.VideoCapture | None = None
        period = 0.0  # a file's seconds per frame; 0 for a camera
        due = 0.0  # when a file's next frame is shown
        good = 0  # frames from this capture since it was opened (a file: or rewound)
        first_at = 0.0  # when this capture gave its first frame
        proven = False  # this capture gave a sign of life
        reopened = False  # a camera's capture opened after frames were handed out
        failed = 0  # failed reads in a row on this capture
        rewound = False  # a file rewound that has given no frame since
        backoff = REOPEN_BACKOFF[0]
        try:
            while not self._stop.is_set():
                if capture is None:
                    began = self._enter_call("open")
                    capture, why = self._open()
                    self._in_call = None
                    if capture is None:
                        if not self._attempt_failed(began, why) or self._stop.wait(backoff):
                            return
                        backoff = min(2 * backoff, REOPEN_BACKOFF[1])
                        continue
                    good, proven, failed, rewound = 0, False, 0, False
                    reopened = self._kind != "file" and self._latest is not None
                    if self._kind == "file":
                        period = 1.0 / _file_fps(capture.get(cv2.CAP_PROP_FPS))
                began = self._enter_call("read")
                started = time.monotonic()  # FFMPEG's read timeout runs on the wall clock
                try:
                    ok, image = capture.read()
                except cv2.error as error:
                    ok, image, raised = False, None, f"cv2.VideoCapture.read raised {error}"
                else:
                    raised = None
                took = time.monotonic() - started
                self._in_call = None
                if self._stop.is_set():
                    return
                if ok and image is not None and image.size:
                    if period:
                        due = max(due + period, self._clock())
                        if self._stop.wait(due - self._clock()):
                            return
                    now = self._clock()
                    good, failed, rewound = good + 1, 0, False
                    if good == 1:
                        first_at = now
                        if reopened:
                            continue  # perhaps the server's last frame, however old
                    live = (
                        self._kind == "file"
                        or self._latest is None
                        or now - first_at >= self._stall_timeout
                    )
                    self._publish(image, now=now, back=reopened and good == 2, live=live)
                    if live:
                        proven, backoff = True, REOPEN_BACKOFF[0]
                    continue
                if self._kind == "file" and (good or rewound):
                    # The end of the file: start again from its first frame, rewound where
                    # that brings a frame back, opened again where not.
                    if good and capture.set(cv2.CAP_PROP_POS_FRAMES, 0):
                        good, rewound = 0, True
                    else:
                        capture.release()
                        capture = None
                    continue
                failed += 1
                if raised is not None:
                    why = raised
                elif self._kind == "file":
                    why = "the FFMPEG backend opened it but read no frame from it"
                else:
                    why = self._read_error(took)
                if not self._attempt_failed(began, why):
                    return
                silent = self._clock() - self._last_frame_time
                shown = good - 1 if reopened else good  # frames handed out from this capture
                if good == 0:
                    # Opened but gave nothing: try again, later each time.
                    logger.debug("camera source %r: %s", self.source, why)
                elif silent >= self._stall_timeout or (
                    self._kind == "url" and (took >= self._read_timeout or failed >= FAILED_READS)
                ):
                    # After an FFMPEG read timeout, or the end of the stream, only a new
                    # connection gives frames.
                    logger.log(
                        logging.WARNING if shown else logging.DEBUG,
                        "camera source %r stalled after %d frame(s) on this connection: %s; "
                        "reopening",
                        self.source,
                        good,
                        why,
                    )
                else:
                    self._stop.wait(RETRY_DELAY)
                    continue
                capture.release()
                capture = None
                if proven:
                    continue  # a live stream broke: reopen at once
                if reopened and good:
                    with self._cond:
                        self._brief += 1
                if self._stop.wait(backoff):
                    return
                backoff = min(2 * backoff, REOPEN_BACKOFF[1])
        finally:
            if capture is not None:
                capture.release()

    def _enter_call(self, name: str) -> float:
        """Note that the reader enters an OpenCV call (``"open"`` or ``"read"``) now; its
        start time on the clock."""
        began = self._clock()
        self._in_call = (name, began)
        return began

    def _open(self) -> tuple[cv2.VideoCapture | None, str]:
        """A capture of the source, or None and why not."""
        with self._cond:
            self._attempts += 1
        started = time.monotonic()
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
            return None, f"cv2.VideoCapture raised {error}"
        if capture.isOpened():
            return capture, ""
        capture.release()
        took = time.monotonic() - started
        if self._kind == "device":
            device = f"/dev/video{self.source}" if sys.platform.startswith("linux") else "it"
            why = f"cv2.VideoCapture could not open {device} with the V4L2 backend"
        elif self._kind == "file":
            path = os.path.abspath(self.source)
            if not os.path.exists(path):
                why = "no such file" + ("" if path == self.source else f" ({path!r})")
            elif os.path.isdir(path):
                why = "a directory, not a video file"
            else:
                why = (
                    "the FFMPEG backend could not open it as a video (not a video, or a "
                    "format or codec it lacks)"
                )
        elif took >= self._open_timeout:
            why = (
                f"opening it timed out after {took:.1f} s (open_timeout={self._open_timeout:g} "
                "s): no stream came"
            )
        else:
            why = (
                f"cv2.VideoCapture could not open it with the FFMPEG backend (it failed "
                f"after {took:.2f} s)"
            )
        return None, why

    def _read_error(self, took: float) -> str:
        """Why a camera's read that took ``took`` seconds of wall clock gave no frame."""
        if self._kind == "url" and took >= self._read_timeout:
            return f"read() timed out after {took:.1f} s (read_timeout={self._read_timeout:g} s)"
        return (
            f"read() gave no frame after {took:.2f} s (the stream ended or broke, or a frame "
            "did not decode)"
        )

    def _attempt_failed(self, began: float, why: str) -> bool:
        """Note a failed attempt to open or read the source, begun at ``began``. False where
        the reader should stop: a file that fails before its first frame will not give one,
        and the camera may now be judged dead."""
        with self._cond:
            self._last_error = why
            self._failures += 1
            if self._kind == "file" and self._latest is None:
                self._fatal = why
            else:
                self._judge(began)
            self._cond.notify_all()
            return self._fatal is None and self._dead is None

    def _publish(self, image: np.ndarray, *, now: float, back: bool, live: bool) -> None:
        """Hand out a frame grabbed at ``now``: ``back``, the first from a reopened
        connection; ``live``, a sign of life, which restarts the dead clock."""
        if image.ndim == 2:
            rgb = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        elif image.shape[2] == 4:
            rgb = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
        else:
            rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        rgb.flags.writeable = False
        with self._cond:
            if self._dead is not None:
                return
            if back:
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
            if live:
                self._alive_at = now
                self._attempts = self._brief = 0
            self._cond.notify_all()


def _check_seconds(name: str, value: object, *, allow_zero: bool) -> None:
    ok = isinstance(value, int | float | np.floating | np.integer) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        expected = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number of seconds {expected}, got {value!r}")


def _file_fps(reported: float) -> float:
    """A video file's frame rate: what it reports, unless that is missing or bogus."""
    low, high = FILE_FPS_RANGE
    return reported if math.isfinite(reported) and low <= reported <= high else DEFAULT_FILE_FPS
