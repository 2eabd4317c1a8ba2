"""The paper's evaluation function E = sum_t exp(-s (|r(t)| / 18)^2), s = 16."""

from __future__ import annotations

import numpy as np

from model.config import MAX_CENTRE_DISTANCE

#: *paper*: the scale factor s.
SCALE = 16.0


def step_scores(distance: np.ndarray, *, s: float = SCALE, normalised: bool = True) -> np.ndarray:
    """exp(-s r^2) per timestep for distances r from the centre (arena units), any shape.

    With ``normalised`` (the default) r is divided by the paper's max |r| = 18 first; raw units
    score almost nothing beyond half a unit from the centre (see PAPER_NOTES.md).
    """
    r = np.asarray(distance, dtype=np.float64)
    if normalised:
        r = r / MAX_CENTRE_DISTANCE
    return np.exp(-s * r * r)


def trial_score(distances: np.ndarray, **kwargs: object) -> np.ndarray:
    """E of trials: ``distances`` (T, ...) over T timesteps -> (...) summed over time."""
    return step_scores(distances, **kwargs).sum(axis=0)
