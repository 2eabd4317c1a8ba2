"""The two devices the firmware scenarios run on, behind one face: GRBL 1.1h itself (grbl-sim
behind socat, hal/emulator/firmware.py) and our emulator set up as the same machine
(hal/emulator/machine.py in its 3-axis GRBL 1.1h mode), each with the camera rendering the arena
from the device's own head position.

A scenario gets a ``Rig``: the port and camera a user would give ``sagabot transfer``, the
gantry config that fits the machine, the head's true position (grbl-sim's step file, or the
emulator's), the real-time bytes the device received, and ``Rig.inject`` for bytes from a
second sender on the same line (an operator's terminal, a reset button)."""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from sagabot.hal.emulator.camera import EmulatedCamera
from sagabot.hal.emulator.faults import Faults
from sagabot.hal.emulator.firmware import PAN_ON_Z, FirmwareGantry
from sagabot.hal.emulator.pty import GrblEmulator
from sagabot.hal.emulator.settings import MachineSettings
from sagabot.hal.gantry.calibration import Calibration
from sagabot.hal.gantry.config import GantryConfig

ROOT = Path(__file__).resolve().parents[2]
#: The gantry config a user of a 3-axis GRBL 1.1h with the pan on Z runs.
XYZ_CONFIG = GantryConfig.load(ROOT / "configs" / "gantry_xyz.toml")
#: The same machine with soft limits on: GRBL 1.1h then counts machine space from 0 at home
#: down to -$13x on every axis, so the arena lies at negative X and Y, and the pan turns in
#: [-720, 0] degrees.
SOFT_LIMITED = dataclasses.replace(
    XYZ_CONFIG,
    mapping=dataclasses.replace(XYZ_CONFIG.mapping, origin=(-200.0, -200.0), pan_offset=-360.0),
    travel=dataclasses.replace(
        XYZ_CONFIG.travel, x=(-400.0, 0.0), y=(-400.0, 0.0), a=(-720.0, 0.0)
    ),
)
#: grbl-sim's settings for each config, and the emulator's machine likewise.
FIRMWARE_SETTINGS = {
    "plain": dict(PAN_ON_Z),
    # In this order: $20=1 needs homing enabled first (error:10).
    "soft limits": {**{k: v for k, v in PAN_ON_Z.items() if k not in (20, 22)}, 22: 1, 20: 1}
    | {132: 720},
}
#: grbl-sim garbles about one status report in 300 to 2000; the emulator, set to garble bytes
#: at this rate, about one in 700.
GARBLE = 2e-5


@dataclasses.dataclass
class Rig:
    """A device and its camera, up."""

    kind: str
    port: str
    camera: str
    calibration: Path
    config: GantryConfig
    config_file: Path
    position: Callable[[], list[float]]
    """The head's true position: machine X, Y, Z (the pan, degrees)."""
    last_moving: Callable[[], float | None]
    """When the true position last changed (time.monotonic())."""
    track: Callable[[], list[tuple[float, ...]]]
    """(time.monotonic(), X, Y, Z) of the true position as it changed."""
    realtime: Callable[[], list[tuple[float, bytes]]]
    """(time.monotonic(), byte) of each real-time byte the device received."""
    inject: Callable[[bytes], None]
    """Bytes from a second sender on the device's line."""
    said: Callable[[], list[tuple[float, str]]]
    """(time.monotonic(), line) of each line the device sent."""
    deafened: Callable[[], int | None]
    """Times the device itself went deaf after a repeated jog cancel (the emulator's own count),
    or None where the device cannot say (GRBL 1.1h)."""
    froze: Callable[[], float | None]
    """When grbl-sim's stepper freeze struck (FirmwareGantry.froze_at), or None; never on the
    emulator."""
    restart: Callable[[], None]
    """Power-cycle grbl-sim and set it up again (after a freeze)."""


def _centre(config: GantryConfig) -> tuple[float, float, float]:
    """The machine position of the arena's centre at heading 0."""
    origin = config.mapping.origin
    return (origin[0], origin[1], config.mapping.pan_offset)


@contextlib.contextmanager
def rig(kind: str, folder: Path, *, grbl_sim: Path | None = None, limits: str = "plain"):
    """A Rig of ``kind`` ("firmware" or "emulator"), its files in ``folder``; ``limits``
    "plain" (configs/gantry_xyz.toml) or "soft limits" (SOFT_LIMITED)."""
    config = XYZ_CONFIG if limits == "plain" else SOFT_LIMITED
    folder.mkdir(parents=True, exist_ok=True)
    config_file = config.save(folder / "gantry.toml")
    calibration = Calibration.emulated()
    calibration_file = calibration.save(folder / "camera.toml")
    with (
        _device(kind, folder, grbl_sim, limits, config) as (device, fields),
        EmulatedCamera(device, config, calibration=calibration) as camera,
    ):
        yield Rig(
            kind=kind,
            camera=camera.url,
            calibration=calibration_file,
            config=config,
            config_file=config_file,
            **fields,
        )


@contextlib.contextmanager
def _device(
    kind: str, folder: Path, grbl_sim: Path | None, limits: str, config: GantryConfig
) -> Iterator[tuple[object, dict]]:
    """The device (what the camera follows) and the Rig's fields that come from it."""
    start = _centre(config)
    values = FIRMWARE_SETTINGS[limits]
    if kind == "firmware":
        with FirmwareGantry(grbl_sim, settings=values, start=start, folder=folder) as fw:
            yield fw, _fields(fw, inject=lambda data: _write_beside(fw.port, data))
        return
    machine = MachineSettings(
        axes="XYZ",
        max_travel=tuple(values[130 + i] for i in range(3)),
        max_rate=tuple(values[110 + i] for i in range(3)),
        acceleration=tuple(values[120 + i] for i in range(3)),
        steps_per_unit=tuple(values[100 + i] for i in range(3)),
        soft_limits=bool(values[20]),
        homing=bool(values[22]),
        report_mask=int(values[10]),
        start=start,
    )
    with GrblEmulator(machine, faults=Faults(garble=GARBLE)) as emulator:
        yield emulator, _fields(emulator, inject=emulator.receive)


def _fields(device, *, inject: Callable[[bytes], None]) -> dict:
    """The Rig's fields a FirmwareGantry or a GrblEmulator gives alike."""
    return {
        "port": device.port,
        "position": lambda: device.position,
        "last_moving": lambda: device.last_moving,
        "track": lambda: list(device.track),
        "realtime": lambda: device.realtime,
        "said": lambda: device.said,
        "inject": inject,
        "deafened": lambda: getattr(device, "deafened", None),
        "froze": lambda: getattr(device, "froze_at", None),
        "restart": getattr(device, "restart", _no_restart),
    }


def _no_restart() -> None:
    raise AssertionError("the emulator has no stepper freeze to restart from")


def _write_beside(port: str, data: bytes) -> None:
    """Write to the device's terminal from a second opener, as a second sender would."""
    fd = os.open(port, os.O_WRONLY | os.O_NOCTTY)
    try:
        os.write(fd, data)
    finally:
        os.close(fd)
