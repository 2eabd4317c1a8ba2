"""The watchdog's stop, measured on GRBL 1.1h itself (grbl-sim) and on the emulator set up as the
same machine (tests/firmware/rigs.py): a run at the robot's top speed, then no step; when the
jog cancel reached the device and when the head came to rest (its true position: grbl-sim's step
file, the emulator's own), both counted from the last line sent (where the watchdog's clock
starts), and how far the head went after the cancel. Medians and ranges over ``--stops`` stops.

    .venv/bin/python -m tests.stop_timing --stops 20 [--device emulator|firmware|both]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from sagabot.hal.emulator.firmware import build, peers_folder
from sagabot.hal.gantry.backend import GantryBackend
from sagabot.hal.gantry.protocol import JOG_CANCEL
from tests.firmware.rigs import rig

#: Seconds the head must stay still to count as at rest.
STILL = 0.4


def _stops(r, count: int) -> list[tuple[float, float, float]]:
    """(cancel, rest, travel) of ``count`` stops: seconds from the last line sent to the jog
    cancel reaching the device and to the head at rest, and the mm it went after the cancel."""
    found = []
    with GantryBackend(
        r.port, camera=r.camera, calibration=r.calibration, config=r.config
    ) as robot:
        for i in range(count):
            robot.reset(
                np.array([[-6.0 if i % 2 == 0 else 6.0, 0.0, 0.0 if i % 2 == 0 else np.pi]])
            )
            robot.drive(np.ones((1, 2)))
            for _ in range(6):
                robot.step()
            sent = robot.session.last_sent
            while time.monotonic() - (r.last_moving() or 0.0) < STILL:
                time.sleep(0.02)
            rest = r.last_moving()
            cancels = [t for t, b in r.realtime() if b == JOG_CANCEL and t > sent]
            track = r.track()
            cancel = cancels[0] if cancels else rest
            before = [p for p in track if p[0] <= cancel] or track[:1]
            travel = float(np.linalg.norm(np.array(track[-1][1:3]) - np.array(before[-1][1:3])))
            found.append((cancel - sent, rest - sent, travel))
    return found


def _spread(values: list[float], unit: str) -> str:
    return f"{statistics.median(values):.3f} {unit} ({min(values):.3f} \u2013 {max(values):.3f})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stops", type=int, default=20)
    parser.add_argument("--device", choices=("emulator", "firmware", "both"), default="both")
    args = parser.parse_args(argv)
    kinds = ("emulator", "firmware") if args.device == "both" else (args.device,)
    print(
        "| device | cancel after the last line sent | at rest after the last line sent | "
        "travel after the cancel |"
    )
    print("| --- | --- | --- | --- |")
    for kind in kinds:
        grbl_sim = None
        if kind == "firmware":
            peers = peers_folder()
            if peers is None:
                raise SystemExit("no ../shared/peers (or $SAGABOT_PEERS): grbl-sim is not at hand")
            grbl_sim = build(peers)
        with (
            tempfile.TemporaryDirectory() as folder,
            rig(kind, Path(folder), grbl_sim=grbl_sim) as r,
        ):
            runs = _stops(r, args.stops)
        name = "GRBL 1.1h (grbl-sim)" if kind == "firmware" else "emulator"
        print(
            f"| {name} | {_spread([c for c, _, _ in runs], 's')} | "
            f"{_spread([r for _, r, _ in runs], 's')} | {_spread([t for _, _, t in runs], 'mm')} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
