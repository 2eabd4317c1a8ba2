"""Executors: the same scores whatever runs the evaluation."""

import numpy as np
import pytest

from evolution.evaluate import TrialConditions, draw_trials
from evolution.executor import LocalExecutor
from evolution.genotype import random_genotype
from evolution.network import NetworkParams


def test_scores_are_identical_for_any_worker_count():
    rng = np.random.default_rng(0)
    population = [random_genotype(rng) for _ in range(5)]
    draws = draw_trials(rng, 5, TrialConditions(trials=2, steps=15))
    options = {"steps": 15, "params": NetworkParams(), "score_kwargs": {}}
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


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """A real Ray head node on loopback, started and stopped by the test."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent))
    port = free_port()
    address = f"127.0.0.1:{port}"
    start = [ray_cli, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
             "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"]  # fmt: skip
    subprocess.run(start, check=True, capture_output=True, timeout=120)
    try:
        yield address
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)


def test_ray_gives_the_same_fitnesses_as_the_local_executor(ray_cluster):
    from evolution.executor import RayExecutor

    rng = np.random.default_rng(1)
    population = [random_genotype(rng) for _ in range(7)]
    draws = draw_trials(rng, 7, TrialConditions(trials=2, steps=15))
    options = {"steps": 15, "params": NetworkParams(), "score_kwargs": {}}
    local = LocalExecutor(1).evaluate(population, draws, **options)
    executor = RayExecutor(ray_cluster, chunk=3)
    try:
        remote = executor.evaluate(population, draws, **options)
        again = executor.evaluate(population, draws, **options)  # worlds are reused
    finally:
        executor.close()
    np.testing.assert_array_equal(local, remote)
    np.testing.assert_array_equal(local, again)
