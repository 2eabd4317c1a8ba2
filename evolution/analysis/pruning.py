"""Pruning by lesion, the paper's "qualitative reduction, then check by re-evaluation": remove
links and hidden units one candidate at a time, re-evaluate on the original's trials, and keep
what can go without the fitness (worst and mean) falling more than a stated tolerance below the
original's.

Each round scores every single removal in one batch; the removals that stay within the tolerance
are then tried together, least harmful first, as cumulative sets (one batch again), and the
largest set that still holds is kept. Rounds repeat until no removal holds. Finally the hidden
units that no link touches are dropped and the others renumbered, if that network still holds
(a unit's noise follows its number), and the network kept is scored.
"""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np

from sagabot.evolution.analysis.variants import Score, Variant, run_variants, tile
from sagabot.evolution.controller.network import FIRST_HIDDEN, Network, NetworkParams
from sagabot.evolution.task import Task, TrialDraws

#: A removal is kept while the worst and the mean E each stay within this fraction of the
#: original's.
TOLERANCE = 0.05


@dataclasses.dataclass(frozen=True)
class Pruned:
    """What pruning kept: the network, its score, what went, and the rounds it took."""

    network: Network
    score: Score
    removed_links: list[list[int]]
    """The links removed, as (source, target, kind) in the original's unit numbers."""
    removed_units: list[int]
    """The hidden units dropped, in the original's numbers."""
    renumber: dict[int, int]
    """Each kept unit's original number -> its number in the pruned network."""
    rounds: int
    tolerance: float


def _candidates(network: Network) -> list[tuple[str, tuple[int, ...]]]:
    """Each single removal: a link, or every link of a hidden unit (by link index)."""
    links = [(f"link {s}->{d}", (i,)) for i, (s, d, _) in enumerate(network.links.tolist())]
    units = []
    for u in range(FIRST_HIDDEN, network.n_units):
        touching = np.flatnonzero((network.links[:, 0] == u) | (network.links[:, 1] == u))
        if len(touching) > 1:  # one link is its own candidate already
            units.append((f"unit {u}", tuple(touching.tolist())))
    return links + units


def _holds(score: Score, original: Score, tolerance: float) -> bool:
    return all(
        getattr(score, what) >= getattr(original, what) - tolerance * abs(getattr(original, what))
        for what in ("worst", "mean")
    )


def prune(
    original: Variant,
    draws: TrialDraws,
    task: Task,
    params: NetworkParams | None = None,
    *,
    tolerance: float = TOLERANCE,
    baseline: Score | None = None,
) -> Pruned:
    """Prune ``original`` on the (1, T) ``draws`` (``baseline``: its score there, if known)."""
    if baseline is None:
        baseline = run_variants([original], draws, task, params)[0]
    network, rounds = original.network, 0

    def variant(net: Network) -> Variant:
        return dataclasses.replace(original, network=net)

    while len(network.links):
        rounds += 1
        candidates = _candidates(network)
        singles = [variant(network.without_links(links)) for _, links in candidates]
        scores = run_variants(singles, tile(draws, len(singles)), task, params)
        holding = [
            (score.mean, score.worst, links)
            for (_, links), score in zip(candidates, scores, strict=True)
            if _holds(score, baseline, tolerance)
        ]
        if not holding:
            break
        holding.sort(key=lambda item: (-item[0], -item[1]))
        sets, removed = [], set()
        for _, _, links in holding:
            removed |= set(links)
            sets.append(sorted(removed))
        together = [variant(network.without_links(links)) for links in sets]
        together_scores = run_variants(together, tile(draws, len(together)), task, params)
        pairs = zip(sets, together_scores, strict=True)
        kept = [links for links, s in pairs if _holds(s, baseline, tolerance)]
        if not kept:  # the best single removal held on its own
            kept = [sets[0]]
        network = network.without_links(max(kept, key=len))
    # Dropping the idle hidden units renumbers the others, and a unit's noise follows its
    # number: the compacted network is kept only if it still holds on the original's trials.
    compact, renumber = network.compact()
    scores = run_variants([variant(network), variant(compact)], tile(draws, 2), task, params)
    if not _holds(scores[1], baseline, tolerance):
        compact, renumber = network, {u: u for u in range(network.n_units)}
        scores[1] = scores[0]
    left = Counter(map(tuple, network.links.tolist()))
    removed_links = []
    for link in original.network.links.tolist():
        if left[tuple(link)]:
            left[tuple(link)] -= 1
        else:
            removed_links.append(link)
    removed_units = [u for u in range(FIRST_HIDDEN, original.network.n_units) if u not in renumber]
    return Pruned(compact, scores[1], removed_links, removed_units, renumber, rounds, tolerance)
