"""Numbers as the model gives them to MuJoCo, and the constants of a scaled model.

Every number is given to 9 significant digits: the model was first written as MJCF text with
``f"{v:.9g}"``, and the same rounding keeps the compiled model, and so every trial, bit for bit
what it was.

Physical constants are given for the reference scale (1 unit = 1 cm). At another scale the model
is built as its geometric similar: with lengths x k and time unchanged, gravity and forces scale
by k and torques, inertias and torsional springs by k^2, so a robot moves the same in arena units
at any scale (``similar``).
"""

from __future__ import annotations

from sagabot.model.params import WorldParams

REFERENCE_SCALE = 0.01


def rounded(value: float) -> float:
    """``value`` to 9 significant digits."""
    return float(f"{value:.9g}")


def vector(*values: float) -> list[float]:
    """Each value to 9 significant digits."""
    return [rounded(v) for v in values]


def similar(value: float, config: WorldParams, power: int) -> float:
    """A reference-scale constant of dimension length^power at the config's scale, rounded."""
    return rounded(value * (config.scale / REFERENCE_SCALE) ** power)
