"""The reproduction's results: the paper's claims counted over the populations, with spreads
and intervals (``counts``), results.md beside the paper's figures (``text``), and the
figures beside it (``plots``).
"""

from sagabot.evolution.results.counts import (
    ABLATIONS_DIR,
    FITNESS_LEVEL,
    ablation_tests,
    c2_search,
    first_reaching,
    held_down_to,
    share_interval,
    summarise,
)
from sagabot.evolution.results.plots import (
    CURVES_FIGURE,
    GEOMETRY_FIGURE,
    plot_curves,
    plot_geometry,
)
from sagabot.evolution.results.text import markdown

__all__ = [
    "ABLATIONS_DIR",
    "CURVES_FIGURE",
    "FITNESS_LEVEL",
    "GEOMETRY_FIGURE",
    "ablation_tests",
    "c2_search",
    "first_reaching",
    "held_down_to",
    "markdown",
    "plot_curves",
    "plot_geometry",
    "share_interval",
    "summarise",
]
