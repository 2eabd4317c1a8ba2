"""The watchdog's promise, measured on the emulated gantry: after the last step() of a run at
full speed, when the jog cancel reaches the device and when the head is at rest, each counted
from the end of the last step's sends (where the watchdog's clock starts) and from the return of
the last step(). Medians and ranges over ``--trials`` stops, for the default machine and for one
whose X and Y are a third of the speed the controller asks (queued motion builds up).

    .venv/bin/python -m tests.stop_timing --trials 10
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sagabot.hal.emulator.machine import MachineSettings
from sagabot.hal.gantry.protocol import JOG_CANCEL
from tests.gantry_rig import CENTRE, CONFIG, connect, emulated_gantry, wait_at_rest

MACHINES = {
    "default (6000 mm/min, 1500 mm/s^2)": MachineSettings(start=CENTRE),
    "lagging (900 mm/min)": MachineSettings(start=CENTRE, max_rate=(900.0, 900.0, 1000.0, 36000.0)),
}


def _stop(emulator, robot) -> tuple[float | None, float, float]:
    """Seconds from the last step's sends to the cancel (None: none was needed), to rest; and
    from the last step()'s return to rest."""
    robot.reset(np.array([[-6.0, 0.0, 0.0]]))
    robot.drive(np.ones((1, 2)))
    for _ in range(8):
        robot.step()
    returned = time.monotonic()
    sent = robot._motion_watch._since  # where the watchdog's clock started
    assert wait_at_rest(emulator, 10.0)
    rest = emulator.last_moving
    cancels = [t for t, b in emulator.realtime if b == JOG_CANCEL and t > sent]
    cancel = cancels[0] - sent if cancels else None
    return cancel, rest - sent, rest - returned


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=10)
    args = parser.parse_args(argv)
    print(
        f"watchdog {CONFIG.motion.watchdog:g} s, control_dt {CONFIG.motion.control_dt:g} s, "
        f"queue_ahead {CONFIG.motion.queue_ahead:g} s; {args.trials} stops each"
    )
    print(
        "| machine | cancel after the last sends | at rest after the last sends | "
        "at rest after the last step() returned |"
    )
    print("| --- | --- | --- | --- |")
    for name, settings in MACHINES.items():
        with (
            emulated_gantry(settings=settings) as (emulator, camera),
            connect(emulator, camera) as robot,
        ):
            runs = [_stop(emulator, robot) for _ in range(args.trials)]
        cancels = [c for c, _, _ in runs if c is not None]

        def spread(values: list[float]) -> str:
            if not values:
                return "none needed"
            return f"{np.median(values):.3f} s ({min(values):.3f} \u2013 {max(values):.3f})"

        cancel = spread(cancels) + (
            f", in {len(cancels)} of {len(runs)} stops" if len(cancels) < len(runs) else ""
        )
        print(
            f"| {name} | {cancel} | {spread([r for _, r, _ in runs])} | "
            f"{spread([r for _, _, r in runs])} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
