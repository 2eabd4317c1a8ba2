"""Figures of a run: fitness and genotype length per generation, per population."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from sagabot.evolution.saga.generation import GenerationStats
from sagabot.files.atomic import atomic_path

FIGURE_SIZE = (7.0, 4.0)
DPI = 110


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", dpi=DPI)
    return path


def plot_fitness(path: str | Path, histories: Sequence[Sequence[GenerationStats]]) -> Path:
    """Best (solid) and mean (dashed) fitness per generation, one colour per population."""
    figure = Figure(figsize=FIGURE_SIZE)
    ax = figure.add_subplot()
    for k, history in enumerate(histories):
        generations = [h.generation for h in history]
        (line,) = ax.plot(generations, [h.best for h in history], label=f"population {k} best")
        ax.plot(generations, [h.mean for h in history], "--", color=line.get_color(), alpha=0.7)
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("fitness (worst of the trials' E)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", title="dashed: mean", title_fontsize="small")
    figure.tight_layout()
    return _save(figure, Path(path))


def plot_lengths(path: str | Path, histories: Sequence[Sequence[GenerationStats]]) -> Path:
    """Mean network-chromosome length per generation with its min-max band, per population."""
    figure = Figure(figsize=FIGURE_SIZE)
    ax = figure.add_subplot()
    for k, history in enumerate(histories):
        generations = [h.generation for h in history]
        (line,) = ax.plot(generations, [h.length_mean for h in history], label=f"population {k}")
        ax.fill_between(
            generations,
            [h.length_min for h in history],
            [h.length_max for h in history],
            color=line.get_color(),
            alpha=0.15,
        )
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("network chromosome length (bits)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    figure.tight_layout()
    return _save(figure, Path(path))
