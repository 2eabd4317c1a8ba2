"""What an ArenaCentre robot senses and does, as Gymnasium spaces.

Observation: ``Box(0, 1, (8,), float32)``, in the order of ``OBSERVATION_NAMES``: the six
tactile bits (0 or 1: front bumper, back bumper, front-right, back-right, back-left, front-left
whisker, the paper's order) and the two photoreceptors (left, right: the fraction of each eye's 16
samples that see white, one of the 17 levels k/16). float32 holds every value exactly.

Action: ``Box(-1, 1, (2,), float32)``: the left and right wheel commands; full forward is 1.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from sagabot.hal.api import SIDES, TACTILE_ORDER, Sensors

#: The observation's entries, in order.
OBSERVATION_NAMES = (*TACTILE_ORDER, *(f"photo_{side}" for side in SIDES))
#: The action's entries, in order.
ACTION_NAMES = tuple(f"motor_{side}" for side in SIDES)


def observation_space() -> spaces.Box:
    """One robot's observation space."""
    return spaces.Box(0.0, 1.0, (len(OBSERVATION_NAMES),), np.float32)


def action_space() -> spaces.Box:
    """One robot's action space."""
    return spaces.Box(-1.0, 1.0, (len(ACTION_NAMES),), np.float32)


def observe(sensors: Sensors) -> np.ndarray:
    """(N, 8) float32 observations of N robots' sensors."""
    return np.concatenate([sensors.tactile, sensors.photo], axis=1, dtype=np.float32)


def sensed(observations: np.ndarray) -> Sensors:
    """The sensors behind (N, 8) observations: what a sagabot controller takes (exactly what
    was read, as float32 holds every level)."""
    obs = np.asarray(observations)
    n = len(TACTILE_ORDER)
    return Sensors(tactile=obs[:, :n].astype(np.uint8), photo=obs[:, n:].astype(np.float64))
