"""The frame grabber (hal/gantry/framegrab.py) against the emulated MJPEG camera
(hal/emulator/mjpeg.py) and a video file: new frames only, in order, and stalls, deaths and
missing sources reported.

Every source image carries its own frame number, drawn as black and white blocks that survive
JPEG, so that a test can tell which source frame the grabber handed back.
"""

from __future__ import annotations

import contextlib
import http.client
import itertools
import logging
import math
import re
import socket
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest

from hal.api import BackendClosed, HalFault, HalTimeout
from hal.emulator.mjpeg import SNAPSHOT_PATH, MjpegServer
from hal.gantry.framegrab import Frame, FrameGrabber

#: The frame number's bits, as a grid of BLOCK x BLOCK pixel blocks, most significant first.
BITS_SHAPE = (2, 8)
BLOCK = 16
SHAPE = (BITS_SHAPE[0] * BLOCK, BITS_SHAPE[1] * BLOCK, 3)
#: Small timeouts, so that faults show within a test's second or two.
FAST = {"open_timeout": 2.0, "read_timeout": 0.5, "stall_timeout": 0.5, "dead_after": 5.0}


def numbered(n: int) -> np.ndarray:
    """An RGB image that shows ``n`` in binary: white blocks for ones."""
    bits = [(n >> k) & 1 for k in reversed(range(BITS_SHAPE[0] * BITS_SHAPE[1]))]
    grid = np.array(bits, dtype=np.uint8).reshape(BITS_SHAPE) * 255
    return np.repeat(np.repeat(grid, BLOCK, axis=0), BLOCK, axis=1)[..., None].repeat(3, axis=2)


def number_of(image: np.ndarray) -> int:
    """The frame number an image of ``numbered`` shows, read from each block's centre pixel."""
    assert image.shape == SHAPE, f"expected a {SHAPE} image, got {image.shape}"
    middle = image[BLOCK // 2 :: BLOCK, BLOCK // 2 :: BLOCK]
    n = 0
    for bit in (middle.mean(axis=2) > 127).ravel():
        n = 2 * n + int(bit)
    return n


class Counter:
    """frames() for an MjpegServer: image k shows k (1, 2, 3, ...)."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self) -> np.ndarray:
        self.n += 1
        return numbered(self.n)


@pytest.fixture
def camera():
    with MjpegServer(Counter(), fps=30) as server:
        yield server


def read_many(grabber: FrameGrabber, count: int) -> list[Frame]:
    return [grabber.read(timeout=2.0) for _ in range(count)]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_numbers_survive_jpeg():
    for n in (0, 1, 5, 1234, 65535):
        ok, jpeg = cv2.imencode(".jpg", numbered(n), [cv2.IMWRITE_JPEG_QUALITY, 50])
        assert ok
        assert number_of(cv2.imdecode(jpeg, cv2.IMREAD_COLOR)) == n


# The grabber on a live stream.
def test_stream_gives_each_frame_once_in_order(camera):
    with FrameGrabber(camera.url, **FAST) as grabber:
        frames = read_many(grabber, 15)
    indices = [f.index for f in frames]
    numbers = [number_of(f.image) for f in frames]
    assert all(b > a for a, b in itertools.pairwise(indices)), indices
    assert all(b > a for a, b in itertools.pairwise(numbers)), numbers
    assert all(b.time >= a.time for a, b in itertools.pairwise(frames))
    assert frames[0].image.dtype == np.uint8
    assert not frames[0].image.flags.writeable


def test_read_newer_than(camera):
    with FrameGrabber(camera.url, **FAST) as grabber:
        first = grabber.read()
        second = grabber.read(newer_than=first.index)
        assert second.index > first.index
        ahead = grabber.read(timeout=2.0, newer_than=second.index + 3)
        assert ahead.index > second.index + 3
        # An explicit newer_than is each reader's own place: an older one is answered at once.
        assert grabber.read(timeout=0.0, newer_than=first.index).index >= ahead.index
        assert grabber.latest is not None and grabber.latest.index >= ahead.index


def test_read_times_out_while_the_camera_is_frozen(camera):
    with FrameGrabber(camera.url, **FAST) as grabber:
        grabber.read()
        camera.freeze()
        # A frame or two may already be on the way; after those, nothing.
        with pytest.raises(HalTimeout, match=re.escape(camera.url)) as info:
            for _ in range(10):
                grabber.read(timeout=0.3)
        assert "0.3 s" in str(info.value)


def _wait_for_log(caplog, words: str, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not any(words in r.getMessage() for r in caplog.records):
        assert time.monotonic() < deadline, f"no log record saying {words!r}"
        time.sleep(0.02)


def test_reconnects_after_a_stall(camera, caplog):
    with FrameGrabber(camera.url, **FAST) as grabber:
        before = grabber.read()
        camera.freeze()
        _wait_for_log(caplog, "stalled")  # the reader saw no frame for stall_timeout
        stalled = grabber.latest  # frames on their way at the freeze may have come after before
        camera.freeze(False)
        after = grabber.read(timeout=3.0, newer_than=stalled.index)
        assert grabber.reconnects >= 1
        assert after.index > before.index
        assert number_of(after.image) > number_of(before.image)
        assert grabber.read(timeout=2.0).index > after.index


def test_a_dead_camera_raises_fault_after_dead_after(camera):
    dead_after = 1.5
    with FrameGrabber(camera.url, **{**FAST, "dead_after": dead_after}) as grabber:
        grabber.read()
        camera.kill()
        deadline = time.monotonic() + 10.0
        with pytest.raises(HalFault, match="stayed dead") as info:
            while time.monotonic() < deadline:
                with contextlib.suppress(HalTimeout):
                    grabber.read(timeout=0.5)
        assert time.monotonic() - grabber.latest.time >= dead_after
        message = str(info.value)
        assert camera.url in message
        assert re.search(r"\d+ reopen attempt", message), message
        assert "last error" in message
        with pytest.raises(HalFault, match="stayed dead"):  # and it stays dead
            grabber.read(timeout=0.0)


def test_read_after_close_raises_backend_closed(camera):
    grabber = FrameGrabber(camera.url, **FAST)
    grabber.read()
    grabber.close()
    grabber.close()
    with pytest.raises(BackendClosed):
        grabber.read()


# The grabber on a video file.
def test_video_file_is_paced_in_order_and_loops(tmp_path):
    # Long enough that a reader held up for a while (up to half the loop) is told from one
    # that goes backwards.
    path, fps, length = tmp_path / "numbered.avi", 30.0, 30
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, SHAPE[1::-1])
    assert writer.isOpened()
    for n in range(length):
        writer.write(numbered(n))  # grey blocks: RGB and BGR alike
    writer.release()

    with FrameGrabber(str(path), **FAST) as grabber:
        frames = read_many(grabber, 2 * length + 10)
    numbers = [number_of(f.image) for f in frames]
    steps = [(b - a) % length for a, b in itertools.pairwise(numbers)]
    # Never the same frame twice, never backwards; skipping one under load would be allowed.
    assert all(1 <= step <= length // 2 for step in steps), numbers
    assert sum(b < a for a, b in itertools.pairwise(numbers)) >= 2, numbers  # loops
    assert all(b.index > a.index for a, b in itertools.pairwise(frames))
    # Paced like a camera: frames at the file's rate, not as fast as they decode.
    grabbed = frames[-1].index - frames[0].index
    assert frames[-1].time - frames[0].time >= 0.9 * grabbed / fps


# Sources that are not there.
def test_a_missing_file_faults_at_construction(tmp_path):
    missing = str(tmp_path / "no-such-video.avi")
    with pytest.raises(HalFault, match=re.escape(repr(missing))) as info:
        FrameGrabber(missing, **FAST)
    assert "no such file" in str(info.value)


def test_a_closed_port_faults_at_construction():
    url = f"http://127.0.0.1:{free_port()}/stream.mjpg"
    with pytest.raises(HalFault, match=re.escape(url)) as info:
        FrameGrabber(url, **{**FAST, "open_timeout": 0.5})
    assert "open_timeout=0.5 s" in str(info.value)


@pytest.mark.parametrize(
    ("source", "kwargs", "complaint"),
    [
        (1.5, {}, "source"),
        (None, {}, "source"),
        (True, {}, "source"),
        (-1, {}, "device index"),
        ("", {}, "empty"),
        ("x.avi", {"open_timeout": -1.0}, "open_timeout"),
        ("x.avi", {"read_timeout": 0.0}, "read_timeout"),
        ("x.avi", {"stall_timeout": math.nan}, "stall_timeout"),
        ("x.avi", {"dead_after": math.inf}, "dead_after"),
        ("x.avi", {"stall_timeout": 2.0, "dead_after": 1.0}, "dead_after must be >="),
    ],
)
def test_grabber_refuses_bad_arguments(source, kwargs, complaint):
    with pytest.raises(ValueError, match=re.escape(complaint)):
        FrameGrabber(source, **kwargs)


def test_read_refuses_bad_arguments(camera):
    with FrameGrabber(camera.url, **FAST) as grabber:
        with pytest.raises(ValueError, match="timeout"):
            grabber.read(timeout=-1.0)
        with pytest.raises(ValueError, match="newer_than"):
            grabber.read(newer_than=1.5)


# The emulated camera itself.
def snapshot_url(server: MjpegServer) -> str:
    return f"http://127.0.0.1:{server.port}{SNAPSHOT_PATH}"


def test_snapshot_is_the_current_frame(camera):
    with urllib.request.urlopen(snapshot_url(camera), timeout=5) as reply:
        assert reply.headers["Content-Type"] == "image/jpeg"
        jpeg = np.frombuffer(reply.read(), dtype=np.uint8)
    image = cv2.cvtColor(cv2.imdecode(jpeg, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    assert 1 <= number_of(image) <= camera.frames_sent


def test_stream_is_multipart_jpeg_with_lengths(camera):
    connection = http.client.HTTPConnection("127.0.0.1", camera.port, timeout=5)
    try:
        connection.request("GET", "/stream.mjpg")
        reply = connection.getresponse()
        kind = reply.getheader("Content-Type")
        boundary = re.fullmatch(r"multipart/x-mixed-replace; boundary=(\S+)", kind).group(1)
        numbers = []
        for _ in range(3):
            assert reply.readline().strip() == b"--" + boundary.encode()
            headers = {}
            while line := reply.readline().strip():
                name, value = line.decode().split(":", 1)
                headers[name.strip().lower()] = value.strip()
            assert headers["content-type"] == "image/jpeg"
            jpeg = reply.read(int(headers["content-length"]))
            assert reply.readline() == b"\r\n"
            numbers.append(number_of(cv2.imdecode(np.frombuffer(jpeg, np.uint8), 1)))
        assert numbers[0] < numbers[1] < numbers[2]
    finally:
        connection.close()


def test_other_paths_are_404(camera):
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(f"http://127.0.0.1:{camera.port}/index.html", timeout=5)
    assert info.value.code == 404


def test_kill_drops_clients_and_refuses_new_ones(camera):
    connection = http.client.HTTPConnection("127.0.0.1", camera.port, timeout=5)
    connection.request("GET", "/stream.mjpg")
    reply = connection.getresponse()
    assert reply.readline().startswith(b"--")
    camera.kill()
    reply.read()  # returns at the end of the stream instead of waiting for a next frame
    connection.close()
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(snapshot_url(camera), timeout=5)


def test_a_client_that_hangs_up_leaves_no_traceback(camera, capfd):
    with socket.create_connection(("127.0.0.1", camera.port), timeout=5) as client:
        client.sendall(b"GET /stream.mjpg HTTP/1.0\r\n\r\n")
        assert client.recv(4096)
    sent = camera.frames_sent
    while camera.frames_sent < sent + 5:  # the server writes to the closed connection
        time.sleep(0.02)
    camera.close()
    assert "Traceback" not in capfd.readouterr().err


def test_frames_that_fail_are_skipped_and_logged_once(caplog):
    calls = Counter()

    def frames() -> np.ndarray:
        if calls.n < 5:
            calls.n += 1
            raise RuntimeError("renderer not ready")
        return calls()

    with caplog.at_level(logging.INFO, logger="hal.mjpeg"), MjpegServer(frames, fps=100) as server:
        while server.frames_sent < 3:
            time.sleep(0.01)
    failures = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(failures) == 1
    assert "frames() failed" in failures[0].getMessage()


@pytest.mark.parametrize(
    ("kwargs", "complaint"),
    [
        ({"fps": 0}, "fps"),
        ({"fps": -30.0}, "fps"),
        ({"fps": math.nan}, "fps"),
        ({"fps": math.inf}, "fps"),
        ({"quality": 0}, "quality"),
        ({"quality": 101}, "quality"),
        ({"quality": 50.5}, "quality"),
        ({"port": -1}, "port"),
    ],
)
def test_server_refuses_bad_arguments(kwargs, complaint):
    with pytest.raises(ValueError, match=complaint):
        MjpegServer(Counter(), **kwargs)


def test_server_refuses_frames_that_are_not_callable():
    with pytest.raises(ValueError, match="frames must be a callable"):
        MjpegServer(numbered(0))
