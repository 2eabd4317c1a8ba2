"""Shared fixtures. Headless rendering needs MUJOCO_GL set before mujoco is imported."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
