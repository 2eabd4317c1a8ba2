"""The frame grabber (hal/gantry/framegrab.py) against the emulated MJPEG camera
(hal/emulator/mjpeg.py), against servers of our own that misbehave as real ones do, and against
video files: new frames only, in order, and stalls, deaths and missing sources reported.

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
import socketserver
import threading
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest

from sagabot.hal.api import BackendClosed, HalFault, HalTimeout
from sagabot.hal.emulator.mjpeg import BOUNDARY, SNAPSHOT_PATH, MjpegServer
from sagabot.hal.gantry.framegrab import Frame, FrameGrabber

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


# Servers that misbehave as real ones do.
#: Padding in each frame of a PlannedServer, bytes. A camera's frames are kilobytes; FFMPEG reads
#: about 2 KB to probe a stream, and opens no stream of smaller frames before the third arrives.
PADDING = 8000


def camera_jpeg(n: int) -> bytes:
    """numbered(n) as a JPEG as large as a camera's, padded with a comment segment."""
    ok, jpeg = cv2.imencode(".jpg", numbered(n))
    assert ok
    comment = b"\xff\xfe" + (PADDING + 2).to_bytes(2, "big") + bytes(PADDING)
    return jpeg[:2].tobytes() + comment + jpeg[2:].tobytes()


class _TcpServer(socketserver.ThreadingTCPServer):
    daemon_threads = True

    def handle_error(self, request, client_address):
        pass  # a grabber that hangs up is what these tests do


class PlannedServer:
    """An MJPEG server that gives each connection what its plan says: ``plan(n)`` gives the
    frames for the n-th connection (1, 2, ...), as frame numbers (numbered images) or bytes
    (sent as they are), sent at ``fps``. After the last, the server goes silent and holds the
    connection open, as one whose source stopped; an endless plan streams on."""

    def __init__(self, plan, *, fps: float = 30.0) -> None:
        self.connections = 0
        self._cond = threading.Condition()
        self._stop = threading.Event()
        server = self

        class Handler(socketserver.StreamRequestHandler):
            def handle(self) -> None:
                while self.rfile.readline().strip():
                    pass  # the request and its headers
                with server._cond:
                    server.connections += 1
                    n = server.connections
                    server._cond.notify_all()
                self.wfile.write(
                    b"HTTP/1.0 200 OK\r\nContent-Type: multipart/x-mixed-replace; "
                    b"boundary=" + BOUNDARY.encode() + b"\r\n\r\n"
                )
                for frame in plan(n):
                    body = frame if isinstance(frame, bytes) else camera_jpeg(frame)
                    head = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                    head += f"Content-Length: {len(body)}\r\n\r\n"
                    self.wfile.write(head.encode() + body + b"\r\n")
                    if server._stop.wait(1.0 / fps):
                        return
                server._stop.wait()

        self._tcp = _TcpServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self._tcp.server_address[1]}/stream.mjpg"
        self._thread = threading.Thread(target=self._tcp.serve_forever, args=(0.05,), daemon=True)
        self._thread.start()

    def wait_for_connections(self, count: int, timeout: float = 20.0) -> None:
        with self._cond:
            assert self._cond.wait_for(lambda: self.connections >= count, timeout), (
                f"{self.connections} connection(s) within {timeout} s, expected {count}"
            )

    def __enter__(self) -> PlannedServer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._stop.set()
        self._tcp.shutdown()
        self._tcp.server_close()
        self._thread.join()


class Clock:
    """A grabber's clock for a test: ``time.monotonic()`` at ``rate`` (0: stopped), plus the
    jumps the test makes with ``jump``."""

    def __init__(self, rate: float = 1.0) -> None:
        self._start = time.monotonic()
        self._rate = rate
        self._offset = 0.0

    def __call__(self) -> float:
        return self._start + self._rate * (time.monotonic() - self._start) + self._offset

    def jump(self, seconds: float) -> float:
        """Move the clock on by ``seconds`` at once; the time it shows after."""
        self._offset += seconds
        return self()


def read_until(grabber: FrameGrabber, wanted, within: float = 20.0) -> Frame:
    """The first frame read for which ``wanted(frame)``; fails after ``within`` seconds."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        with contextlib.suppress(HalTimeout):
            frame = grabber.read(timeout=0.5)
            if wanted(frame):
                return frame
    raise AssertionError(f"no frame as wanted within {within} s (last {grabber.latest})")


def fault_of(grabber: FrameGrabber, within: float = 20.0) -> HalFault:
    """The HalFault that reading ends in; fails after ``within`` seconds without one."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            grabber.read(timeout=0.5)
        except HalTimeout:
            pass
        except HalFault as fault:
            return fault
    raise AssertionError(f"no HalFault within {within} s ({grabber.reconnects} reconnects)")


def test_a_server_that_gives_each_connection_one_frame_is_dead_after_dead_after(caplog):
    """As a server whose source stopped and that sends each new connection its last frame: every
    reopen gives that one frame, which is no sign of life, so once dead_after has passed the
    camera is dead, and the old frame is never handed out again as a new one."""
    clock = Clock()
    caplog.set_level(logging.INFO, logger="sagabot.hal.gantry.framegrab")
    slow_death = {**FAST, "dead_after": 60.0}
    with (
        PlannedServer(lambda n: [1]) as server,
        FrameGrabber(server.url, **slow_death, clock=clock) as grabber,
    ):
        assert number_of(grabber.read().image) == 1
        server.wait_for_connections(3)  # two reopens so far, each given the frame
        clock.jump(61.0)
        message = str(fault_of(grabber))  # judged by an attempt begun after the jump
        assert grabber.latest.index == 1
        assert grabber.reconnects == 0
    assert "stayed dead" in message and server.url in message, message
    assert re.search(r"\d+ reopen attempt\(s\), \d+ of which gave frames for less", message)
    said = [r.getMessage() for r in caplog.records if r.name == "sagabot.hal.gantry.framegrab"]
    assert not any("is back" in m for m in said), said


def test_a_server_that_comes_back_streaming_after_one_frame_connections_is_back(caplog):
    """The same server, until its source comes back: a connection that keeps streaming shows
    life, so when it stalls later that is a stall, not a death, however long the one-frame
    connections went on."""
    stop_third = threading.Event()

    def plan(n):
        if n <= 2:
            return [1]
        if n == 3:
            return itertools.takewhile(lambda _: not stop_third.is_set(), itertools.count(2))
        return itertools.count(1000)

    clock = Clock()
    caplog.set_level(logging.INFO, logger="sagabot.hal.gantry.framegrab")
    with (
        PlannedServer(plan) as server,
        FrameGrabber(server.url, **{**FAST, "dead_after": 60.0}, clock=clock) as grabber,
    ):
        grabber.read()
        back = read_until(grabber, lambda f: number_of(f.image) >= 2)
        assert grabber.reconnects == 1
        read_until(grabber, lambda f: f.time - back.time >= FAST["stall_timeout"])
        jumped = clock.jump(61.0)  # past dead_after since the first frame
        read_until(grabber, lambda f: f.time >= jumped)
        stop_third.set()
        read_until(grabber, lambda f: number_of(f.image) >= 1000)
        assert grabber.reconnects == 2
    said = [r.getMessage() for r in caplog.records if r.name == "sagabot.hal.gantry.framegrab"]
    assert sum("is back" in m for m in said) == 2, said


def test_a_stream_that_stalls_is_reopened_at_its_read_timeout():
    """After an FFMPEG read timeout the capture gives no further frame, though the server
    (silent on its first connection) streams on a new one. The grabber's clock is stopped, so
    stall_timeout never passes: only the read timeout can have reopened it."""
    stop_first = threading.Event()

    def plan(n):
        if n == 1:
            return itertools.takewhile(lambda _: not stop_first.is_set(), itertools.count(1))
        return itertools.count(1000)

    patient = {**FAST, "stall_timeout": 60.0, "dead_after": 60.0}
    with (
        PlannedServer(plan) as server,
        FrameGrabber(server.url, **patient, clock=Clock(rate=0.0)) as grabber,
    ):
        grabber.read()
        stop_first.set()
        read_until(grabber, lambda f: number_of(f.image) >= 1000)
        assert grabber.reconnects >= 1


def test_frames_that_do_not_decode_are_skipped_on_the_same_connection():
    """A read that fails at once on a frame that is not a JPEG is no reason to reconnect."""

    def plan(n):
        return itertools.chain(range(1, 6), [b"not a jpeg"] * 2, itertools.count(6))

    patient = {**FAST, "read_timeout": 2.0, "stall_timeout": 2.0}
    with PlannedServer(plan) as server, FrameGrabber(server.url, **patient) as grabber:
        read_until(grabber, lambda f: number_of(f.image) >= 8)
        assert grabber.reconnects == 0
        assert server.connections == 1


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


def test_a_raw_mjpeg_file_loops_without_reconnecting(tmp_path, caplog):
    """A .mjpeg of concatenated JPEGs: FFMPEG says rewinding it worked and then reads nothing
    (and reports 25 fps, and no frame count). Opening it again to loop is no reconnect."""
    path, length = tmp_path / "numbered.mjpeg", 10
    path.write_bytes(
        b"".join(cv2.imencode(".jpg", numbered(n))[1].tobytes() for n in range(length))
    )
    caplog.set_level(logging.INFO, logger="sagabot.hal.gantry.framegrab")
    with FrameGrabber(str(path), **FAST) as grabber:
        frames = read_many(grabber, 2 * length + 5)
        assert grabber.reconnects == 0
    numbers = [number_of(f.image) for f in frames]
    steps = [(b - a) % length for a, b in itertools.pairwise(numbers)]
    assert all(1 <= step <= length // 2 for step in steps), numbers
    assert sum(b < a for a, b in itertools.pairwise(numbers)) >= 2, numbers  # loops
    said = [r.getMessage() for r in caplog.records if r.name == "sagabot.hal.gantry.framegrab"]
    assert not any("is back" in m or "stalled" in m for m in said), said


# Sources that are not there.
def _directory(tmp_path):
    (tmp_path / "video.avi").mkdir()
    return tmp_path / "video.avi"


def _empty_mjpeg(tmp_path):
    (tmp_path / "empty.mjpeg").write_bytes(b"")
    return tmp_path / "empty.mjpeg"


def _junk_avi(tmp_path):
    (tmp_path / "junk.avi").write_bytes(np.random.default_rng(0).bytes(5000))
    return tmp_path / "junk.avi"


@pytest.mark.parametrize(
    ("make", "says"),
    [
        (lambda tmp_path: tmp_path / "no-such-video.avi", "no such file"),
        (_directory, "a directory, not a video file"),
        (_junk_avi, "could not open it as a video"),
        (_empty_mjpeg, "opened it but read no frame"),  # FFMPEG opens an empty .mjpeg
    ],
)
def test_a_file_that_cannot_be_played_faults_at_once_saying_why(tmp_path, make, says):
    # A long open_timeout: a file that fails does not wait for it, nor blame it.
    path = str(make(tmp_path))
    with pytest.raises(HalFault, match=re.escape(repr(path))) as info:
        FrameGrabber(path, **{**FAST, "open_timeout": 30.0})
    message = str(info.value)
    assert says in message, message
    assert "open_timeout" not in message, message


def test_a_closed_port_faults_at_construction():
    url = f"http://127.0.0.1:{free_port()}/stream.mjpg"
    with pytest.raises(HalFault, match=re.escape(url)) as info:
        FrameGrabber(url, **{**FAST, "open_timeout": 0.5})
    assert "open_timeout=0.5 s" in str(info.value)


def test_a_server_that_never_answers_faults_with_its_open_timing_out():
    """The kernel takes the connections; nothing is ever sent. The open under way when
    open_timeout passes is waited for, so that the error says how it ended."""
    with socket.create_server(("127.0.0.1", 0)) as silent:
        url = f"http://127.0.0.1:{silent.getsockname()[1]}/stream.mjpg"
        with pytest.raises(HalFault, match=re.escape(url)) as info:
            FrameGrabber(url, **{**FAST, "open_timeout": 1.0})
    message = str(info.value)
    assert "opening it timed out after" in message, message
    assert "open_timeout=1 s" in message, message
    assert "last error: none" not in message, message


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

    logger = "sagabot.hal.emulator.mjpeg"
    with caplog.at_level(logging.INFO, logger=logger), MjpegServer(frames, fps=100) as server:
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
