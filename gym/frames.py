"""Pictures of an episode as it runs, drawn by the trial videos' renderer
(``sagabot.model.render``): the arena from above, the robot as an arrow, its trail so far and an
inset of both photoreceptors. Rendering is headless OpenGL (``MUJOCO_GL=egl``, which the sagabot
package sets unless it is set already)."""

from __future__ import annotations

import numpy as np

from sagabot.hal.sim import SimBackend
from sagabot.model.render import DEFAULT_VIDEO_SIZE, TrialRenderer

#: Frames per second that play an episode in real time (one per 0.1 s control timestep).
FPS = 10


class Frames:
    """Records one robot of a SimBackend at each control timestep and renders the latest record.

    Args:
      backend: the robots.
      robot: which one to picture.
      size: the frames' side, pixels (even, >= 64).
    """

    def __init__(self, backend: SimBackend, *, robot: int = 0, size: int = DEFAULT_VIDEO_SIZE):
        self.recorder = backend.recorder(robot)
        self.size = size
        self._renderer: TrialRenderer | None = None

    def clear(self) -> None:
        """Forget the records: a new episode starts."""
        self.recorder.clear()

    def record(self, photo: np.ndarray) -> None:
        """Record the robot now, with the photoreceptor values just read: (2,) or (N, 2)."""
        self.recorder.record(photo=photo)

    def frame(self) -> np.ndarray:
        """(size, size, 3) uint8 RGB picture of the latest record."""
        if len(self.recorder) == 0:
            raise RuntimeError("nothing to render before the first reset()")
        if self._renderer is None:
            # The OpenGL context is made once, at the first frame.
            self._renderer = TrialRenderer(self.recorder, size=self.size)
        else:
            self._renderer.refresh()
        # The renderer draws OpenCV's BGR; Gymnasium's frames are RGB.
        return np.ascontiguousarray(self._renderer.frame(-1)[:, :, ::-1])

    def close(self) -> None:
        """Free the OpenGL context; safe to call again."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
