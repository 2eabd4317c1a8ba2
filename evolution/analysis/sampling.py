"""What a photoreceptor's sampling lets it see of a low wall.

Each photoreceptor reads 4 x 4 sample directions across its acceptance angle a (the paper's;
``sagabot.model.eyes``): the rows nearest its optical axis lie at ±a/8. From the arena's centre,
an eye (at height EYE_HEIGHT on the body surface, 18 from the wall when it looks outward) sees
the wall from atan(EYE_HEIGHT / 18) below its axis to atan((h - EYE_HEIGHT) / 18) above it; where
a/8 exceeds both, no row meets the wall, and the eye reads pure white there whatever it faces.
This module sets that geometry beside what the eye reads at the centre and beside the
controller's E under the paper's sampling and under a finer one (8 x 8, the scoring only: the
controller's evolution is unchanged), so that a cliff in E at low walls can be told apart from
the optics.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sagabot.evolution.analysis.generalisation import HEIGHTS, generalisation, holds_down_to
from sagabot.evolution.analysis.variants import Variant
from sagabot.evolution.controller.genotype import Eyes
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.task import Task, TrialDraws
from sagabot.hal.sim import SimBackend
from sagabot.model.eyes import SUPERSAMPLE
from sagabot.model.params import ARENA_RADIUS, EYE_HEIGHT, ROBOT_RADIUS, WorldParams

#: The finer sampling the scoring is repeated with.
FINE_SUPERSAMPLE = 8
#: The heights of the sampling table: the lowest, where the cliff is, and the evolved one.
TABLE_HEIGHTS = (5.0, 6.0, 7.5, 15.0)
#: From the centre, an eye looking outward is this far from the wall.
CENTRE_DISTANCE = ARENA_RADIUS - ROBOT_RADIUS


def wall_extent(height: float, distance: float = CENTRE_DISTANCE) -> tuple[float, float]:
    """Degrees below and above an eye's optical axis that the wall spans, seen from
    ``distance`` (the arena's centre by default)."""
    below = math.degrees(math.atan(EYE_HEIGHT / distance))
    above = math.degrees(math.atan((height - EYE_HEIGHT) / distance))
    return below, above


def nearest_row(accept: float, supersample: int = SUPERSAMPLE) -> float:
    """Degrees from the optical axis of the sample rows nearest it (a / 2s for s x s)."""
    return math.degrees(accept) / (2 * supersample)


def row_angles(accept: float, supersample: int = SUPERSAMPLE) -> list[float]:
    """Degrees off the optical axis of the sample rows on it and above it, nearest first: the
    centres of s sub-squares across a, ((k + 1/2) / s - 1/2) a (a/8 and 3a/8 under 4 x 4; an
    odd s has a row on the axis); the rows below mirror them."""
    offsets = [(k + 0.5) / supersample - 0.5 for k in range(supersample)]
    return [math.degrees(accept) * f for f in offsets if f >= 0]


def meets_down_to(degrees: float, distance: float = CENTRE_DISTANCE) -> float:
    """The lowest wall height whose top lies at least ``degrees`` above an eye's axis seen from
    ``distance`` (the arena's centre by default): a sample row that far above the axis meets
    the wall from there at every height down to this one, and leaves it below."""
    return EYE_HEIGHT + distance * math.tan(math.radians(degrees))


def centre_readings(
    eyes: Eyes, heights: tuple[float, ...], supersample: int = SUPERSAMPLE
) -> list[float]:
    """The left photoreceptor's value at the arena's centre at each wall height (the arena is
    round, so the heading does not matter, up to its wall's 36 panels)."""
    n = len(heights)
    with SimBackend(n, config=WorldParams(supersample=supersample)) as robots:
        robots.set_eyes(np.full(n, eyes.mount), np.full(n, eyes.accept))
        robots.reset(np.zeros((n, 3)), wall_heights=np.asarray(heights), seeds=np.arange(n))
        return [float(v) for v in robots.read().photo[:, 0]]


def sampling(
    variant: Variant,
    draws: TrialDraws,
    task: Task,
    params: NetworkParams | None = None,
    curve: list[dict[str, float]] | None = None,
    *,
    nthread: int = 0,
) -> dict[str, object]:
    """A controller's eyes and their geometry, what they read at the centre and its E over
    every wall height (``HEIGHTS``) under the paper's 4 x 4 sampling (``curve``, where it has
    been scored already) and under 8 x 8, on the same (1, T) ``draws`` (``nthread`` as for
    ``run_variants``)."""
    fine = dataclasses.replace(task.world, supersample=FINE_SUPERSAMPLE)
    if curve is None:
        curve = generalisation(variant, draws, task, params, nthread=nthread)
    fine_curve = generalisation(variant, draws, task, params, world=fine, nthread=nthread)
    eyes = variant.eyes
    return {
        "mount_deg": math.degrees(eyes.mount),
        "accept_deg": math.degrees(eyes.accept),
        "nearest_row_deg": nearest_row(eyes.accept),
        "fine_nearest_row_deg": nearest_row(eyes.accept, FINE_SUPERSAMPLE),
        "heights": list(TABLE_HEIGHTS),
        "wall_extent_deg": [list(wall_extent(h)) for h in TABLE_HEIGHTS],
        "centre": centre_readings(eyes, TABLE_HEIGHTS),
        "fine_centre": centre_readings(eyes, TABLE_HEIGHTS, FINE_SUPERSAMPLE),
        "curve": curve,
        "fine_curve": fine_curve,
        "holds_down_to": holds_down_to(curve),
        "fine_holds_down_to": holds_down_to(fine_curve),
    }


def table_means(result: dict[str, object], key: str = "curve") -> list[float]:
    """The mean E at each of TABLE_HEIGHTS from ``result[key]`` (a curve over HEIGHTS)."""
    by_height = {p["wall_height"]: p["mean"] for p in result[key]}
    return [by_height[h] for h in TABLE_HEIGHTS]


__all__ = [
    "FINE_SUPERSAMPLE",
    "HEIGHTS",
    "TABLE_HEIGHTS",
    "centre_readings",
    "meets_down_to",
    "nearest_row",
    "row_angles",
    "sampling",
    "table_means",
    "wall_extent",
]
