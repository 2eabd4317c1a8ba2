"""``sagabot``: the command line. It parses arguments and calls the library; nothing more."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sagabot.evolution.executors.local import Executor
    from sagabot.evolution.trial import Step

#: A transfer prints the robot's position every this many control timesteps.
PROGRESS_EVERY = 10

# OpenCV and its FFmpeg print a line per failed read or connection attempt of a camera stream;
# the frame grabber reports what matters in its own errors.
os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")


def _given(args: argparse.Namespace, *names: str) -> dict[str, object]:
    """The named options the user gave: the library's defaults stand for the rest."""
    return {name: getattr(args, name) for name in names if getattr(args, name) is not None}


def _trial(args: argparse.Namespace) -> int:
    from sagabot.evolution.demo import demo_trial

    made = demo_trial(
        args.out, **_given(args, "seed", "steps", "wall_height", "video_format", "fps")
    )
    x, y, heading = made.start
    print(f"start pose: x={x:.2f} y={y:.2f} heading={heading:.2f} rad")
    print(f"E = {made.score:.2f}")
    print(f"video:      {made.video}")
    print(f"trajectory: {made.plot}")
    print(f"trace:      {made.trace}")
    return 0


def _evolve(args: argparse.Namespace) -> int:
    from sagabot.evolution.config import load_config, parse_overrides
    from sagabot.evolution.experiment import Experiment, refuse_existing_run

    # Everything that can refuse the run is checked before an executor (perhaps a cluster)
    # starts; the executor is then closed however the run ends.
    if args.executor == "ray":
        if args.workers is not None:
            raise ValueError("--workers is for the local executor; Ray uses every CPU it has")
    elif args.address:
        raise ValueError("--address needs --executor ray")
    if args.resume:
        given = [args.config, args.set, args.out, args.generations, args.populations, args.seed]
        if any(v not in (None, []) for v in given):
            raise ValueError(
                "--resume takes the run directory alone (and --workers or --executor): its "
                "configuration is fixed"
            )
        experiment = Experiment(args.resume)  # reads and checks the run; changes nothing
    else:
        overrides = parse_overrides(args.set)
        for key, value in (
            ("run.generations", args.generations),
            ("run.populations", args.populations),
            ("run.seed", args.seed),
        ):
            if value is not None:
                overrides[key] = value
        out = args.out or "runs/evolve"
        config = load_config(args.config, overrides)
        refuse_existing_run(out)
    with _executor(args) as executor:
        if args.resume:
            experiment.executor = executor
            print(f"resuming {args.resume} at generation {experiment.generation}")
        else:
            experiment = Experiment(out, config, executor=executor)
            print(f"run directory: {out}")
        try:
            experiment.run()
        except KeyboardInterrupt:
            print(
                f"interrupted; the checkpoint holds generation {experiment.generation}: resume "
                f"with sagabot evolve --resume {experiment.directory}",
                file=sys.stderr,
            )
            return 130
    best = experiment.best
    if best is not None:
        where = experiment.directory / "best.json"
        found = f"population {best['population']}, generation {best['generation']}"
        print(f"best fitness {best['fitness']:.2f} ({found}): {where}")
    return 0


def _executor(args: argparse.Namespace) -> Executor:
    """The executor --executor names; a Ray one joins or starts its cluster here."""
    if args.executor == "ray":
        from sagabot.evolution.executors.ray_cluster import RayExecutor

        return RayExecutor(args.address)
    from sagabot.evolution.executors.local import LocalExecutor

    return LocalExecutor(0 if args.workers is None else args.workers)


def _replay(args: argparse.Namespace) -> int:
    from sagabot.evolution.replay import replay

    out = args.out or (f"{args.source}/replay" if Path(args.source).is_dir() else "out/replay")
    made = replay(args.source, out, **_given(args, "trials", "seed", "wall_height"))
    for k, score in enumerate(made.scores):
        print(f"trial {k}: E = {score:.2f}")
    print(f"fitness (worst trial) {made.scores.min():.2f}")
    print(f"video:      {made.video}")
    print(f"trajectory: {made.trajectory}")
    print(f"activity:   {made.activity}")
    return 0


def _analyse(args: argparse.Namespace) -> int:
    from sagabot.evolution.analysis.analyse import analyse

    if not Path(args.source).exists():
        raise ValueError(f"{args.source} does not exist: give a run directory or a controller JSON")
    source = Path(args.source)
    beside = source / "analysis" if source.is_dir() else source.with_name(f"{source.stem}_analysis")
    out = args.out or beside
    made = analyse(
        args.source, out, **_given(args, "trials", "wall_height", "seed"), report=_progress
    )
    r = made.results
    for name in ("original", "pruned"):
        s = r[name]
        size = f"{s['links']} links, {s['hidden_units']} hidden units"
        print(f"{name + ':':9s} worst {s['worst']:.2f}, mean {s['mean']:.2f} ({size})")
    print(f"lesions over {r['trials']} trials: fitness, and the mean change of E [95% interval]")
    for name, lesion in r["lesions"].items():
        fitness = f"worst {lesion['worst']:6.2f}  mean {lesion['mean']:6.2f}"
        print(f"  {name:9s} {fitness}  change {lesion['change']:+6.2f} {_interval(lesion)}")
    heights = r["generalisation"]
    low = min(heights, key=lambda h: h["worst"])
    span = f"{heights[0]['wall_height']:g}-{heights[-1]['wall_height']:g}"
    print(f"wall heights {span}: lowest worst {low['worst']:.2f} at {low['wall_height']:g}")
    seen = r["sampling"]
    lowest = r["holds_down_to"]
    print(
        f"eyes: mount {seen['mount_deg']:.0f}°, accept {seen['accept_deg']:.0f}° (rows "
        f"{seen['nearest_row_deg']:.1f}° off the axis); holds down to "
        f"{'no height' if lowest is None else f'{lowest:g}'}; left eye at the centre, wall "
        + ", ".join(
            f"{h:g}: {v * 16:.0f}/16" for h, v in zip(seen["heights"], seen["centre"], strict=True)
        )
    )
    state = r["rphi"]
    near = ", ".join(
        f"r {a['r']:.1f} φ {a['phi']:.2f} ({a['share']:.0%})" for a in state["attractors"][:3]
    )
    agree = state["agreement"]["mean_cosine"]
    agreement = "no step moved" if agree is None else f"agreement {agree:.2f}"
    print(f"rφ: {state['regions']} regions, attractors at {near}; {agreement}")
    print(f"analysis:   {made.out / 'analysis.json'} ({r['seconds']:.0f} s)")
    return 0


def _interval(lesion: dict[str, object]) -> str:
    low, high = lesion["change_ci95"]
    return "[no interval: too few trials]" if low is None else f"[{low:+.2f}, {high:+.2f}]"


def _generalise(args: argparse.Namespace) -> int:
    from sagabot.evolution.analysis.analyse import generalise

    for source in args.sources:
        if not Path(source).exists():
            raise ValueError(f"{source} does not exist: give run directories or controller JSONs")
    curves = generalise(args.sources, args.out, **_given(args, "trials", "seed"))
    for label, held in curves.items():
        row = "  ".join(f"{p['wall_height']:g}:{p['worst']:.0f}" for p in held["heights"])
        lowest = held["holds_down_to"]
        print(f"{label}: worst by wall height  {row}")
        print(f"{label}: holds down to {'no height' if lowest is None else f'{lowest:g}'}")
    print(f"figure:     {Path(args.out) / 'generalisation.png'}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from sagabot.evolution.ablations import select
    from sagabot.evolution.config import load_config, parse_overrides
    from sagabot.evolution.reproduce import reproduce

    if args.executor != "ray" and args.address:
        raise ValueError("--address needs --executor ray")
    config = load_config(args.config, parse_overrides(args.set))
    options = _given(
        args,
        "populations",
        "generations",
        "trials",
        "ablation_generations",
        "ablation_populations",
        "workers",
    )
    if args.ablations is not None:
        options["ablations"] = select(args.ablations)
    with _executor(args) as executor:
        results = reproduce(args.out, config=config, executor=executor, report=_progress, **options)
    summary = results["summary"]
    for name in ("fixed", "varying"):
        s = summary[name]
        near = f"{s['near_optimal']} of {s['populations']} near-optimal"
        held = f"{s['holds_from_5']} hold from 5 to 40, {s['holds_from_7_5']} from 7.5"
        rest = f"best trial {s['best_trial']['max']:.1f}, {held}"
        print(f"{name}: {near}, {rest}")
    print(f"results:    {Path(args.out) / 'results.md'}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from sagabot.evolution.report import write_report

    if not Path(args.directory).is_dir():
        raise ValueError(
            f"{args.directory} is not a directory: give a run, analysis or reproduction"
        )
    print(f"report:     {write_report(args.directory)}")
    return 0


def _progress(line: str) -> None:
    print(line, flush=True)


def _model(args: argparse.Namespace) -> int:
    from sagabot.files.atomic import write_text
    from sagabot.model.mjcf import build_mjcf
    from sagabot.model.params import WorldParams

    path = write_text(args.out, build_mjcf(WorldParams(**_given(args, "scale", "drive"))))
    print(f"model written to {path}; view it with: python -m mujoco.viewer --mjcf {path}")
    return 0


def _bench_world(args: argparse.Namespace) -> int:
    from sagabot.evolution.bench import bench_world

    print(
        "robot control timesteps per second: medians, physics-only and full-sensing rounds of "
        "every drive (each with its own physics) interleaved"
    )
    results = bench_world(**_given(args, "sizes", "rounds", "round_steps"), report=print)
    by = {(r.drive, r.n): r for r in results}
    for n in sorted({r.n for r in results}):
        if ("wheels", n) in by and ("planar", n) in by:
            wheels, planar = by["wheels", n], by["planar", n]
            print(
                f"N={n}: planar / wheels throughput: physics {planar.physics / wheels.physics:.2f}"
                f", full sensing {planar.sensing / wheels.sensing:.2f}"
            )
    return 0


def _bench_score(args: argparse.Namespace) -> int:
    import numpy as np

    from sagabot.evolution.bench import best_attainable_scores
    from sagabot.evolution.task import NEAR_WALL_RADII

    scores = best_attainable_scores(**_given(args, "n", "seed"))
    low, high = NEAR_WALL_RADII
    p5, p50, p95 = np.percentile(scores, [5, 50, 95])
    where = f"starts at {low:g}-{high:g} from the centre"
    print(f"best attainable E: pose oracle, {scores.size} trials, {where}")
    spread = f"5th-95th percentile {p5:.1f}-{p95:.1f}"
    print(f"median {p50:.1f}   {spread}   min {scores.min():.1f}   max {scores.max():.1f}")
    return 0


def _bench_eyes(args: argparse.Namespace) -> int:
    from sagabot.evolution.bench import bench_eyes

    result = bench_eyes(**_given(args, "n", "seed"))
    print(
        f"camera-rendered vs ray-traced photoreceptors: {result.readings} readings "
        "(random robots, wall heights and eye settings)"
    )
    print(
        f"within one level {result.within_one_level:.1%}   exact {result.exact:.1%}   "
        f"largest difference {result.largest_difference}/16"
    )
    print(
        f"time for one reading of all robots: rays {result.rays_seconds * 1e3:.1f} ms, "
        f"camera {result.camera_seconds * 1e3:.0f} ms"
    )
    return 0


def _bench_crossover(args: argparse.Namespace) -> int:
    from sagabot.evolution.bench import bench_crossover

    result = bench_crossover()
    print(f"SAGA crossover of two random {result['length']}-bit parents, median of many:")
    for bits, ms in result["crossover_ms"].items():
        print(f"  tokens of {bits:2d} bits: {ms:6.2f} ms")
    bits, ms = result["reference_token_bits"], result["reference_ms"]
    print(f"  plain dynamic programme, {bits}-bit tokens: {ms:.1f} ms")
    return 0


def _bench_evaluation(args: argparse.Namespace) -> int:
    from sagabot.evolution.bench import bench_evaluation

    results = bench_evaluation(**_given(args, "rounds"))
    robots = next(iter(results.values())).robots
    print(f"one generation, {robots} robots x 100 timesteps (medians, every drive interleaved):")
    for drive, result in results.items():
        print(f"{drive} (its own physics):")
        print(
            f"  physics only   {result.physics_seconds:6.2f} s  (the evaluation's own motor "
            "commands replayed: the same physics)"
        )
        print(f"  evaluation     {result.evaluation_seconds:6.2f} s  (sensing, networks, scores)")
        print(
            f"  pipelined      {result.pipelined_seconds:6.2f} s  (the same in "
            f"{result.pipelined_groups} groups, one stepping while the next senses and acts)"
        )
        print(f"  random motors  {result.random_seconds:6.2f} s  (physics only, random commands)")
        print(f"  evaluation throughput / physics-only throughput = {result.ratio:.2f}")
        print(f"  pipelined throughput / physics-only throughput = {result.pipelined_ratio:.2f}")
        print(
            f"  evaluation throughput / random-motor physics throughput = {result.random_ratio:.2f}"
        )
    if {"wheels", "planar"} <= set(results):
        wheels, planar = results["wheels"], results["planar"]
        print(
            f"planar / wheels: physics {planar.physics_seconds / wheels.physics_seconds:.2f}, "
            f"evaluation {planar.evaluation_seconds / wheels.evaluation_seconds:.2f}"
        )
    return 0


def _bench_fidelity(args: argparse.Namespace) -> int:
    import json

    from sagabot.evolution.fidelity import REFERENCE, bench_fidelity, format_table
    from sagabot.files.atomic import write_text

    options = _given(args, "starts", "rounds")
    if args.evolved is not None:
        options["evolved_path"] = args.evolved
    settings = ", ".join(f"{k} = {v}" for k, v in REFERENCE.items())
    print(f"physics settings against a fine reference ({settings}); 3 controllers")
    reference, results = bench_fidelity(**options, report=_progress)
    for line in format_table(reference, results):
        print(line)
    if args.out:
        data = {"reference": {**reference, "settings": REFERENCE}}
        data["settings"] = [r.to_dict() for r in results]
        print(f"results:    {write_text(args.out, json.dumps(data, indent=1) + chr(10))}")
    return 0


def _bench_gym(args: argparse.Namespace) -> int:
    try:
        from sagabot.gym.bench import bench_vector_env
    except ModuleNotFoundError as error:
        raise RuntimeError(
            f"{error}: the Gymnasium environments need the gym extra (pip install 'sagabot[gym]')"
        ) from error

    result = bench_vector_env(**_given(args, "n", "rounds", "sync"))
    print(
        f"{result.n} robots, episodes of {result.steps} steps (reset included), medians of rounds "
        "taking turns; ratios to the bare SimBackend by wall-clock and by CPU time:"
    )
    what = {
        "bare": ("bare SimBackend", "read, drive, step, pose, score"),
        "vector": ("vector environment", "one batch"),
        "sync": ("SyncVectorEnv", f"{result.n} single environments"),
    }
    for key, rate in result.rates.items():
        name, how = what[key]
        print(
            f"  {name:<18s} {rate:6.0f} steps/s   ratio {result.ratio(key):.2f}   "
            f"CPU {result.ratio(key, cpu=True):.2f}   ({how})"
        )
    return 0


def _start_pose(text: str | None, seed: int) -> object:
    import numpy as np

    if text is None:
        from sagabot.evolution.task import near_wall_poses

        return near_wall_poses(np.random.default_rng(seed), 1)[0]
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ValueError(f"--start must be x,y,heading (three numbers), got {text!r}")
    return np.array(values)


def _transfer(args: argparse.Namespace) -> int:
    import numpy as np

    from sagabot.evolution.task import check_start
    from sagabot.evolution.transfer import transfer

    # Checked before a gantry is connected (transfer() checks it again, by the same rule).
    start = check_start(_start_pose(args.start, args.seed), "--start")
    if not Path(args.source).exists():
        raise ValueError(f"{args.source} does not exist: give a run directory or a genotype JSON")
    out = args.out or (f"{args.source}/transfer" if Path(args.source).is_dir() else "out/transfer")
    wall_height = None
    if args.backend == "gantry":
        from sagabot.hal.gantry.backend import GantryBackend
        from sagabot.hal.gantry.config import GantryConfig

        missing = [f"--{k}" for k in ("port", "camera", "calibration") if not getattr(args, k)]
        if missing:
            raise ValueError(f"--backend gantry needs {', '.join(missing)}")
        config = GantryConfig.load(args.gantry_config) if args.gantry_config else GantryConfig()
        if args.on_alarm:
            import dataclasses

            serial = dataclasses.replace(config.serial, on_alarm_at_start=args.on_alarm)
            config = dataclasses.replace(config, serial=serial)
        camera = int(args.camera) if args.camera.isdigit() else args.camera
        timeout = {} if args.camera_timeout is None else {"camera_timeout": args.camera_timeout}
        backend = GantryBackend(
            args.port, camera=camera, calibration=args.calibration, config=config, **timeout
        )
        wall_height = config.wall_height
    else:
        from sagabot.hal.sim import SimBackend

        backend = SimBackend(1)
    x, y, heading = start
    pose = f"x={x:.2f} y={y:.2f} heading={heading:.2f} rad"
    print(f"{args.backend}: start pose {pose}, {args.steps} steps")

    def progress(step: Step) -> None:
        done = step.t + 1
        if done % PROGRESS_EVERY == 0 or done == args.steps:
            px, py, _ = step.pose[0]
            print(f"  step {done:4d}: x={px:6.2f} y={py:6.2f}", flush=True)

    with backend:
        made = transfer(
            args.source,
            out,
            backend,
            label=args.backend,
            start=start,
            steps=args.steps,
            seed=args.seed,
            wall_height=wall_height,
            compare=args.backend != "sim" and not args.no_compare,
            on_step=progress,
        )
    print(f"E = {made.score:.2f} over {made.steps} steps on {args.backend}")
    if args.backend == "gantry":
        _print_gantry_figures(made.details)
    if made.sim_score is not None:
        print(f"E = {made.sim_score:.2f} in the simulator from the same start")
        d = made.distance
        print(
            f"distance to the simulated trajectory: mean {d.mean():.2f}, median "
            f"{np.median(d):.2f}, max {d.max():.2f}, final {d[-1]:.2f} arena units"
        )
    print(f"trace:      {made.trace}")
    if made.sim_trace is not None:
        print(f"sim trace:  {made.sim_trace}")
    print(f"trajectory: {made.plot}")
    print(f"summary:    {made.summary}")
    return 0


def _print_gantry_figures(stats: dict) -> None:
    """What the gantry counted during a transfer: late timesteps, watchdog stops and their
    times, skipped reports, the pose lag."""
    late, trips = stats["overruns"], stats["watchdog_trips"]
    print(f"control timesteps that ran late: {late}; watchdog stops during the run: {trips}")
    stops = stats["stops"]
    if stops["count"]:
        times = ", ".join(
            f"{what} median {stops[key]['median']:.3f} s (max {stops[key]['max']:.3f})"
            for key, what in (("cancel_after", "cancel"), ("rest_after", "at rest"))
            if key in stops
        )
        print(
            f"stops: {stops['count']}, counted from the last line sent: {times or 'no times'}; "
            f"lines that ran after a cancel: {stops['lines_after_cancel']}"
        )
    print(
        f"status reports skipped (unreadable): {stats['skipped_reports']}; other lines "
        f"skipped: {stats['skipped_lines']}; answers lost to them: {stats['lost_answers']}; "
        f"woken by a cycle start: {stats['deaf_recoveries']}"
    )
    lag = stats.get("pose_lag")
    if lag:
        print(
            f"pose lag (measured behind commanded): mean {lag['mean']:.2f}, max "
            f"{lag['max']:.2f} arena units; head stopped before a timestep's end in "
            f"{stats['dry_polls']} of {stats['lead_polls']} polls"
        )
    if late or trips:
        print(
            "warning: the gantry did not keep the control rate (late timesteps or watchdog "
            "stops): the link, the camera or the machine is too slow, and this run is not a "
            "fair comparison with the simulator",
            file=sys.stderr,
        )


def _interrupt(*_: object) -> None:
    raise KeyboardInterrupt


def _emulate_gantry(args: argparse.Namespace) -> int:
    import json
    import signal
    import time

    from sagabot.files.atomic import write_text
    from sagabot.hal.emulator.camera import EmulatedCamera
    from sagabot.hal.emulator.options import open_device, parse_faults
    from sagabot.hal.gantry.calibration import Calibration
    from sagabot.hal.gantry.config import GantryConfig

    config = GantryConfig.load(args.config) if args.config else GantryConfig()
    faults = parse_faults(args.fault)
    axes = "XYZ" if args.firmware is not None and args.axes is None else args.axes or "XYZA"
    device = open_device(
        config,
        axes=axes,
        faults=faults,
        start_alarmed=args.start_alarmed,
        firmware=args.firmware,
        config_name=args.config,
    )
    calibration = Calibration.emulated(tile=args.tile)
    out = Path(args.out)
    calibration_path = calibration.save(out / "camera.toml")
    with (
        device as emu,
        EmulatedCamera(
            emu,
            config,
            calibration=calibration,
            fps=args.fps,
            port=args.camera_port,
            **faults.camera,
        ) as camera,
    ):
        setup = {"port": emu.port, "camera": camera.url, "calibration": str(calibration_path)}
        write_text(out / "emulator.json", json.dumps(setup, indent=2) + "\n")
        size = f"{calibration.width} x {calibration.height}"
        if args.firmware is not None:
            print(f"GRBL 1.1h itself (grbl-sim, {emu.executable}) on {emu.port} (axes XYZ)")
        else:
            firmware = "GRBL 1.1h" if axes == "XYZ" else "grblHAL-like 4-axis GRBL"
            print(f"{firmware} emulator on {emu.port} (axes {axes}, any baud)")
        print(f"camera:      {camera.url} ({size}, {args.fps:g} fps)")
        print(f"calibration: {calibration_path}")
        if faults.given:
            print(f"faults:      {faults.given}")
        print("run a controller on it with:")
        config_flag = f" --gantry-config {args.config}" if args.config else ""
        print(
            f"  sagabot transfer examples/evolved --backend gantry --port {emu.port} "
            f"--camera {camera.url} --calibration {calibration_path}{config_flag}"
        )
        print("Ctrl-C (or SIGTERM) stops the emulator.", flush=True)
        signal.signal(signal.SIGTERM, _interrupt)
        while True:
            time.sleep(1.0)


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def _non_negative(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text}")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    from sagabot.evolution.ablations import ABLATIONS
    from sagabot.model.params import DRIVES

    parser = argparse.ArgumentParser(
        prog="sagabot",
        description="Evolve visually guided robot controllers (Cliff, Harvey & Husbands 1993).",
    )
    commands = parser.add_subparsers(dest="command", required=True)

    trial = commands.add_parser(
        "trial", help="run one trial of the hand-written controller and render it"
    )
    trial.add_argument("--out", default="out/trial", help="output folder (default: out/trial)")
    trial.add_argument("--seed", type=_non_negative, help="start pose and noise seed (default 1)")
    trial.add_argument("--steps", type=_positive_int, help="control timesteps (default 100)")
    trial.add_argument("--wall-height", type=_positive_float, help="the wall's height (default 15)")
    trial.add_argument(
        "--format", dest="video_format", choices=("webm", "mp4"), help="video (default webm)"
    )
    trial.add_argument("--fps", type=_positive_float, help="video frame rate (default 10)")
    trial.set_defaults(run=_trial)

    evolve = commands.add_parser("evolve", help="evolve controllers with SAGA into a run directory")
    evolve.add_argument("--config", help="TOML configuration (default: the paper's values)")
    evolve.add_argument("--out", help="run directory to create (default: runs/evolve)")
    evolve.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    evolve.add_argument("--generations", type=_positive_int, help="overrides run.generations")
    evolve.add_argument("--populations", type=_positive_int, help="overrides run.populations")
    evolve.add_argument("--seed", type=_non_negative, help="overrides run.seed")
    evolve.add_argument(
        "--workers",
        type=_non_negative,
        help="evaluation processes (default 0: one per CPU; 1: in this process, on the "
        "simulator's threads)",
    )
    evolve.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="where evaluation runs (default: local processes)",
    )
    evolve.add_argument("--address", help="a Ray cluster's address (with --executor ray)")
    evolve.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="TABLE.KEY=VALUE",
        help="override any configuration key, e.g. --set saga.population=30",
    )
    evolve.set_defaults(run=_evolve)

    replay = commands.add_parser("replay", help="re-run an evolved controller on fresh trials")
    replay.add_argument("source", help="a run directory (its best.json) or a genotype JSON")
    replay.add_argument("--out", help="output folder (default: SOURCE/replay or out/replay)")
    replay.add_argument("--trials", type=_positive_int, help="fresh trials (default 4)")
    replay.add_argument("--seed", type=_non_negative, help="trial seed (default 0)")
    replay.add_argument("--wall-height", help='a height, or "varying" (default: the run\'s)')
    replay.set_defaults(run=_replay)

    transfer = commands.add_parser(
        "transfer", help="run an evolved controller on the gantry (or sim) and compare with sim"
    )
    transfer.add_argument("source", help="a run directory (its best.json) or a genotype JSON")
    transfer.add_argument(
        "--backend",
        choices=("gantry", "sim"),
        default="gantry",
        help="where the controller runs: the gantry (default) or the simulator",
    )
    transfer.add_argument("--port", help="the gantry's serial port (a path or a pyserial URL)")
    transfer.add_argument("--camera", help="camera: a device index, a video file or a URL")
    transfer.add_argument(
        "--calibration", help="the camera's calibration TOML (hal/gantry/calibration.py)"
    )
    transfer.add_argument(
        "--gantry-config", help="gantry TOML (default: configs/gantry.toml values)"
    )
    transfer.add_argument(
        "--start", help="start pose x,y,heading (default: a near-wall pose drawn from --seed)"
    )
    transfer.add_argument(
        "--steps", type=_positive_int, default=100, help="control timesteps (default 100)"
    )
    transfer.add_argument("--seed", type=_non_negative, default=0, help="network noise (default 0)")
    transfer.add_argument("--out", help="output folder (default: SOURCE/transfer or out/transfer)")
    transfer.add_argument("--no-compare", action="store_true", help="skip the simulator comparison")
    transfer.add_argument(
        "--camera-timeout",
        type=_positive_float,
        default=None,
        metavar="SECONDS",
        help="how long a step waits for a new camera frame before the run stops (default 1; "
        "more on a slow camera or a busy computer)",
    )
    transfer.add_argument(
        "--on-alarm",
        choices=("refuse", "unlock", "home"),
        help="if the gantry is in Alarm at connect (overrides serial.on_alarm_at_start; "
        "a lost position always needs home)",
    )
    transfer.set_defaults(run=_transfer)

    from sagabot.hal.emulator.mjpeg import DEFAULT_FPS
    from sagabot.hal.emulator.options import FAULT_KEYS
    from sagabot.hal.emulator.settings import AXIS_MODES
    from sagabot.hal.gantry.calibration import RIG_TILE

    emulate = commands.add_parser(
        "emulate-gantry", help="a GRBL gantry on a pseudo-terminal and its MJPEG camera"
    )
    emulate.add_argument("--config", help="gantry TOML (mapping, travel, arena wall height)")
    emulate.add_argument("--out", default="out/emulated", help="where camera.toml is written")
    emulate.add_argument(
        "--camera-port", type=_non_negative, default=8081, help="the camera's port (default 8081)"
    )
    emulate.add_argument(
        "--fps", type=_positive_float, default=DEFAULT_FPS, help=f"default {DEFAULT_FPS:g}"
    )
    emulate.add_argument(
        "--tile", type=_positive_int, default=RIG_TILE, help=f"view size (default {RIG_TILE})"
    )
    emulate.add_argument(
        "--start-alarmed", action="store_true", help="power up locked, as with homing enabled"
    )
    emulate.add_argument(
        "--axes",
        choices=AXIS_MODES,
        help="XYZA (default): a grblHAL with the pan on A; XYZ: a classic 3-axis GRBL 1.1h "
        'with the pan on Z (needs a config with pan_axis = "Z": configs/gantry_xyz.toml)',
    )
    emulate.add_argument(
        "--firmware",
        nargs="?",
        const="",
        metavar="PEERS",
        help="GRBL 1.1h itself instead of the emulator: grbl-sim built from PEERS (default "
        "$SAGABOT_PEERS or ../shared/peers), needs socat and a C compiler and a config with "
        'pan_axis = "Z"',
    )
    emulate.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"inject a fault; KEY one of {', '.join(FAULT_KEYS)}",
    )
    emulate.set_defaults(run=_emulate_gantry)

    analysis = commands.add_parser(
        "analyse", help="look inside an evolved controller: lesions, pruning, heights, diagrams"
    )
    analysis.add_argument("source", help="a run directory (its best.json) or a controller JSON")
    analysis.add_argument(
        "--out", help="output folder (default: DIR/analysis, or NAME_analysis beside NAME.json)"
    )
    analysis.add_argument("--trials", type=_positive_int, help="trials per variant (default 32)")
    analysis.add_argument(
        "--wall-height", type=_positive_float, help="the wall's height of the trials (default 15)"
    )
    analysis.add_argument("--seed", type=_non_negative, help="trial seed (default 0)")
    analysis.set_defaults(run=_analyse)

    heights = commands.add_parser(
        "generalise", help="several controllers' fitness over wall heights 5 to 40, one figure"
    )
    heights.add_argument("sources", nargs="+", help="run directories or controller JSONs")
    heights.add_argument(
        "--out", default="out/generalise", help="output folder (default out/generalise)"
    )
    heights.add_argument("--trials", type=_positive_int, help="trials per height (default 32)")
    heights.add_argument("--seed", type=_non_negative, help="trial seed (default 0)")
    heights.set_defaults(run=_generalise)

    repro = commands.add_parser(
        "reproduce", help="the paper's two experiments, their best controllers scored: results.md"
    )
    repro.add_argument("--out", required=True, help="where the runs and the results go")
    repro.add_argument("--populations", type=_positive_int, help="per experiment (default 8)")
    repro.add_argument(
        "--generations", type=_positive_int, help="a run's generations (default: run.generations)"
    )
    repro.add_argument("--config", help="TOML configuration (default: the paper's values)")
    repro.add_argument(
        "--set", action="append", default=[], metavar="TABLE.KEY=VALUE", help="as for evolve"
    )
    repro.add_argument("--trials", type=_positive_int, help="fresh trials per best (default 32)")
    repro.add_argument(
        "--ablations",
        nargs="*",
        metavar="NAME",
        help="also the ablations NAME (all when none is named): "
        + ", ".join(ABLATIONS)
        + "; each an experiment with some settings changed, the same seeds",
    )
    repro.add_argument(
        "--ablation-generations",
        type=_positive_int,
        help="generations of the gain, crossover and generation-0 ablations "
        "(default: --generations)",
    )
    repro.add_argument(
        "--ablation-populations",
        type=_positive_int,
        help="populations an ablation (default: --populations)",
    )
    repro.add_argument(
        "--workers",
        type=_non_negative,
        help="evaluation processes as for evolve, and the processes that score the bests "
        "(default 0: one per CPU)",
    )
    repro.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="where evaluation runs (default: local processes)",
    )
    repro.add_argument("--address", help="a Ray cluster's address (with --executor ray)")
    repro.set_defaults(run=_reproduce)

    page = commands.add_parser(
        "report", help="report.html: a run's, an analysis's or a reproduction's page, one file"
    )
    page.add_argument("directory", help="a run, analysis or reproduction directory")
    page.set_defaults(run=_report)

    model = commands.add_parser("model", help="export the robot and arena as a standalone MJCF")
    model.add_argument("--out", required=True, help="the .xml file to write")
    model.add_argument("--scale", type=_positive_float, help="metres per unit (default 0.01)")
    model.add_argument(
        "--drive", choices=DRIVES, help="wheels on the floor, or planar joints (default wheels)"
    )
    model.set_defaults(run=_model)

    bench = commands.add_parser("bench", help="benchmarks")
    which = bench.add_subparsers(dest="bench", required=True)
    world = which.add_parser("world", help="robot control timesteps per second")
    world.add_argument(
        "--n", dest="sizes", type=_positive_int, nargs="+", help="batch sizes (default 1 64 480)"
    )
    world.add_argument("--rounds", type=_positive_int, help="timed rounds per mode (default 7)")
    world.add_argument("--round-steps", type=_positive_int, help="steps a round (default 20)")
    world.set_defaults(run=_bench_world)
    score = which.add_parser("score", help="the best score a trial allows (a pose oracle)")
    score.add_argument("--n", type=_positive_int, help="trials (default 480)")
    score.add_argument("--seed", type=_non_negative, help="the trials' seed (default 0)")
    score.set_defaults(run=_bench_score)
    crossover = which.add_parser("crossover", help="SAGA crossover time against the plain LCS")
    crossover.set_defaults(run=_bench_crossover)
    evaluation = which.add_parser("evaluation", help="a generation's evaluation against physics")
    evaluation.add_argument("--rounds", type=_positive_int, help="timed rounds (default 5)")
    evaluation.set_defaults(run=_bench_evaluation)
    fidelity = which.add_parser("fidelity", help="physics settings against a fine reference")
    fidelity.add_argument("--starts", type=_positive_int, help="trials a controller (default 64)")
    fidelity.add_argument("--rounds", type=_positive_int, help="timed rounds (default 5)")
    fidelity.add_argument("--evolved", help="the evolved controller (default examples/evolved)")
    fidelity.add_argument("--out", help="also write the results as JSON here")
    fidelity.set_defaults(run=_bench_fidelity)
    eyes = which.add_parser("eyes", help="camera-rendered against ray-traced photoreceptors")
    eyes.add_argument("--n", type=_positive_int, help="random robots (default 200)")
    eyes.add_argument("--seed", type=_non_negative, help="the readings' seed (default 1993)")
    eyes.set_defaults(run=_bench_eyes)
    gym = which.add_parser(
        "gym", help="the Gymnasium vector environment against the bare SimBackend (gym extra)"
    )
    gym.add_argument("--n", type=_positive_int, help="robots (default 480)")
    gym.add_argument("--rounds", type=_positive_int, help="timed episodes each (default 5)")
    gym.add_argument(
        "--sync",
        action="store_true",
        default=None,
        help="also Gymnasium's SyncVectorEnv of single environments (slow)",
    )
    gym.set_defaults(run=_bench_gym)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    import logging

    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, OSError, RuntimeError) as error:
        print(f"sagabot {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sagabot {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
