"""The emulated gantry as ``sagabot emulate-gantry`` sets it up: its ``--fault KEY=VALUE`` items
parsed and checked (``parse_faults``), and the machine that a gantry config describes
(``machine_settings``). The command line only parses its arguments, calls these and prints.

Light to import (no OpenCV, no MuJoCo): the command line's parser names FAULT_KEYS.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import TYPE_CHECKING

from sagabot.hal.emulator.faults import Faults
from sagabot.hal.emulator.settings import PAN_AXIS, MachineSettings

if TYPE_CHECKING:
    from sagabot.hal.gantry.config import GantryConfig

#: The camera's faults as ``--fault`` names them, and EmulatedCamera's arguments they set.
CAMERA_FAULTS = {"camera_freeze_after": "freeze_after", "camera_die_after": "die_after"}
#: Every fault ``--fault`` takes: the device's and the link's (the fields of Faults), then the
#: camera's.
FAULT_KEYS = (*(field.name for field in dataclasses.fields(Faults)), *CAMERA_FAULTS)
#: The faults given in whole numbers (codes, a count of lines), and the one that is off or on.
_WHOLE = frozenset({"error", "error_after", "alarm"})
_SWITCH = "deaf_on_repeated_cancel"


@dataclasses.dataclass(frozen=True)
class FaultOptions:
    """The ``--fault`` items, parsed and checked."""

    given: dict[str, float]
    """Each fault given, as a number, in the order given."""
    device: Faults
    """The device's and the link's faults (GrblEmulator's ``faults``)."""
    camera: dict[str, float | None]
    """EmulatedCamera's ``freeze_after`` and ``die_after`` (None: not given)."""


def parse_faults(items: Iterable[str]) -> FaultOptions:
    """The ``KEY=VALUE`` items of ``--fault`` (a KEY's dashes read as underscores); ValueError
    naming the first item or value that makes no sense (``Faults.check`` for the device's)."""
    given: dict[str, float] = {}
    for item in items:
        key, _, value = item.partition("=")
        key = key.replace("-", "_")
        if key not in FAULT_KEYS or not value:
            raise ValueError(
                f"--fault must be KEY=VALUE with KEY one of {list(FAULT_KEYS)}, got {item!r}"
            )
        try:
            given[key] = float(value)
        except ValueError as error:
            raise ValueError(f"--fault {key} needs a number, got {value!r}") from error
    for key, value in given.items():
        if key in _WHOLE and value != int(value):
            raise ValueError(f"--fault {key} needs a whole number, got {value:g}")
    if given.get(_SWITCH, 0.0) not in (0.0, 1.0):
        raise ValueError(f"--fault {_SWITCH} is 0 or 1, got {given[_SWITCH]:g}")
    for key in CAMERA_FAULTS:
        if given.get(key, 0.0) < 0:
            raise ValueError(f"--fault {key} must be >= 0 seconds, got {given[key]:g}")
    kinds = {**dict.fromkeys(_WHOLE, int), _SWITCH: bool}
    own = {key: value for key, value in given.items() if key not in CAMERA_FAULTS}
    device = Faults(**{key: kinds.get(key, float)(value) for key, value in own.items()})
    device.check()
    camera = {name: given.get(key) for key, name in CAMERA_FAULTS.items()}
    return FaultOptions(given=given, device=device, camera=camera)


def open_device(
    config: GantryConfig,
    *,
    axes: str,
    faults: FaultOptions,
    start_alarmed: bool = False,
    firmware: str | None = None,
    config_name: str | None = None,
):
    """The device ``sagabot emulate-gantry`` runs, started: the emulator as ``config`` and
    ``axes`` describe it (``machine_settings``), or, with ``firmware`` (a peers folder, or
    "" for the default one), GRBL 1.1h itself (hal/emulator/firmware.py: grbl-sim, 3 axes, the
    pan on Z). ValueError for what the firmware cannot be asked: the emulator's own faults, a
    power-up in Alarm, or axes other than XYZ."""
    if firmware is None:
        from sagabot.hal.emulator.pty import GrblEmulator

        settings = machine_settings(config, axes, config_name)
        return GrblEmulator(settings, start_alarmed=start_alarmed, faults=faults.device)
    from sagabot.hal.emulator.firmware import FirmwareError, for_config

    own = [key for key in faults.given if key not in CAMERA_FAULTS]
    if own or start_alarmed or axes != "XYZ":
        what = (
            f"--fault {', '.join(own)}" if own else "--start-alarmed" if start_alarmed else "--axes"
        )
        raise ValueError(
            f"--firmware runs GRBL 1.1h itself, 3 axes with the pan on Z and none of the "
            f"emulator's faults: drop {what} (--axes XYZ, camera faults only)"
        )
    try:
        return for_config(config, peers=firmware or None, config_name=config_name)
    except FirmwareError as error:
        raise ValueError(f"--firmware: {error}") from error


def machine_settings(
    config: GantryConfig, axes: str, config_name: str | None = None
) -> MachineSettings:
    """The emulated machine with ``axes`` ("XYZ" or "XYZA") that the gantry config describes:
    its X and Y max travel the config's ($130, $131), the head at power-up at the config's origin
    (the arena's centre), the config's RX buffer; the rest that mode's defaults.

    ValueError where the emulator cannot be that machine: X or Y travel below 0 (it counts
    machine positions from 0), or the pan on another axis than the one ``axes`` turns it with.
    ``config_name``, the config's file (None: the default config), goes into the errors.
    """
    defaults = MachineSettings(axes=axes)
    name = config_name or "the default gantry config"
    travel = config.travel
    if min(travel.x[0], travel.y[0]) < 0:
        raise ValueError(
            f"the emulator counts machine positions from 0 up to its travel; {name} has "
            f"travel x {list(travel.x)}, y {list(travel.y)}: give it a config whose X and Y "
            "travel start at 0 or above"
        )
    pan, turns = config.mapping.pan_axis, PAN_AXIS[axes]
    if pan != turns:
        raise ValueError(
            f"--axes {axes} turns the camera's pan with {turns}, but {name} puts it on {pan}: "
            f'give it a config with pan_axis = "{turns}" under [mapping]'
            + (" (configs/gantry_xyz.toml)" if axes == "XYZ" else "")
        )
    origin = config.mapping.origin
    return dataclasses.replace(
        defaults,
        max_travel=(travel.x[1], travel.y[1], *defaults.max_travel[2:]),
        start=(origin[0], origin[1], *defaults.start[2:]),
        rx_buffer=config.serial.rx_buffer,
    )
