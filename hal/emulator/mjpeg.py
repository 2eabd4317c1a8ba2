"""An MJPEG-over-HTTP camera on 127.0.0.1: the emulated gantry's camera, and a source with faults
on demand for testing the frame grabber (hal/gantry/framegrab.py).

``GET /stream.mjpg`` answers ``multipart/x-mixed-replace`` with one JPEG part per frame, each
with its own ``Content-Type`` and ``Content-Length``, as IP cameras and ``mjpg-streamer`` do;
``GET /snapshot.jpg`` answers the newest frame as one JPEG; any other path is 404.

One producer thread calls ``frames()`` at ``fps`` and encodes each image once; every client is
sent the same frames. A client that connects is sent the next frame produced, never an old one,
so that a frozen camera sends nothing to anyone. Faults: ``MjpegServer.freeze`` keeps the
connections open but produces and sends nothing; ``MjpegServer.kill`` closes every
connection and the listening socket, as a camera that lost power.
"""

from __future__ import annotations

import contextlib
import http.server
import logging
import math
import numbers
import socket
import socketserver
import sys
import threading
import time
from collections.abc import Callable

import cv2
import numpy as np

logger = logging.getLogger(__name__)

#: Frames produced per second by default: the emulated gantry's camera's rate (camera.py, sagabot
#: emulate-gantry --fps).
DEFAULT_FPS = 30.0
#: JPEG quality of the frames served, 1 to 100, by default.
DEFAULT_QUALITY = 90
BOUNDARY = "sagabotframe"
STREAM_PATH = "/stream.mjpg"
SNAPSHOT_PATH = "/snapshot.jpg"
#: How long a snapshot waits for the first frame before answering 503, seconds.
SNAPSHOT_WAIT = 2.0
#: How often waiting handlers and the accept loop look for a kill or close, seconds.
POLL_INTERVAL = 0.05
#: A client that takes longer than this to send its request or take a frame is dropped, seconds.
CLIENT_TIMEOUT = 10.0


class MjpegServer:
    """An MJPEG camera serving the images of ``frames()`` over HTTP until ``close``.

    Args:
      frames: returns the current image, (H, W, 3) uint8 RGB. Called from one producer thread,
        ``fps`` times a second. An exception or a malformed image skips that frame; a run of
        failures is logged once.
      host: the address to listen on.
      port: the TCP port; 0 picks a free one (see ``port`` and ``url``).
      fps: frames produced per second, > 0.
      quality: JPEG quality, 1 to 100.
    """

    def __init__(
        self,
        frames: Callable[[], np.ndarray],
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        fps: float = DEFAULT_FPS,
        quality: int = DEFAULT_QUALITY,
    ) -> None:
        if not callable(frames):
            raise ValueError(f"frames must be a callable returning an image, got {frames!r}")
        if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not 0 < fps < math.inf:
            raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
        if isinstance(quality, bool) or not isinstance(quality, int) or not 1 <= quality <= 100:
            raise ValueError(f"quality must be an integer in 1..100, got {quality!r}")
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(
                f"port must be an integer in 0..65535 (0: any free port), got {port!r}"
            )
        self._frames = frames
        self._period = 1.0 / float(fps)
        self._quality = quality
        self._cond = threading.Condition()
        self._jpeg: bytes | None = None
        self._sent = 0
        self._fresh_from = 0
        self._frozen = False
        self._killed = False
        self._closed = False
        self._stop = threading.Event()
        self._httpd = _HttpServer((host, port), _Handler, self)
        self.port: int = self._httpd.server_address[1]
        self.url = f"http://{host}:{self.port}{STREAM_PATH}"
        self._producer = threading.Thread(target=self._produce, name="mjpeg-producer", daemon=True)
        self._acceptor = threading.Thread(
            target=self._httpd.serve_forever,
            kwargs={"poll_interval": POLL_INTERVAL},
            name="mjpeg-server",
            daemon=True,
        )
        self._producer.start()
        self._acceptor.start()

    @property
    def frames_sent(self) -> int:
        """Frames produced so far: each was offered to every connected client."""
        return self._sent

    def freeze(self, frozen: bool = True) -> None:
        """Fault: while frozen, connections stay open but no frame is produced or sent (and
        ``frames()`` is not called); a snapshot shows the last frame made before."""
        with self._cond:
            if self._frozen and not frozen:
                self._fresh_from = self._sent  # a frame made before the freeze is not sent after
            self._frozen = bool(frozen)

    def kill(self) -> None:
        """Fault: the camera dies. Every client connection and the listening socket are closed,
        so new connections are refused. There is no coming back: make a new server."""
        with self._cond:
            if self._killed:
                return
            self._killed = True
            self._cond.notify_all()
        self._httpd.shutdown()  # stop accepting first, so that nobody connects in between
        self._httpd.drop_clients()
        self._httpd.server_close()  # closes the listening socket, joins the handler threads

    def close(self) -> None:
        """Stop serving and producing, and join every thread. Safe to call again."""
        if self._closed:
            return
        self._closed = True
        self.kill()
        self._stop.set()
        self._producer.join()
        self._acceptor.join()

    def __enter__(self) -> MjpegServer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # The producer: one image per tick, encoded once, handed to every client.
    def _produce(self) -> None:
        failing = False  # log the first failure of a run, not one per frame
        due = time.monotonic()
        while not self._stop.is_set():
            if not self._frozen:
                try:
                    jpeg = self._encode(self._frames())
                except Exception:
                    if not failing:
                        logger.exception("MJPEG camera %s: frames() failed; skipping", self.url)
                    failing = True
                else:
                    if failing:
                        logger.info("MJPEG camera %s: frames() works again", self.url)
                    failing = False
                    with self._cond:
                        self._jpeg = jpeg
                        self._sent += 1
                        self._cond.notify_all()
            due += self._period
            now = time.monotonic()
            if now > due + self._period:  # fell behind: drop the missed ticks, not burst them
                due = now
            self._stop.wait(max(0.0, due - now))

    def _encode(self, image: object) -> bytes:
        """An (H, W, 3) uint8 RGB image as JPEG bytes."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(
                f"frames() must return an (H, W, 3) uint8 RGB image, "
                f"got shape {image.shape} dtype {image.dtype}"
            )
        bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        ok, buffer = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self._quality])
        if not ok:
            raise ValueError(f"cv2.imencode could not encode an image of shape {image.shape}")
        return buffer.tobytes()

    # What the request handlers use.
    def _next_frame(self, after: int) -> tuple[int, bytes] | None:
        """The first frame produced after number ``after``, waiting for it; None once killed."""
        with self._cond:
            while not self._killed:
                if self._sent > max(after, self._fresh_from) and not self._frozen:
                    return self._sent, self._jpeg
                self._cond.wait(POLL_INTERVAL)
        return None

    def _snapshot(self) -> bytes | None:
        """The newest frame, waiting up to ``SNAPSHOT_WAIT`` for the first; None if there is
        none."""
        with self._cond:
            self._cond.wait_for(lambda: self._jpeg is not None or self._killed, SNAPSHOT_WAIT)
            return None if self._killed else self._jpeg


class _HttpServer(http.server.ThreadingHTTPServer):
    """The HTTP side: knows its camera and its open client sockets, so that kill can drop them."""

    daemon_threads = True

    def __init__(self, address: tuple[str, int], handler: type, camera: MjpegServer) -> None:
        self.camera = camera
        self._clients: set[socket.socket] = set()
        self._clients_lock = threading.Lock()
        super().__init__(address, handler)

    def server_bind(self) -> None:
        # HTTPServer's own looks the host up in DNS (getfqdn), which can take seconds offline.
        socketserver.TCPServer.server_bind(self)
        self.server_name, self.server_port = self.server_address[:2]

    def process_request(self, request: socket.socket, client_address: object) -> None:
        with self._clients_lock:
            self._clients.add(request)
        super().process_request(request, client_address)

    def shutdown_request(self, request: socket.socket) -> None:
        with self._clients_lock:
            self._clients.discard(request)
        super().shutdown_request(request)

    def drop_clients(self) -> None:
        """Cut every client connection, as a dead camera does."""
        with self._clients_lock:
            clients = list(self._clients)
        for client in clients:
            with contextlib.suppress(OSError):
                client.shutdown(socket.SHUT_RDWR)

    def handle_error(self, request: object, client_address: object) -> None:
        # A client that goes away mid-frame is normal for a camera: no traceback on stderr.
        if isinstance(sys.exc_info()[1], OSError):
            logger.debug("MJPEG client %s: connection lost", client_address, exc_info=True)
        else:
            logger.exception("MJPEG client %s: the request handler failed", client_address)


class _Handler(http.server.BaseHTTPRequestHandler):
    server: _HttpServer
    protocol_version = "HTTP/1.0"
    timeout = CLIENT_TIMEOUT

    def do_GET(self) -> None:
        path = self.path.split("?", 1)[0]
        try:
            if path == STREAM_PATH:
                self._stream()
            elif path == SNAPSHOT_PATH:
                self._send_snapshot()
            else:
                self.send_error(404, f"no such path {path!r}: try {STREAM_PATH} or {SNAPSHOT_PATH}")
        except OSError:  # the client went away, or kill() cut the connection
            logger.debug("MJPEG client %s gone", self.client_address)
            self.close_connection = True

    def _stream(self) -> None:
        camera = self.server.camera
        self.send_response(200)
        self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
        self.send_header("Cache-Control", "no-cache, no-store, must-revalidate")
        self.send_header("Pragma", "no-cache")
        self.send_header("Connection", "close")
        self.end_headers()
        self.wfile.flush()
        sent = camera.frames_sent  # a new client gets the next frame, not an old one
        while (frame := camera._next_frame(sent)) is not None:
            sent, jpeg = frame
            head = (
                f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n"
            )
            self.wfile.write(head.encode("ascii") + jpeg + b"\r\n")
            self.wfile.flush()

    def _send_snapshot(self) -> None:
        jpeg = self.server.camera._snapshot()
        if jpeg is None:
            self.send_error(503, "the camera has produced no frame")
            return
        self.send_response(200)
        self.send_header("Content-Type", "image/jpeg")
        self.send_header("Content-Length", str(len(jpeg)))
        self.send_header("Cache-Control", "no-cache, no-store, must-revalidate")
        self.end_headers()
        self.wfile.write(jpeg)

    def log_message(self, format: str, *args: object) -> None:
        logger.debug("MJPEG %s: " + format, self.client_address, *args)
