"""A busy machine to run the suite beside: ``python -m tests.busyload COMMAND...`` starts a mixed
load, runs COMMAND, stops the load on every path and exits with COMMAND's status.

The load is the kind a laptop has while someone works: processes with as many threads as there
are cores that decode 720p video and render with software OpenGL, one that busy-waits on several
threads as a firmware simulator does, and plain CPU-bound ones; two processes per core in all
(``--per-core``). Each load process dies with the runner, even if the runner is SIGKILLed. At the
end the runner prints the load averages it saw, so a green run can be told from a quiet one.

``make test-busy`` runs the whole suite this way.
"""

from __future__ import annotations

import argparse
import ctypes
import hashlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

#: The kinds of load, started in this order round and round.
KINDS = ("video", "render", "spin", "cpu")
#: Load processes per core.
PER_CORE = 2
#: The video decoded over and over: 720p, a few seconds, written once per run.
VIDEO_SIZE = (1280, 720)
VIDEO_FRAMES = 90
#: The software-rendered frames: big enough that llvmpipe uses all its threads.
RENDER_SIZE = (640, 480)
#: Seconds a load process may take to come up before the runner gives up on it.
START_TIMEOUT = 60.0


def _die_with_parent() -> None:
    """In a load process: get SIGTERM when the runner dies, however it dies."""
    if sys.platform.startswith("linux"):
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def _ready() -> None:
    print("ready", flush=True)


def _video(path: Path, threads: int) -> None:
    import cv2

    cv2.setNumThreads(threads)
    _ready()
    while True:
        capture = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        while True:
            ok, image = capture.read()
            if not ok:
                break
            cv2.cvtColor(image, cv2.COLOR_BGR2RGB)  # as a viewer would
        capture.release()


def _write_video(path: Path) -> None:
    import cv2
    import numpy as np

    width, height = VIDEO_SIZE
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (width, height))
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
    for k in range(VIDEO_FRAMES):
        writer.write(np.roll(base, 7 * k, axis=1))  # moving detail: real decoding work
    writer.release()


def _render() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    model = mujoco.MjModel.from_xml_string(
        """<mujoco><worldbody><light pos="0 0 3" castshadow="true"/>
        <geom type="plane" size="5 5 .1"/>
        <body pos="0 0 1"><freejoint/><geom type="sphere" size=".3"/></body>
        <body pos=".5 0 2"><freejoint/><geom type="box" size=".2 .3 .1"/></body>
        </worldbody></mujoco>"""
    )
    data = mujoco.MjData(model)
    width, height = RENDER_SIZE
    model.vis.global_.offwidth, model.vis.global_.offheight = width, height
    with mujoco.Renderer(model, height, width) as renderer:
        _ready()
        while True:
            mujoco.mj_step(model, data)
            if data.time > 2.0:
                mujoco.mj_resetData(model, data)
            renderer.update_scene(data)
            renderer.render()


def _spin(threads: int) -> None:
    """Threads that never sleep, in native code without the GIL, as a firmware simulator's
    busy-waiting tick loop does."""
    block = bytes(1 << 20)

    def loop() -> None:
        while True:
            hashlib.sha256(block).digest()  # releases the GIL for the whole block

    for _ in range(threads - 1):
        threading.Thread(target=loop, daemon=True).start()
    _ready()
    loop()


def _cpu() -> None:
    _ready()
    x = 0
    while True:
        x = (x * 1103515245 + 12345) % 2**31


def _worker(kind: str, video: Path, threads: int) -> None:
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    if kind == "video":
        _video(video, threads)
    elif kind == "render":
        _render()
    elif kind == "spin":
        _spin(threads)
    else:
        _cpu()


def start_load(
    folder: Path, per_core: int = PER_CORE, *, cores: int | None = None
) -> list[subprocess.Popen]:
    """Start ``per_core`` load processes per core and wait until every one is working; the
    video they decode is written into ``folder``."""
    cores = cores or os.cpu_count() or 1
    video = folder / "load.mp4"
    _write_video(video)
    env = {**os.environ, "LP_NUM_THREADS": str(cores), "MUJOCO_GL": "egl"}
    root = Path(__file__).resolve().parent.parent
    processes = []
    try:
        for k in range(per_core * cores):
            kind = KINDS[k % len(KINDS)]
            worker = ["--worker", kind, "--video", str(video), "--threads", str(cores)]
            command = [sys.executable, "-m", "tests.busyload", *worker]
            processes.append(
                subprocess.Popen(command, cwd=root, env=env, stdout=subprocess.PIPE, text=True)
            )
        deadline = time.monotonic() + START_TIMEOUT
        for process, k in zip(processes, range(len(processes)), strict=True):
            line = process.stdout.readline()
            if line.strip() != "ready" or time.monotonic() > deadline:
                raise RuntimeError(
                    f"load process {KINDS[k % len(KINDS)]} did not start (it said {line!r})"
                )
    except BaseException:
        stop_load(processes)
        raise
    return processes


def stop_load(processes: list[subprocess.Popen]) -> None:
    for process in processes:
        if process.poll() is None:
            process.terminate()
    for process in processes:
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.busyload", description=__doc__)
    parser.add_argument("--per-core", type=int, default=PER_CORE, help="load processes per core")
    parser.add_argument("--worker", choices=KINDS, help=argparse.SUPPRESS)
    parser.add_argument("--video", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument("command", nargs=argparse.REMAINDER, help="what to run beside the load")
    args = parser.parse_args(argv)
    if args.worker:
        _worker(args.worker, args.video, args.threads)
        return 0
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("give the command to run beside the load")
    with tempfile.TemporaryDirectory(prefix="sagabot-busy-") as folder:
        return _beside_load(command, Path(folder), args.per_core)


def _beside_load(command: list[str], folder: Path, per_core: int) -> int:
    processes = start_load(folder, per_core)
    kinds = ", ".join(KINDS[k % len(KINDS)] for k in range(len(processes)))
    print(f"busyload: {len(processes)} load processes ({kinds}) beside: {' '.join(command)}")
    peak = 0.0
    done = threading.Event()

    def sample() -> None:
        nonlocal peak
        while not done.wait(5.0):
            peak = max(peak, os.getloadavg()[0])

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        status = subprocess.call(command)
    finally:
        done.set()
        stop_load(processes)
    one, five, fifteen = os.getloadavg()
    print(
        f"busyload: load average at the end {one:.1f} {five:.1f} {fifteen:.1f}, "
        f"peak 1-minute {peak:.1f}, on {os.cpu_count()} cores; exit status {status}"
    )
    return status


if __name__ == "__main__":
    sys.exit(main())
