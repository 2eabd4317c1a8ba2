"""Evaluation on a Ray cluster: the cluster sagabot joins (``--address``) or the one it starts on
this machine for a run alone, its token, and the errors that say what to fix when joining fails.

Only genotypes (as bit strings), trial draws, the network and fitness constants and scores cross
the wire; each actor builds its world once and keeps it (executors/local.py's
``evaluate_chunk``).
"""

from __future__ import annotations

import os
import secrets
import shutil
import socket
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from sagabot.evolution.controller.genotype import Genotype
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.executors.local import evaluate_chunk
from sagabot.evolution.task import Task, TrialDraws
from sagabot.model.params import ACCEPT_RANGE

#: Individuals per Ray task: 15 x 8 trials = 120 robots, about a second of work, far above
#: Ray's per-task overhead of about a millisecond.
RAY_CHUNK = 15
#: Seconds to wait for a cluster's head to accept a connection before calling it absent (Ray's
#: own connection attempt retries for about 40 s before it gives up).
RAY_CONNECT_TIMEOUT = 10.0
_TOKEN = "RAY_AUTH_TOKEN"


class RayExecutor:
    """Evaluation on a Ray cluster: the population in chunks of ``chunk`` individuals, each on
    an actor that built its world once. Only genotypes (as bit strings), trial draws and
    scores cross the wire.

    Args:
      address: a running cluster's head as HOST:PORT (``ray start --head`` prints it), joined
        with this machine's Ray token (``RAY_AUTH_TOKEN``, the file ``RAY_AUTH_TOKEN_PATH``
        names, or ~/.ray/auth_token). None starts a local cluster for this executor alone: its
        token is made afresh and lives only in this process's environment, which the
        cluster's processes inherit (``ray.init()`` would write one to ~/.ray/auth_token), and
        its Ray temp dir is a new one (not /tmp/ray, where a cluster of the user's may live);
        ``close`` stops its processes and removes both.
      chunk: individuals per task.
    """

    def __init__(self, address: str | None = None, *, chunk: int = RAY_CHUNK) -> None:
        try:
            import ray
        except ImportError as error:
            raise RuntimeError("--executor ray needs Ray: pip install 'sagabot[ray]'") from error
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")
        self._ray = ray
        self.chunk = chunk
        self._actors: list[object] = []
        self._temp_dir: str | None = None
        self._own_token = False  # whether RAY_AUTH_TOKEN holds our local cluster's token
        self._token_before: str | None = None  # and what it held before
        self._owns_connection = not ray.is_initialized()
        try:
            if self._owns_connection and address is None:
                self._start_local_cluster()
            elif self._owns_connection:
                self._connect(address)
            cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
            worker = ray.remote(num_cpus=1)(_RayWorker)
            self._actors = [worker.remote() for _ in range(cpus)]
        except BaseException:
            self.close()
            raise

    def _start_local_cluster(self) -> None:
        self._token_before = os.environ.get(_TOKEN)
        self._own_token = True
        os.environ[_TOKEN] = secrets.token_hex(32)
        _reload_ray_token()
        self._temp_dir = tempfile.mkdtemp(
            prefix="sagabot-ray-", dir=os.environ.get("RAY_TMPDIR") or None
        )
        self._ray.init(
            address="local",
            include_dashboard=False,
            logging_level="ERROR",
            _temp_dir=os.path.abspath(self._temp_dir),
        )

    def _connect(self, address: str) -> None:
        _check_head_answers(address)
        _reload_ray_token()  # the token in the environment now, not one cached before
        try:
            self._ray.init(address=address, logging_level="ERROR")
        except self._ray.exceptions.AuthenticationError as error:
            raise ConnectionError(_token_problem(address, error)) from error
        except ConnectionError as error:
            cause = error.__cause__
            if "No node info found" in str(cause):  # Ray found no raylet of this machine's
                raise ConnectionError(
                    f"this machine is not a node of the Ray cluster at {address}, and a Ray "
                    "driver must run on one: run sagabot on the head, or join this machine "
                    f"first with `ray start --address={address}`"
                ) from error
            said = f"{error} ({cause})" if cause else str(error)
            raise ConnectionError(f"cannot join the Ray cluster at {address}: {said}") from error

    def evaluate(
        self,
        genotypes: Sequence[Genotype],
        draws: TrialDraws,
        *,
        task: Task,
        params: NetworkParams,
        progress: Callable[[int, int], None] | None = None,
        max_accept: float = ACCEPT_RANGE[1],
    ) -> np.ndarray:
        """(P, T) scores of the genotypes under their draws (the eyes' acceptance angles at
        most ``max_accept``)."""
        del progress  # the work happens elsewhere
        starts = range(0, len(genotypes), self.chunk)
        futures = [
            self._actors[i % len(self._actors)].evaluate.remote(
                [g.to_dict() for g in genotypes[start : start + self.chunk]],
                draws.chunk(start, start + self.chunk),
                task,
                params,
                max_accept=max_accept,
            )
            for i, start in enumerate(starts)
        ]
        return np.concatenate(self._ray.get(futures))

    def close(self) -> None:
        """Kill the actors; leave the cluster this executor joined, or stop the local one it
        started (waiting for its processes to exit) and remove its temp dir and token. Safe to
        call again."""
        ray = self._ray
        actors, self._actors = self._actors, []
        try:
            if ray.is_initialized():
                for actor in actors:
                    ray.kill(actor)
        finally:
            try:
                if self._owns_connection:
                    self._owns_connection = False
                    ray.shutdown(wait_for_processes=True)
            finally:
                if self._own_token:
                    self._own_token = False
                    if self._token_before is None:
                        os.environ.pop(_TOKEN, None)
                    else:
                        os.environ[_TOKEN] = self._token_before
                    _reload_ray_token()
                if self._temp_dir is not None:
                    shutil.rmtree(self._temp_dir, ignore_errors=True)
                    self._temp_dir = None

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _reload_ray_token() -> None:
    """Make Ray read its token afresh: its loader keeps the first token it finds, and the
    environment may name another since (a local cluster's own token, a test's)."""
    from ray._raylet import AuthenticationTokenLoader

    AuthenticationTokenLoader.instance().reset_cache()


def _check_head_answers(address: str) -> None:
    """Fail at once, with what to do, where nothing listens at HOST:PORT."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or "://" in address:
        return  # not HOST:PORT: Ray's own checks apply
    try:
        socket.create_connection((host.strip("[]"), int(port)), RAY_CONNECT_TIMEOUT).close()
    except OSError as error:
        raise ConnectionError(
            f"no Ray cluster answers at {address} ({error.strerror or error}): start its head "
            f"with `ray start --head --port={port}` on {host}, or give the HOST:PORT that "
            "`ray start --head` printed"
        ) from error


def _token_problem(address: str, error: Exception) -> str:
    """What went wrong with this machine's Ray token for the cluster at ``address``, and where
    the head's token goes, for each place Ray looks (first found wins)."""
    head_token = "the head's token (`ray get-auth-token` on the head)"
    default = Path.home() / ".ray" / "auth_token"
    path = os.environ.get("RAY_AUTH_TOKEN_PATH")
    if os.environ.get(_TOKEN):
        source, fix = _TOKEN, f"set {_TOKEN} to {head_token}, or unset it"
    elif path:
        source, fix = f"RAY_AUTH_TOKEN_PATH={path}", f"put {head_token} in {path}"
    elif default.is_file():
        source, fix = str(default), f"put {head_token} in {default}"
    else:
        return (
            f"no Ray token on this machine to join the cluster at {address} (neither "
            f"{_TOKEN}, RAY_AUTH_TOKEN_PATH nor {default}): put {head_token} in {default} "
            "(mode 600), or in a file that RAY_AUTH_TOKEN_PATH names"
        )
    said = getattr(error, "message", str(error)).rstrip(".")
    return f"cannot join the Ray cluster at {address} with the token from {source} ({said}): {fix}"


class _RayWorker:
    """A Ray actor: evaluates chunks on worlds it keeps."""

    def evaluate(self, *args: object, **kwargs: object) -> np.ndarray:
        return evaluate_chunk(*args, nthread=1, **kwargs)
