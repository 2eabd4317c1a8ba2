"""What the controller needs of the GRBL device, checked at connect: the pan on an axis the device
has, and the rates, accelerations, planner and travel to follow the robot's motion. Pure
functions of what the device told (its status report, ``$$`` and ``$I``) and the configuration:
the errors say what to set, the warnings what the head will do instead."""

from __future__ import annotations

import math

from sagabot.hal.api import HalFault
from sagabot.hal.gantry import protocol
from sagabot.hal.gantry.config import STOPPING_MARGIN, GantryConfig
from sagabot.model.params import WorldParams


def check_axes(count: int, config: GantryConfig, port: str) -> None:
    """HalFault, saying what to set, if the pan axis is not among the ``count`` axes the
    device's status reports give."""
    mapping = config.mapping
    have = protocol.MACHINE_AXES[:count]
    if mapping.pan_index < count:
        return
    if count == 3:
        hint = (
            'for a 3-axis GRBL 1.1 whose Z drives the pan, set pan_axis = "Z" under '
            "[mapping] in the gantry config (configs/gantry_xyz.toml is the default one so "
            "changed: sagabot transfer --gantry-config configs/gantry_xyz.toml)"
        )
    else:
        hint = f"set pan_axis under [mapping] to one of {[a for a in have if a in 'ZABC']}"
    raise HalFault(
        f"the device on {port} reports {count} axes ({', '.join(have)}) but the pan "
        f"is configured on {mapping.pan_axis} (mapping.pan_axis): {hint}"
    )


def pan_index(build: protocol.BuildInfo, config: GantryConfig, port: str) -> int:
    """Where the pan is among a status report's positions: from ``$I``'s AXS line where the
    device gives one (grblHAL), else from the configured axis; HalFault where AXS lacks it."""
    axes, pan = build.axes, config.mapping.pan_axis
    if axes is None:
        return config.mapping.pan_index
    if axes[:2] != "XY" or pan not in axes:
        raise HalFault(
            f"the device on {port} has the axes {axes} ($I) but the gantry needs X, Y "
            f"and the pan on {pan} (mapping.pan_axis): set pan_axis under [mapping] to one "
            f"of {list(axes[2:])}"
        )
    return axes.index(pan)


def shortfalls(
    settings: dict[int, float], config: GantryConfig, world: WorldParams, pan: int
) -> list[tuple[int, str, str, float, float, str]]:
    """The device's rate and acceleration settings that fall short of the controller's
    needs: (setting, axis, what, needed, set, unit) each. The top speed and turn rate need
    $110, $111 and the pan's max rate; reaching them from rest within one control timestep
    needs the accelerations."""
    m, dt = config.mapping, config.motion.control_dt
    speed = world.top_speed * m.scale  # mm/s
    turn = math.degrees(2.0 * world.top_speed / world.wheel_base)  # degrees/s
    wanted = [
        (110, "X", "max rate", speed * 60.0, "mm/min"),
        (111, "Y", "max rate", speed * 60.0, "mm/min"),
        (110 + pan, m.pan_axis, "max rate", turn * 60.0, "degrees/min"),
        (120, "X", "acceleration", speed / dt, "mm/s^2"),
        (121, "Y", "acceleration", speed / dt, "mm/s^2"),
        (120 + pan, m.pan_axis, "acceleration", turn / dt, "degrees/s^2"),
    ]
    return [
        (key, axis, what, need, settings[key], unit)
        for key, axis, what, need, unit in wanted
        if key in settings and settings[key] < need - 1e-9
    ]


def top_speed_stop(
    settings: dict[int, float], config: GantryConfig, world: WorldParams, pan: int
) -> float:
    """Seconds the head takes to stop from the robot's top speed and turn rate at the
    machine's accelerations ($120..), where they are known."""
    m = config.mapping
    speed, turn = world.top_speed * m.scale, math.degrees(2.0 * world.top_speed / world.wheel_base)
    speeds = {0: speed, 1: speed, pan: turn}
    times = [v / settings[120 + i] for i, v in speeds.items() if settings.get(120 + i, 0) > 0]
    return max(times, default=0.0)


def warnings(
    settings: dict[int, float],
    planner_blocks: int | None,
    config: GantryConfig,
    world: WorldParams,
    pan: int,
) -> list[str]:
    """Where the device's own settings cannot give what the configuration asks: max rates
    ($110.., units/min) below the robot's top speed and turn rate, accelerations ($120..,
    units/s^2) that cannot reach them within one control timestep (the head would lag the
    controller), a planner too small for a timestep queued ahead, a deceleration longer than
    the watchdog's margin, or max travel ($130..) shorter than our own travel (the firmware
    would refuse moves)."""
    said = [
        f"gantry: ${key} ({axis} {what}) is {have:g} {unit} but the controller needs "
        f"{need:g}: the head will lag the controller"
        for key, axis, what, need, have, unit in shortfalls(settings, config, world, pan)
    ]
    jogs = config.motion.jogs_per_step
    if planner_blocks is not None and planner_blocks < 2 * jogs:
        said.append(
            f"gantry: the planner holds {planner_blocks} blocks ($I) but a timestep queued "
            f"ahead of the one running needs {2 * jogs} (twice motion.jogs_per_step = {jogs}): "
            "jogs will wait for room and the head lag"
        )
    decel = top_speed_stop(settings, config, world, pan)
    if decel > STOPPING_MARGIN:
        said.append(
            f"gantry: the head takes {decel:.3f} s to decelerate from the robot's top speed at "
            f"the machine's accelerations ($120..), more than {STOPPING_MARGIN:g} s: after the "
            f"watchdog's cancel ({config.motion.watchdog:g} s after the last step's jogs) it "
            "goes on that much longer"
        )
    travel = config.travel
    for axis, key, (low, high) in (("x", 130, travel.x), ("y", 131, travel.y)):
        if key in settings and high - low > settings[key] + 1e-6:
            said.append(
                f"gantry: travel.{axis} spans {high - low:g} mm but the machine's ${key} max "
                f"travel is {settings[key]:g} mm"
            )
    return said
