"""Processes a test starts are never left behind: whatever ends the test (a failed assert, a
timeout), a child still running is killed and reaped. One left running would load every test
after it, and the machine after the suite."""

from __future__ import annotations

import contextlib
import subprocess
from collections.abc import Iterator


@contextlib.contextmanager
def child(process: subprocess.Popen) -> Iterator[subprocess.Popen]:
    """``process``, killed on the way out if it is still running."""
    try:
        yield process
    finally:
        if process.poll() is None:
            process.kill()
        process.communicate()
