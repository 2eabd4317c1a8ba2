"""Shared set-up. Headless rendering needs MUJOCO_GL set before mujoco is imported: the sagabot
package sets it, and so does this file, for test modules that import mujoco first. Ctrl-C is
Python's KeyboardInterrupt in the test process and, through it, in the processes the tests
start, even where the suite was started with SIGINT ignored (a shell runs background jobs so,
and CI runners often start that way): the tests of Ctrl-C handling send it on purpose. The HAL
conformance suite (hal/conformance.py) gets pytest's assert rewriting."""

import os
import signal

import pytest

# The conformance suite lives in the package (a third-party backend runs it too); its asserts
# should explain themselves as a test module's do.
pytest.register_assert_rewrite("sagabot.hal.conformance")
os.environ.setdefault("MUJOCO_GL", "egl")
signal.signal(signal.SIGINT, signal.default_int_handler)
