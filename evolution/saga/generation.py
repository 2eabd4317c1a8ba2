"""One SAGA generation: from a scored population to the next one.

Generational, with replacement: parents are drawn in pairs by linear rank (the best about twice
as likely as the median, ``saga/selection.py``); the best individual is carried over unchanged
(elitism) and re-evaluated next generation with everyone else, since fitness is noisy. Each pair
makes two children: SAGA crossover on the network chromosome (lengths change when the cuts
differ), one-point crossover on the eye chromosome, then mutation of both (about one bit flip per
network chromosome whatever its length; a rate per bit on the eyes). A child whose network
chromosome would leave the length bounds is replaced by a mutated copy of its own parent (the
one whose prefix it got).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from sagabot.evolution.controller.genotype import EYE_BITS, Genotype, decode_network
from sagabot.evolution.saga.crossover import TOKEN_BITS, one_point_crossover, saga_crossover
from sagabot.evolution.saga.mutation import FLIPS_PER_GENOTYPE, mutate_bits, per_genotype_rate
from sagabot.evolution.saga.selection import PRESSURE, select_parents
from sagabot.files.config import is_int

POPULATION = 60
ELITE = 1
#: Share of children made by crossover; the rest are mutated copies of one parent. Below 1 so
#: that a good genotype spreads before crossover with unrelated ones takes it apart: at 1.0 the
#: best stays alone until a noisy re-evaluation loses it (``sagabot reproduce --ablations``: 5 of 8
#: populations reach fitness 50 by generation 60 at 1.0, 7 of 8 at 0.5).
CROSSOVER_RATE = 0.5
#: Expected eye-chromosome bit flips per genotype per generation.
EYE_FLIPS = 0.5
MIN_BITS = 200
MAX_BITS = 8000


@dataclasses.dataclass(frozen=True)
class SagaParams:
    """The GA's parameters (those the paper leaves open, docs/concepts/model.md, with their
    defaults)."""

    population: int = POPULATION
    """Individuals per population (*paper*: 60)."""
    elite: int = ELITE
    """The best individuals copied unchanged into the next generation, and re-evaluated
    there on fresh trials, as fitness is noisy."""
    pressure: float = PRESSURE
    """Linear rank selection's pressure: how many times as likely as the median the best is
    to breed (1: no selection)."""
    crossover_rate: float = CROSSOVER_RATE
    """Share of children made by SAGA crossover; the rest are mutated copies of one parent."""
    token_bits: int = TOKEN_BITS
    """Bits per token of the LCS that places SAGA's cut in the second parent (8: a codon)."""
    flips_per_genotype: float = FLIPS_PER_GENOTYPE
    """Expected bit flips per network chromosome per generation, whatever its length."""
    eye_flips: float = EYE_FLIPS
    """Expected bit flips per eye chromosome (16 bits) per generation."""
    min_bits: int = MIN_BITS
    """Shortest network chromosome kept: a shorter child is replaced by a mutated copy of
    its parent."""
    max_bits: int = MAX_BITS
    """Longest network chromosome kept: a longer child is replaced by a mutated copy of its
    parent."""

    def __post_init__(self) -> None:
        for name, low in (("population", 2), ("token_bits", 1), ("min_bits", 1)):
            value = getattr(self, name)
            if not is_int(value) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if not self.flips_per_genotype >= 0:
            raise ValueError(f"flips_per_genotype must be >= 0, got {self.flips_per_genotype}")
        if not 0 <= self.eye_flips <= EYE_BITS:
            raise ValueError(f"eye_flips must be in [0, {EYE_BITS}], got {self.eye_flips}")
        if not 0 <= self.elite < self.population:
            raise ValueError(
                f"elite must be in [0, population) = [0, {self.population}), got {self.elite}"
            )
        if not 1 <= self.pressure <= 2:
            raise ValueError(f"pressure must be in [1, 2], got {self.pressure}")
        if not 0 <= self.crossover_rate <= 1:
            raise ValueError(f"crossover_rate must be in [0, 1], got {self.crossover_rate}")
        if not 0 < self.min_bits <= self.max_bits:
            raise ValueError(
                f"min_bits must be in (0, max_bits = {self.max_bits}], got {self.min_bits}"
            )


def next_generation(
    population: Sequence[Genotype],
    fitness: np.ndarray,
    rng: np.random.Generator,
    params: SagaParams,
) -> list[Genotype]:
    """The next population (same size) from this one and its (P,) fitness."""
    p = len(population)
    order = np.argsort(-np.asarray(fitness), kind="stable")
    children = [population[int(i)] for i in order[: params.elite]]
    pairs = select_parents(fitness, (p - params.elite + 1) // 2, rng, pressure=params.pressure)
    for i, j in pairs:
        children.extend(_breed(population[int(i)], population[int(j)], rng, params))
    return children[:p]


def _breed(
    a: Genotype, b: Genotype, rng: np.random.Generator, params: SagaParams
) -> tuple[Genotype, Genotype]:
    if rng.random() < params.crossover_rate:
        net_a, net_b = saga_crossover(a.network, b.network, rng, token_bits=params.token_bits)
        eyes_a, eyes_b = one_point_crossover(a.eyes, b.eyes, rng)
    else:
        net_a, net_b, eyes_a, eyes_b = a.network, b.network, a.eyes, b.eyes
    out = []
    for net, eyes, parent in ((net_a, eyes_a, a), (net_b, eyes_b, b)):
        if not params.min_bits <= net.size <= params.max_bits:
            net, eyes = parent.network, parent.eyes
        rate = per_genotype_rate(net.size, params.flips_per_genotype)
        out.append(
            Genotype(
                eyes=mutate_bits(eyes, rng, rate=params.eye_flips / EYE_BITS),
                network=mutate_bits(net, rng, rate=rate),
            )
        )
    return out[0], out[1]


@dataclasses.dataclass(frozen=True)
class GenerationStats:
    """What a generation's log line and CSV row hold."""

    generation: int
    best: float
    mean: float
    worst: float
    length_min: int
    length_mean: float
    length_max: int
    hidden_mean: float
    links_mean: float
    best_hidden: int
    best_links: int


def generation_stats(
    generation: int, population: Sequence[Genotype], fitness: np.ndarray
) -> GenerationStats:
    """Fitness, genotype length and network size statistics of one scored generation."""
    lengths = np.array([len(g) for g in population])
    networks = [decode_network(g.network) for g in population]
    hidden = np.array([n.n_hidden for n in networks])
    links = np.array([len(n.links) for n in networks])
    best = int(np.argmax(fitness))
    return GenerationStats(
        generation=generation,
        best=float(fitness[best]),
        mean=float(np.mean(fitness)),
        worst=float(np.min(fitness)),
        length_min=int(lengths.min()),
        length_mean=float(lengths.mean()),
        length_max=int(lengths.max()),
        hidden_mean=float(hidden.mean()),
        links_mean=float(links.mean()),
        best_hidden=int(hidden[best]),
        best_links=int(links[best]),
    )
