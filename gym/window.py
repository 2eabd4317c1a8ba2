"""A window on the screen that shows an episode's frames as they come ("human" rendering).

It is a plain Tk window (the standard library's tkinter; OpenCV here is the headless build, with
no windows of its own), so it needs a display: on Linux an X server (``DISPLAY``), which Tk
uses under Wayland too, through XWayland.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time

import numpy as np


def display_available() -> bool:
    """Whether a window could be shown here: tkinter is installed and, on Linux and other X11
    systems, ``DISPLAY`` names an X server."""
    if importlib.util.find_spec("tkinter") is None:
        return False
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY"))


class Window:
    """A window that shows RGB frames, at most ``fps`` a second (so an episode plays in real
    time). Closing it by hand stops the showing, not the episode.

    Raises:
      RuntimeError: no display (or no tkinter) here, saying so.
    """

    def __init__(self, title: str, *, fps: float) -> None:
        if importlib.util.find_spec("tkinter") is None:
            raise RuntimeError(
                "render_mode='human' needs tkinter (on Debian: apt-get install python3-tk); "
                "render_mode='rgb_array' needs no display"
            )
        import tkinter

        self._tk = tkinter
        try:
            self._root: tkinter.Tk | None = tkinter.Tk()
        except tkinter.TclError as error:
            raise RuntimeError(
                f"render_mode='human' needs a display, and none could be opened ({error}); "
                "render_mode='rgb_array' needs none"
            ) from error
        self._root.title(title)
        self._root.protocol("WM_DELETE_WINDOW", self.close)
        self._label = tkinter.Label(self._root)
        self._label.pack()
        self._image: tkinter.PhotoImage | None = None
        self._period = 1.0 / fps
        self._shown_at = -np.inf

    @property
    def closed(self) -> bool:
        """Whether the window is gone (closed by hand or by ``close``)."""
        return self._root is None

    def show(self, rgb: np.ndarray) -> None:
        """Show an (H, W, 3) uint8 RGB frame, once the previous one has had its time."""
        if self._root is None:
            return
        height, width, _ = rgb.shape
        ppm = b"P6 %d %d 255\n" % (width, height) + np.ascontiguousarray(rgb, np.uint8).tobytes()
        self._image = self._tk.PhotoImage(master=self._root, data=ppm, format="PPM")
        self._label.configure(image=self._image)
        wait = self._shown_at + self._period - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        self._root.update()
        self._shown_at = time.monotonic()

    def close(self) -> None:
        """Close the window; safe to call again."""
        if self._root is not None:
            root, self._root = self._root, None
            root.destroy()
