"""Executors: the same scores whatever runs the evaluation, and Ray on a fresh machine.

The Ray tests start a head of their own with token authentication on, its token made here and
handed over through Ray's RAY_AUTH_TOKEN_PATH, and its own Ray temp dir; they use nothing of
~/.ray or /tmp/ray and stop only the processes they started (never `ray stop`, which stops
every Ray cluster of the user's). `sagabot evolve --executor ray` runs both ways, on that head
and on a local cluster of its own, each with an empty HOME.
"""

import contextlib
import dataclasses
import importlib
import os
import secrets
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from sagabot.cli import main
from sagabot.evolution.controller.genotype import random_genotype
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.executors.local import LocalExecutor
from sagabot.evolution.task import Task, TrialParams

ROOT = Path(__file__).resolve().parents[1]
#: A run that takes seconds: 4 individuals, 2 trials of 10 timesteps, 2 generations.
TINY = shlex.split(
    "--set saga.population=4 --set trials.trials=2 --set trials.steps=10 --generations 2 --seed 5"
)
#: An environment variable the sagabot runs below carry, and so every process they start.
MARK = "SAGABOT_TEST_RUN"


def test_scores_are_identical_for_any_worker_count():
    rng = np.random.default_rng(0)
    population = [random_genotype(rng) for _ in range(5)]
    task = Task(TrialParams(trials=2, steps=15))
    draws = task.draw(rng, 5)
    options = {"task": task, "params": NetworkParams()}
    results = []
    for workers in (1, 2, 3):
        with LocalExecutor(workers) as executor:
            results.append(executor.evaluate(population, draws, **options))
    np.testing.assert_array_equal(results[0], results[1])
    np.testing.assert_array_equal(results[0], results[2])


@pytest.mark.parametrize("workers", [-1, 1.5, True])
def test_bad_worker_counts_are_refused(workers):
    with pytest.raises(ValueError, match="workers"):
        LocalExecutor(workers)


def free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_token(path, token=None):
    """A token file as Ray wants it: readable by its owner alone."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(token or secrets.token_hex(32))
    return path


def fresh_env(home, **settings):
    """This process's environment as on a fresh machine: no Ray settings but token auth on,
    HOME an empty folder of the test's, and the given settings."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    return env | {"HOME": str(home), "RAY_AUTH_MODE": "token", "PYTHONPATH": str(ROOT)} | settings


def sagabot(*args, env):
    return subprocess.run(
        [sys.executable, "-m", "sagabot.cli", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def ray_psutil():
    """psutil, which Ray ships and puts on the path as it is imported."""
    importlib.import_module("ray")
    return importlib.import_module("psutil")


def processes_marked(mark):
    """Live processes whose environment carries MARK=mark."""
    psutil = ray_psutil()
    found = []
    for process in psutil.process_iter():
        try:
            if process.status() != psutil.STATUS_ZOMBIE and process.environ().get(MARK) == mark:
                found.append(process)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return found


def assert_none_left(mark):
    """No process of a finished run is left. Ray's exit takes a moment, so wait a while."""
    deadline = time.monotonic() + 30
    while (left := processes_marked(mark)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not left, f"left running: {[(p.pid, p.name()) for p in left]}"


@dataclasses.dataclass(frozen=True)
class Head:
    address: str
    token: Path  # a file holding the cluster's token


@pytest.fixture(scope="module")
def ray_cluster():
    """A real Ray head on this machine, with token auth on and a token of its own; started as
    our child by `ray start --head --block`, which stops the processes it started on SIGTERM."""
    psutil = ray_psutil()
    # A short root: Ray's Unix sockets live under its temp dir, and their paths may not pass
    # 107 characters.
    root = Path(tempfile.mkdtemp(prefix="sgray", dir="/tmp"))
    token = write_token(root / "token")
    (root / "home").mkdir()
    port = free_port()
    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent))
    log = root / "head.log"
    with log.open("w") as out:
        head = subprocess.Popen(
            [
                ray_cli,
                "start",
                "--head",
                "--block",
                "--node-ip-address=127.0.0.1",
                f"--port={port}",
                "--num-cpus=2",
                "--include-dashboard=false",
                "--disable-usage-stats",
                f"--temp-dir={root / 'ray'}",
            ],
            env=fresh_env(root / "home", RAY_AUTH_TOKEN_PATH=str(token)),
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    started = []
    try:
        deadline = time.monotonic() + 120
        while "Ray runtime started" not in log.read_text():
            assert head.poll() is None, f"ray start failed:\n{log.read_text()}"
            assert time.monotonic() < deadline, f"ray start never finished:\n{log.read_text()}"
            time.sleep(0.2)
        started = psutil.Process(head.pid).children(recursive=True)
        yield Head(f"127.0.0.1:{port}", token)
    finally:
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()
        for process in started:  # only if `ray start` could not stop them itself
            with contextlib.suppress(psutil.NoSuchProcess):
                process.kill()
        shutil.rmtree(root, ignore_errors=True)


def joining(monkeypatch, tmp_path, token):
    """Point this process at a token the way a user would, with a decoy in its ~/.ray: Ray
    must use RAY_AUTH_TOKEN_PATH over ~/.ray/auth_token (and read it afresh)."""
    monkeypatch.delenv("RAY_AUTH_TOKEN", raising=False)
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(token))
    monkeypatch.setenv("RAY_AUTH_MODE", "token")
    (tmp_path / "home/.ray").mkdir(parents=True)
    write_token(tmp_path / "home/.ray/auth_token", "a-token-of-another-cluster")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))


def test_ray_gives_the_same_fitnesses_as_the_local_executor(ray_cluster, monkeypatch, tmp_path):
    import ray

    from sagabot.evolution.executors.ray_cluster import RayExecutor

    joining(monkeypatch, tmp_path, ray_cluster.token)
    rng = np.random.default_rng(1)
    population = [random_genotype(rng) for _ in range(7)]
    task = Task(TrialParams(trials=2, steps=15))
    draws = task.draw(rng, 7)
    options = {"task": task, "params": NetworkParams()}
    local = LocalExecutor(1).evaluate(population, draws, **options)
    with RayExecutor(ray_cluster.address, chunk=3) as executor:
        remote = executor.evaluate(population, draws, **options)
        again = executor.evaluate(population, draws, **options)  # worlds are reused
    assert not ray.is_initialized()
    np.testing.assert_array_equal(local, remote)
    np.testing.assert_array_equal(local, again)


def test_a_local_ray_cluster_leaves_nothing_behind(monkeypatch, tmp_path):
    """RayExecutor() starts a cluster of its own with a token that never reaches a file, in a
    temp dir of its own, and close() stops it and puts the environment back."""
    import ray

    from sagabot.evolution.executors.ray_cluster import RayExecutor

    ray_tmp = Path(tempfile.mkdtemp(prefix="sgt", dir="/tmp"))
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("RAY_TMPDIR", str(ray_tmp))
    monkeypatch.setenv("RAY_AUTH_TOKEN", "the-users-own")
    monkeypatch.setenv(MARK, mark := uuid.uuid4().hex)
    rng = np.random.default_rng(2)
    population = [random_genotype(rng) for _ in range(3)]
    task = Task(TrialParams(trials=2, steps=10))
    draws = task.draw(rng, 3)
    options = {"task": task, "params": NetworkParams()}
    try:
        with RayExecutor(chunk=2) as executor:
            assert os.environ["RAY_AUTH_TOKEN"] != "the-users-own"
            assert [p.name.startswith("sagabot-ray-") for p in ray_tmp.iterdir()] == [True]
            assert processes_marked(mark), "the cluster's processes carry this environment"
            remote = executor.evaluate(population, draws, **options)
        assert not ray.is_initialized()
        assert os.environ["RAY_AUTH_TOKEN"] == "the-users-own"
        assert list(ray_tmp.iterdir()) == []
        assert not (tmp_path / ".ray").exists()
        assert_none_left(mark)
    finally:
        shutil.rmtree(ray_tmp, ignore_errors=True)
    np.testing.assert_array_equal(LocalExecutor(1).evaluate(population, draws, **options), remote)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The tiny run's files with the local executor, to hold the Ray runs against."""
    out = tmp_path_factory.mktemp("local") / "run"
    assert main(["evolve", "--executor", "local", "--workers", "1", *TINY, "--out", str(out)]) == 0
    return {name: (out / name).read_text() for name in ("generations.csv", "best.json")}


def run_files(out):
    return {name: (out / name).read_text() for name in ("generations.csv", "best.json")}


def test_evolve_on_a_running_cluster_matches_the_local_executor(ray_cluster, local_run, tmp_path):
    (tmp_path / "home").mkdir()
    env = fresh_env(tmp_path / "home", RAY_AUTH_TOKEN_PATH=str(ray_cluster.token))
    out = tmp_path / "run"
    done = sagabot(
        "evolve",
        "--executor",
        "ray",
        "--address",
        ray_cluster.address,
        *TINY,
        "--out",
        str(out),
        env=env,
    )
    assert done.returncode == 0, done.stderr
    assert "best fitness" in done.stdout
    assert run_files(out) == local_run
    assert not (tmp_path / "home/.ray").exists()


def test_evolve_on_a_local_cluster_of_its_own_leaves_nothing_running(local_run, tmp_path):
    (tmp_path / "home").mkdir()
    tmp = Path(tempfile.mkdtemp(prefix="sgt", dir="/tmp"))
    mark = uuid.uuid4().hex
    try:
        env = fresh_env(tmp_path / "home", TMPDIR=str(tmp), **{MARK: mark})
        out = tmp_path / "run"
        done = sagabot("evolve", "--executor", "ray", *TINY, "--out", str(out), env=env)
        assert done.returncode == 0, done.stderr
        assert run_files(out) == local_run
        assert_none_left(mark)
        assert list(tmp.iterdir()) == [], "the cluster's temp dir is removed"
        assert not (tmp_path / "home/.ray").exists(), "no token is written to ~/.ray"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.mark.parametrize("token", ["missing", "wrong"])
def test_evolve_names_where_the_token_goes(ray_cluster, tmp_path, token):
    (tmp_path / "home").mkdir()
    settings = {}
    if token == "wrong":
        settings["RAY_AUTH_TOKEN_PATH"] = str(write_token(tmp_path / "other-token"))
    env = fresh_env(tmp_path / "home", **settings)
    done = sagabot(
        "evolve",
        "--executor",
        "ray",
        "--address",
        ray_cluster.address,
        *TINY,
        "--out",
        str(tmp_path / "run"),
        env=env,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    error = done.stderr.strip().splitlines()[-1]
    assert error.startswith("sagabot evolve: error: ")
    assert "`ray get-auth-token` on the head" in error
    if token == "missing":
        assert "no Ray token on this machine" in error
        assert f"in {tmp_path / 'home/.ray/auth_token'} (mode 600)" in error
    else:
        assert f"with the token from RAY_AUTH_TOKEN_PATH={tmp_path / 'other-token'}" in error
    assert not (tmp_path / "run").exists(), "a run that cannot start writes nothing"


def test_evolve_says_so_at_once_when_no_cluster_answers(tmp_path):
    (tmp_path / "home").mkdir()
    address = f"127.0.0.1:{free_port()}"
    done = sagabot(
        "evolve",
        "--executor",
        "ray",
        "--address",
        address,
        *TINY,
        "--out",
        str(tmp_path / "run"),
        env=fresh_env(tmp_path / "home"),
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"sagabot evolve: error: no Ray cluster answers at {address} (Connection refused): "
        f"start its head with `ray start --head --port={address.split(':')[1]}` on 127.0.0.1, "
        "or give the HOST:PORT that `ray start --head` printed"
    ]


def test_evolve_refuses_an_existing_run_before_it_starts_a_cluster(local_run, tmp_path):
    (tmp_path / "home").mkdir()
    out = tmp_path / "run"
    assert main(["evolve", *TINY, "--workers", "1", "--out", str(out)]) == 0
    before = run_files(out)
    tmp = Path(tempfile.mkdtemp(prefix="sgt", dir="/tmp"))
    mark = uuid.uuid4().hex
    try:
        env = fresh_env(tmp_path / "home", TMPDIR=str(tmp), **{MARK: mark})
        done = sagabot("evolve", "--executor", "ray", *TINY, "--out", str(out), env=env)
        assert done.returncode == 2
        assert done.stderr.strip().splitlines() == [
            f"sagabot evolve: error: {out} already holds a run; resume it with --resume {out}, "
            "or choose another directory"
        ]
        assert_none_left(mark)
        assert list(tmp.iterdir()) == [], "no Ray cluster was started"
        assert not (tmp_path / "home/.ray").exists()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    assert run_files(out) == before
