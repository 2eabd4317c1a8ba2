"""A controller's fitness over wall heights (the paper's C1 against C2): the same trials at each
height of 5 to 40 in steps of 2.5, every height and trial one batch."""

from __future__ import annotations

import numpy as np

from sagabot.evolution.analysis.variants import Score, Variant, run_variants, tile
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.task import Task, TrialDraws
from sagabot.model.params import WALL_HEIGHT_RANGE

#: *paper*: wall heights 5 to 40; ours in steps of 2.5.
HEIGHT_STEP = 2.5
HEIGHTS = tuple(np.arange(WALL_HEIGHT_RANGE[0], WALL_HEIGHT_RANGE[1] + 1e-9, HEIGHT_STEP).tolist())


def generalisation(
    variant: Variant,
    draws: TrialDraws,
    task: Task,
    params: NetworkParams | None = None,
    heights: tuple[float, ...] = HEIGHTS,
) -> list[dict[str, float]]:
    """``{wall_height, worst, mean}`` at each height: the (1, T) ``draws``' starts and noise at
    every height."""
    at_heights = tile(draws, len(heights))
    walls = np.repeat(np.asarray(heights, dtype=np.float64)[:, None], draws.shape[1], axis=1)
    at_heights = TrialDraws(at_heights.poses, walls, at_heights.seeds)
    scores: list[Score] = run_variants([variant] * len(heights), at_heights, task, params)
    return [{"wall_height": float(h), **s.to_dict()} for h, s in zip(heights, scores, strict=True)]
