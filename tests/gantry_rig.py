"""An emulated gantry and its camera for tests: the GRBL emulator on a pseudo-terminal and the
MJPEG camera rendering the arena from its head, with the backend connected to them."""

from __future__ import annotations

import contextlib
import time

from sagabot.hal.emulator.camera import EmulatedCamera
from sagabot.hal.emulator.faults import Faults
from sagabot.hal.emulator.pty import GrblEmulator
from sagabot.hal.emulator.settings import MachineSettings
from sagabot.hal.gantry.backend import GantryBackend
from sagabot.hal.gantry.config import GantryConfig
from sagabot.hal.gantry.framegrab import FrameGrabber

CONFIG = GantryConfig()
#: The head starts over the arena's centre, where an operator would leave it.
CENTRE = (*CONFIG.mapping.origin, 0.0, 0.0)


@contextlib.contextmanager
def emulated_gantry(
    *,
    settings: MachineSettings | None = None,
    faults: Faults | None = None,
    start_alarmed: bool = False,
    freeze_after: float | None = None,
    die_after: float | None = None,
    config: GantryConfig = CONFIG,
):
    """(emulator, camera), closed afterwards."""
    settings = settings or MachineSettings(start=CENTRE)
    with (
        GrblEmulator(settings, start_alarmed=start_alarmed, faults=faults) as emulator,
        EmulatedCamera(emulator, config, freeze_after=freeze_after, die_after=die_after) as camera,
    ):
        yield emulator, camera


def connect(emulator, camera, *, config=CONFIG, grabber=None, **kwargs) -> GantryBackend:
    """A gantry backend on the emulated device and camera."""
    return GantryBackend(
        emulator.port,
        camera=grabber or camera.url,
        calibration=camera.calibration,
        config=config,
        **kwargs,
    )


def quick_grabber(camera) -> FrameGrabber:
    """A grabber that gives up on a dead camera within a few seconds."""
    return FrameGrabber(camera.url, read_timeout=0.5, stall_timeout=0.5, dead_after=1.5)


def wait_for(condition, timeout: float) -> bool:
    """Whether ``condition()`` comes true within ``timeout`` seconds (polled every 10 ms)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def wait_stopped(emulator, timeout: float = 1.0) -> bool:
    """Whether the emulated machine stops moving within ``timeout`` seconds."""
    return wait_for(lambda: not emulator.moving, timeout)


def wait_at_rest(emulator, timeout: float = 5.0, still: float = 0.3) -> bool:
    """Whether the emulated machine comes to rest and stays so for ``still`` seconds within
    ``timeout``: a jog line that was waiting for room in the planner runs after a jog cancel
    (gnea/grbl#95) and is stopped by a cancel of its own."""

    def resting() -> bool:
        last = emulator.last_moving
        return not emulator.moving and (last is None or time.monotonic() - last >= still)

    return wait_for(resting, timeout)
