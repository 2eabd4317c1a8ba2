"""The emulated gantry's camera: the MJCF arena rendered (headless MuJoCo) from the emulated
head's current pose and served as MJPEG over HTTP on 127.0.0.1.

The head's pose is the emulator's machine position mapped back to arena units through the gantry
configuration, so the picture follows what the gantry really did (lag and all), not what was
commanded. Faults: the camera can freeze (the stream stays open and goes silent) or die (the
server closes), ``freeze_after`` / ``die_after`` seconds into the run (from the first jog), or at
any time with ``freeze`` and ``kill``.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from sagabot.hal.emulator.mjpeg import DEFAULT_FPS, MjpegServer
from sagabot.hal.emulator.pty import GrblEmulator
from sagabot.hal.gantry.calibration import Calibration, HeadCamera
from sagabot.hal.gantry.config import GantryConfig
from sagabot.model.params import WorldParams

#: How often a wait on the render thread (for a frame, or for a frame to render) looks for a
#: stop or a failed renderer, seconds.
_RENDER_POLL = 0.1
#: How often the fault monitor looks at the run's time, seconds: a freeze or death due comes at
#: most this late.
_FAULT_POLL = 0.01
#: Seconds close() waits for the fault monitor (it wakes every _FAULT_POLL) and for the renderer
#: (a frame under way, then its GL context freed).
_MONITOR_JOIN = 1.0
_RENDERER_JOIN = 2.0


class EmulatedCamera:
    """An MJPEG camera on the emulated head.

    Args:
      emulator: the gantry whose head carries the camera.
      config: the gantry's mapping (machine to arena) and arena wall height.
      calibration: the camera's views (default: ``Calibration.emulated``).
      fps: frames per second rendered and served.
      port: TCP port on 127.0.0.1 (0: any free one).
      freeze_after, die_after: seconds into the run at which the camera freezes or dies.
    """

    def __init__(
        self,
        emulator: GrblEmulator,
        config: GantryConfig | None = None,
        *,
        calibration: Calibration | None = None,
        fps: float = DEFAULT_FPS,
        port: int = 0,
        freeze_after: float | None = None,
        die_after: float | None = None,
        world: WorldParams | None = None,
    ) -> None:
        self.emulator = emulator
        self.config = config or GantryConfig()
        axes, pan = emulator.settings.axes, self.config.mapping.pan_axis
        if pan not in axes:
            raise ValueError(
                f"the emulated machine's axes are {axes} but the gantry config puts the pan on "
                f"{pan} (mapping.pan_axis): a 3-axis machine turns the pan with Z"
            )
        self.calibration = calibration or Calibration.emulated()
        self.world = world or WorldParams()
        self.freeze_after, self.die_after = freeze_after, die_after
        self._stop = threading.Event()
        self._render = threading.Condition()
        self._wanted = self._done = 0
        self._image: np.ndarray | None = None
        self._render_error: Exception | None = None
        self._renderer = threading.Thread(
            target=self._render_loop, name="camera-render", daemon=True
        )
        self._renderer.start()
        self.server = MjpegServer(self._frame, port=port, fps=fps)
        self.url = self.server.url
        self._monitor = threading.Thread(target=self._watch, name="camera-faults", daemon=True)
        self._monitor.start()

    def head_pose(self) -> np.ndarray:
        """(3,) the emulated head's pose in arena units: x, y, heading."""
        position = self.emulator.position
        pan = position[self.config.mapping.pan_index]
        return self.config.mapping.to_arena(np.array([position[0], position[1], pan]))

    def _frame(self) -> np.ndarray:
        """The server's next frame, rendered by the render thread (which owns the GL context:
        an EGL context cannot be used, or freed, from another thread)."""
        with self._render:
            self._wanted += 1
            self._render.notify_all()
            wanted = self._wanted
            while self._done < wanted:
                if self._stop.is_set() or self._render_error is not None:
                    raise RuntimeError(f"the camera's renderer stopped: {self._render_error}")
                self._render.wait(_RENDER_POLL)
            return self._image

    def _render_loop(self) -> None:
        try:
            head = HeadCamera(self.calibration, self.world, wall_height=self.config.wall_height)
        except Exception as error:
            with self._render:
                self._render_error = error
                self._render.notify_all()
            return
        try:
            while not self._stop.is_set():
                with self._render:
                    while self._done >= self._wanted and not self._stop.is_set():
                        self._render.wait(_RENDER_POLL)
                    if self._stop.is_set():
                        return
                    wanted = self._wanted
                image = head.render(self.head_pose())
                with self._render:
                    self._image, self._done = image, wanted
                    self._render.notify_all()
        finally:
            head.close()

    def _watch(self) -> None:
        frozen = dead = False
        while not self._stop.wait(_FAULT_POLL):
            started = self.emulator.run_started
            if started is None:
                continue
            into = time.monotonic() - started
            if not frozen and self.freeze_after is not None and into >= self.freeze_after:
                frozen = True
                self.server.freeze()
            if not dead and self.die_after is not None and into >= self.die_after:
                dead = True
                self.server.kill()

    def freeze(self, frozen: bool = True) -> None:
        self.server.freeze(frozen)

    def kill(self) -> None:
        self.server.kill()

    def close(self) -> None:
        self.server.close()
        self._stop.set()
        self._monitor.join(timeout=_MONITOR_JOIN)
        self._renderer.join(timeout=_RENDERER_JOIN)

    def __enter__(self) -> EmulatedCamera:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
