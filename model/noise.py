"""Counter-based noise: one independent stream per robot, addressed by (key, step, channel).

A robot's noise depends only on its own key and how many control timesteps it has taken, never
on which batch it runs in, how big that batch is, or how many threads step it: robot k of a batch
of 64 draws exactly what the same robot draws alone. Keys come from an explicit seed
(``robot_keys``); the values are SplitMix64 hashes of the key, counter and channel.
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_STEP = np.uint64(0xD1B54A32D192ED03)


def _splitmix(x: np.ndarray) -> np.ndarray:
    x = x + _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * _MIX1
    x = (x ^ (x >> np.uint64(27))) * _MIX2
    return x ^ (x >> np.uint64(31))


def robot_keys(seed: int, n: int) -> np.ndarray:
    """n independent robot keys (uint64) derived from one integer seed."""
    return np.random.SeedSequence(seed).generate_state(n, dtype=np.uint64)


def uniform(keys: np.ndarray, counter: int | np.ndarray, nchannel: int) -> np.ndarray:
    """(N, nchannel) values uniform in [-1, 1) for the N keys at one counter value, or at each
    key's own ((N,) counters); (S, N, nchannel) at S counter values ((S, 1) counters)."""
    with np.errstate(over="ignore"):
        base = _splitmix(keys.astype(np.uint64) ^ (np.asarray(counter, np.uint64) * _STEP))
        channels = np.arange(1, nchannel + 1, dtype=np.uint64) * _GOLDEN
        bits = _splitmix(base[..., None] ^ channels)
    return (bits >> np.uint64(11)).astype(np.float64) * (2.0 / 2.0**53) - 1.0
