"""Argument checks for the HAL: each message names the argument, the expected and the received."""

from __future__ import annotations

import numpy as np

# Slack for poses computed in floating point that sit exactly on the limit.
_ROUNDING = 1e-9


def checked_array(
    name: str,
    value: object,
    shape: tuple[int, ...],
    *,
    low: float | None = None,
    high: float | None = None,
) -> np.ndarray:
    """A float64 copy of ``value`` of ``shape``, finite and within [low, high], or ValueError.

    A copy, so that a caller who changes its array later cannot change what was checked."""
    try:
        if np.iscomplexobj(value) or np.asarray(value).dtype.kind not in "biuf":
            raise TypeError("not real numbers")
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"{name} must be real numbers of shape {shape}, got {value!r:.80}"
        ) from error
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name} must be finite, got {array[index]} at index {index}")
    for bound, outside, word in (
        (low, None if low is None else array < low, ">="),
        (high, None if high is None else array > high, "<="),
    ):
        if outside is not None and outside.any():
            index = tuple(int(i) for i in np.argwhere(outside)[0])
            span = f"[{-np.inf if low is None else low:g}, {np.inf if high is None else high:g}]"
            raise ValueError(
                f"{name} must be {word} {bound:g} (range {span}), got {array[index]:g} at index "
                f"{index}"
            )
    return array


def checked_poses(name: str, value: object, n: int, max_distance: float) -> np.ndarray:
    """(n, 3) poses (x, y, heading) whose centres lie within ``max_distance`` of the arena
    centre, arena units, or ValueError naming the first robot outside."""
    poses = checked_array(name, value, (n, 3))
    distance = np.hypot(poses[:, 0], poses[:, 1])
    outside = distance > max_distance + _ROUNDING
    if outside.any():
        i = int(np.argmax(outside))
        raise ValueError(
            f"{name}[{i}] = ({poses[i, 0]:g}, {poses[i, 1]:g}) is {distance[i]:g} from the arena "
            f"centre; a robot's centre must be within {max_distance:g} of it"
        )
    return poses
