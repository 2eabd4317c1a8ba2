"""The gantry guide's transfer table (docs/guides/gantry.md): ``examples/evolved`` from its four
starts on the emulated gantry, each a few times, in 4-axis (pan on A) or 3-axis (pan on Z) mode,
with E on the gantry and in the simulator, the distance between the trajectories, the pose lag,
and how often a status poll just before a timestep's end found the head stopped. With
``--drives``, the simulator's E and its distance from each gantry run on each drive instead
(docs/results/benchmarks.md).

    .venv/bin/python -m tests.transfer_series --axes XYZ --runs 3 [--queue-ahead 0]
    .venv/bin/python -m tests.transfer_series --axes XYZ --runs 3 --drives wheels planar
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import tempfile
from pathlib import Path

import numpy as np

from sagabot.evolution.source import load_controller
from sagabot.evolution.transfer import run_controller, trajectory_distance, transfer
from sagabot.hal.emulator.settings import MachineSettings
from sagabot.hal.sim import SimBackend
from sagabot.model.params import DRIVES, WorldParams
from tests.gantry_rig import CENTRE, CONFIG, connect, emulated_gantry

EVOLVED = Path(__file__).resolve().parent.parent / "examples" / "evolved"
DASH = "\u2013"  # the table's ranges
STARTS = ((15.0, 3.0, 2.0), (-10.0, 10.0, 0.5), (0.0, -16.0, 3.0), (-14.0, -6.0, -1.0))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--axes", choices=("XYZA", "XYZ"), default="XYZA")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--queue-ahead", type=float, default=CONFIG.motion.queue_ahead)
    parser.add_argument("--drives", nargs="+", choices=DRIVES, help="the simulator's drives")
    args = parser.parse_args(argv)
    if args.drives:
        return _drives(args)
    logging.basicConfig(level=logging.WARNING)
    pan = "A" if args.axes == "XYZA" else "Z"
    config = dataclasses.replace(
        CONFIG,
        mapping=dataclasses.replace(CONFIG.mapping, pan_axis=pan),
        motion=dataclasses.replace(CONFIG.motion, queue_ahead=args.queue_ahead),
    )
    start = CENTRE if pan == "A" else CENTRE[:3]
    print(
        f"axes {args.axes} (pan on {pan}), queue_ahead {args.queue_ahead:g} s, "
        f"{args.runs} runs of {args.steps} steps per start"
    )
    print(
        "| start | E on the gantry | E in the simulator | distance mean / max | pose lag mean "
        "/ max | head stopped before a step's end | late steps, watchdog stops, faults |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for pose in STARTS:
        rows = []
        for _ in range(args.runs):
            settings = MachineSettings(axes=args.axes, start=start)
            with (
                tempfile.TemporaryDirectory() as out,
                emulated_gantry(settings=settings, config=config) as (emulator, camera),
                connect(emulator, camera, config=config) as robot,
            ):
                try:
                    made = transfer(
                        EVOLVED, out, robot, label="gantry", start=np.array(pose), steps=args.steps
                    )
                except Exception as error:
                    rows.append({"fault": f"{type(error).__name__}: {error}"})
                    continue
                d = made.details
                rows.append(
                    {
                        "e": made.score,
                        "sim": made.sim_score,
                        "dmean": float(made.distance.mean()),
                        "dmax": float(made.distance.max()),
                        "lag": d["pose_lag"],
                        "dry": (d["dry_polls"], d["lead_polls"]),
                        "late": d["overruns"],
                        "trips": d["watchdog_trips"],
                        "fault": None,
                    }
                )
        ok = [r for r in rows if r["fault"] is None]
        faults = [r["fault"] for r in rows if r["fault"] is not None]

        def span(key, rows=ok):
            values = [r[key] for r in rows]
            return f"{min(values):.1f} {DASH} {max(values):.1f}" if values else "-"

        lag_mean = [r["lag"]["mean"] for r in ok]
        lag_max = [r["lag"]["max"] for r in ok]
        dry = sum(r["dry"][0] for r in ok), sum(r["dry"][1] for r in ok)
        print(
            f"| {', '.join(f'{v:g}' for v in pose)} ({len(rows)} runs) | {span('e')} | "
            f"{ok[0]['sim']:.1f} | "
            if ok
            else f"| {pose} | - | - | ",
            end="",
        )
        if ok:
            print(
                f"{min(r['dmean'] for r in ok):.2f} {DASH} {max(r['dmean'] for r in ok):.2f} / "
                f"{min(r['dmax'] for r in ok):.2f} {DASH} {max(r['dmax'] for r in ok):.2f} | "
                f"{min(lag_mean):.2f} {DASH} {max(lag_mean):.2f} / {max(lag_max):.2f} | "
                f"{dry[0]} of {dry[1]} polls | {sum(r['late'] for r in ok)}, "
                f"{sum(r['trips'] for r in ok)}, {len(faults)} |"
            )
        else:
            print(f"- | - | - | {len(faults)} faults |")
        for fault in faults:
            print(f"  fault: {fault}", file=sys.stderr)
    return 0


def _simulated(pose, steps: int, drive: str, folder: str) -> tuple[np.ndarray, float]:
    """(steps + 1, 3) the trajectory of ``examples/evolved`` in the simulator on ``drive``,
    and its E."""
    saved = load_controller(EVOLVED)
    with SimBackend(1, config=WorldParams(drive=drive)) as sim:
        made = run_controller(
            sim,
            saved,
            np.array(pose),
            steps,
            Path(folder) / f"sim_{drive}.csv",
            wall_height=saved.config.trials.wall_height,
        )
    return made.trace.trajectory(), made.score


def _drives(args: argparse.Namespace) -> int:
    """Per start: E on the gantry over the runs, and each drive's simulated E and distance (mean
    over the trajectory) from each gantry run."""
    pan = "A" if args.axes == "XYZA" else "Z"
    config = dataclasses.replace(CONFIG, mapping=dataclasses.replace(CONFIG.mapping, pan_axis=pan))
    start = CENTRE if pan == "A" else CENTRE[:3]
    print(f"axes {args.axes}, {args.runs} gantry runs of {args.steps} steps per start")
    drives = " | ".join(f"E on {d} | distance from {d} mean / max" for d in args.drives)
    print(f"| start | E on the gantry | {drives} |")
    print("| --- | --- |" + " --- | --- |" * len(args.drives))
    for pose in STARTS:
        with tempfile.TemporaryDirectory() as folder:
            simulated = {d: _simulated(pose, args.steps, d, folder) for d in args.drives}
            runs = []
            for _ in range(args.runs):
                settings = MachineSettings(axes=args.axes, start=start)
                with (
                    emulated_gantry(settings=settings, config=config) as (emulator, camera),
                    connect(emulator, camera, config=config) as robot,
                ):
                    made = transfer(
                        EVOLVED,
                        Path(folder) / "run",
                        robot,
                        label="gantry",
                        start=np.array(pose),
                        steps=args.steps,
                        compare=False,
                    )
                runs.append((made.score, made.trajectories["gantry"]))
        scores = [e for e, _ in runs]
        cells = [f"{min(scores):.1f} {DASH} {max(scores):.1f}"]
        for drive in args.drives:
            path, score = simulated[drive]
            distances = [trajectory_distance(trajectory, path) for _, trajectory in runs]
            means = [float(d.mean()) for d in distances]
            cells += [
                f"{score:.1f}",
                f"{min(means):.2f} {DASH} {max(means):.2f} / "
                f"{max(float(d.max()) for d in distances):.2f}",
            ]
        print(f"| {', '.join(f'{v:g}' for v in pose)} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
