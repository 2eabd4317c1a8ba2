"""A controller's fitness over wall heights (the paper's C1 against C2): the same trials at each
height from 5 to 40, every height and trial one batch; and the lowest height it holds down to."""

from __future__ import annotations

import numpy as np

from sagabot.evolution.analysis.variants import Score, Variant, run_variants, tile
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.task import Task, TrialDraws
from sagabot.model.params import WALL_HEIGHT, WALL_HEIGHT_RANGE, WorldParams

#: *paper*: wall heights 5 to 40. Ours every 0.5 from 5 to 8, where the curves of evolved
#: controllers turn (the wall leaves the photoreceptors' rays there), then every 2.5 from 10.
FINE_STEP, HEIGHT_STEP, FINE_UP_TO = 0.5, 2.5, 8.0
HEIGHTS = tuple(
    [float(h) for h in np.arange(WALL_HEIGHT_RANGE[0], FINE_UP_TO + 1e-9, FINE_STEP)]
    + [float(h) for h in np.arange(10.0, WALL_HEIGHT_RANGE[1] + 1e-9, HEIGHT_STEP)]
)
#: A controller holds at a height where its mean E is at least this share of its mean at 15.
HOLD_SHARE = 0.8
#: The height counts also hold from (``holds_from_7_5``): the curves of evolved controllers
#: turn below it.
HOLD_FROM = 7.5


def generalisation(
    variant: Variant,
    draws: TrialDraws,
    task: Task,
    params: NetworkParams | None = None,
    heights: tuple[float, ...] = HEIGHTS,
    world: WorldParams | None = None,
    *,
    nthread: int = 0,
) -> list[dict[str, float]]:
    """``{wall_height, worst, mean}`` at each height: the (1, T) ``draws``' starts and noise at
    every height (in a world of ``world``'s parameters: the defaults when None; ``nthread`` as
    for ``run_variants``)."""
    at_heights = tile(draws, len(heights))
    walls = np.repeat(np.asarray(heights, dtype=np.float64)[:, None], draws.shape[1], axis=1)
    at_heights = TrialDraws(at_heights.poses, walls, at_heights.seeds)
    scores: list[Score] = run_variants(
        [variant] * len(heights), at_heights, task, params, world, nthread=nthread
    )
    return [{"wall_height": float(h), **s.to_dict()} for h, s in zip(heights, scores, strict=True)]


def holds_down_to(
    points: list[dict[str, float]], share: float = HOLD_SHARE, reference: float = WALL_HEIGHT
) -> float | None:
    """The lowest height h of ``points`` (``{wall_height, mean}``) such that at every height
    from h up the mean E is at least ``share`` of the mean at ``reference``; None where even
    the highest height falls short."""
    at_reference = next(p["mean"] for p in points if p["wall_height"] == reference)
    lowest = None
    for p in sorted(points, key=lambda p: p["wall_height"], reverse=True):
        if p["mean"] < share * at_reference:
            break
        lowest = p["wall_height"]
    return lowest
