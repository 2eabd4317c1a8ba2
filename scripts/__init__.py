"""sagabot: evolving visually guided robot controllers (Cliff, Harvey & Husbands 1993) in MuJoCo,
and running them on a gantry.

Headless rendering: MuJoCo picks its OpenGL backend when ``mujoco`` is first imported, so the
default (``MUJOCO_GL=egl``) is set here, before any part of sagabot imports it. Set
``MUJOCO_GL`` yourself (egl or osmesa) before importing sagabot or mujoco to choose another.
"""

from __future__ import annotations

import os
import sys

#: Whether MUJOCO_GL was chosen before mujoco was imported (so rendering uses the chosen backend).
GL_CHOSEN_BEFORE_IMPORT = "MUJOCO_GL" in os.environ or "mujoco" not in sys.modules
os.environ.setdefault("MUJOCO_GL", "egl")
