"""The paper's evaluation function E = sum_t exp(-s (|r(t)| / 18)^2), s = 16, and its parameters.

Every score in sagabot (trials, evaluation, replay, transfer) comes from :func:`pose_scores` with
the run's :class:`FitnessParams` (the ``[fitness]`` table of its configuration).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sagabot.model.params import MAX_CENTRE_DISTANCE

#: *paper*: the scale factor s.
SCALE = 16.0


@dataclasses.dataclass(frozen=True)
class FitnessParams:
    """The constants of E. Bad values raise ValueError (the configuration names the table)."""

    s: float = SCALE
    """*paper*: the scale factor of E."""
    normalised: bool = True
    """Divide |r| by 18 first (see PAPER_NOTES.md); false: raw arena units, which score almost
    nothing beyond half a unit from the centre."""

    def __post_init__(self) -> None:
        s = self.s
        number = isinstance(s, int | float) and not isinstance(s, bool)
        if not (number and math.isfinite(s) and s > 0):
            raise ValueError(f"s must be a positive number, got {s!r}")
        if not isinstance(self.normalised, bool):
            raise ValueError(f"normalised must be true or false, got {self.normalised!r}")


#: The paper's E: s = 16 over distances normalised by 18.
PAPER_FITNESS = FitnessParams()


def pose_scores(poses: np.ndarray, fitness: FitnessParams) -> np.ndarray:
    """exp(-s r^2) of each pose, r its distance from the arena centre (divided by 18 when
    ``fitness.normalised``); E of a trial is the sum over its timesteps.

    Args:
      poses: (..., 3) x, y, heading (or (..., 2) x, y) in arena units; the heading is ignored.
      fitness: the run's constants of E.

    Returns:
      (...) the score of each pose, in (0, 1].
    """
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim == 0 or p.shape[-1] not in (2, 3):
        raise ValueError(f"poses must have shape (..., 3) or (..., 2), got {p.shape}")
    r = np.hypot(p[..., 0], p[..., 1])
    if fitness.normalised:
        r = r / MAX_CENTRE_DISTANCE
    return np.exp(-fitness.s * r * r)
