"""An experiment's configuration: TOML files a person can read, every key checked.

A file has the tables ``[run]``, ``[trials]``, ``[saga]``, ``[network]``, ``[genotype]``,
``[fitness]`` and ``[world]``; every key is optional (the defaults are the paper's values, and
ours where the paper is silent) and every key is checked (``sagabot.files.config``): an unknown
table or key, or a value of the wrong type, is an error naming the file, the key and what was
expected.
``trials.wall_height = "varying"`` draws each trial's wall height from ``trials.wall_range``. The
resolved configuration is written back as TOML into every run directory.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

from sagabot.evolution.controller.genotype import INITIAL_BITS, INITIAL_JUNK
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.saga.generation import SagaParams
from sagabot.evolution.task import FitnessParams, TrialParams
from sagabot.files.config import NO_FILE, ConfigError, from_table, read_toml, to_table, toml_text
from sagabot.model.params import ACCEPT_RANGE, DRIVES, WorldParams

__all__ = [
    "VARYING",
    "ConfigError",
    "ExperimentConfig",
    "GenotypeParams",
    "RunParams",
    "WorldConfig",
    "config_from_dict",
    "config_to_dict",
    "file_matches",
    "load_config",
    "parse_overrides",
    "to_toml",
]

#: ``trials.wall_height`` of a run whose trials draw their wall heights (None in TrialParams).
VARYING = "varying"
MIN_INITIAL_BITS = 112
#: The source errors name for overrides (``sagabot evolve --set``).
OVERRIDES = "--set"


@dataclasses.dataclass(frozen=True)
class RunParams:
    """How many populations, for how long, from which seed."""

    populations: int = 1
    """Independent populations, evolved side by side; population k draws from the k-th
    stream spawned from ``seed``, whatever the number beside it."""
    generations: int = 100
    """Generations evaluated, the random generation 0 among them (*paper*: 100)."""
    seed: int = 1
    """The run's seed: every random draw of every population derives from it."""

    def __post_init__(self) -> None:
        for name in ("populations", "generations"):
            if getattr(self, name) < 1:
                raise ConfigError(f"must be >= 1, got {getattr(self, name)}", where=name)
        if self.seed < 0:
            raise ConfigError(f"must be >= 0, got {self.seed}", where="seed")


@dataclasses.dataclass(frozen=True)
class GenotypeParams:
    """Generation 0's network chromosomes."""

    initial_bits: int = INITIAL_BITS
    """Network chromosome length in generation 0 (*paper*: about 1000)."""
    initial_junk: float = INITIAL_JUNK
    """Share of generation 0's codons (other than unit markers) that are junk rather than links
    (*ours*: 0.85, about 17 links; 0 makes every one a link, about 111)."""
    max_accept_degrees: float = math.degrees(ACCEPT_RANGE[1])
    """The widest acceptance angle the eye chromosome decodes to, degrees (*paper*: 90; its
    8-bit field spans 5 to this). Narrower eyes keep a sample row on a low wall: with 4 x 4
    samples the rows nearest the axis lie at a quarter of half the angle."""

    @property
    def max_accept(self) -> float:
        """``max_accept_degrees`` in radians."""
        return math.radians(self.max_accept_degrees)

    def __post_init__(self) -> None:
        if self.initial_bits < MIN_INITIAL_BITS:
            raise ConfigError(
                f"must be >= {MIN_INITIAL_BITS} (12 + 2 unit markers), got {self.initial_bits}",
                where="initial_bits",
            )
        if not 0.0 <= self.initial_junk < 1.0:
            raise ConfigError(
                f"must be a share in [0, 1), got {self.initial_junk}", where="initial_junk"
            )
        low, high = (math.degrees(a) for a in ACCEPT_RANGE)
        if not low < self.max_accept_degrees <= high:
            raise ConfigError(
                f"must be in ({low:g}, {high:g}] degrees, got {self.max_accept_degrees}",
                where="max_accept_degrees",
            )


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """The simulated world the trials run in."""

    drive: str = "wheels"
    """How the robot moves: "wheels" (driven wheels and castors on the floor) or "planar" (the
    same body on planar joints, no floor: cheaper physics; docs/results/benchmarks.md)."""

    def __post_init__(self) -> None:
        if self.drive not in DRIVES:
            raise ConfigError(
                f"must be one of {', '.join(DRIVES)}, got {self.drive!r}", where="drive"
            )

    def params(self) -> WorldParams:
        """The world's physical parameters."""
        return WorldParams(drive=self.drive)


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    run: RunParams = dataclasses.field(default_factory=RunParams)
    trials: TrialParams = dataclasses.field(default_factory=TrialParams)
    saga: SagaParams = dataclasses.field(default_factory=SagaParams)
    network: NetworkParams = dataclasses.field(default_factory=NetworkParams)
    genotype: GenotypeParams = dataclasses.field(default_factory=GenotypeParams)
    fitness: FitnessParams = dataclasses.field(default_factory=FitnessParams)
    world: WorldConfig = dataclasses.field(default_factory=WorldConfig)

    def __post_init__(self) -> None:
        bits, low, high = self.genotype.initial_bits, self.saga.min_bits, self.saga.max_bits
        if not low <= bits <= high:
            raise ConfigError(
                f"must lie within saga.min_bits = {low} and saga.max_bits = {high}, or no "
                f"crossover child would be kept, got {bits}",
                where="genotype.initial_bits",
            )


def config_from_dict(data: dict[str, object], *, source: str = NO_FILE) -> ExperimentConfig:
    """Check and build a configuration from parsed TOML tables (errors name ``source``)."""
    return from_table(ExperimentConfig, data, source=source, none=VARYING)


def config_to_dict(config: ExperimentConfig) -> dict[str, dict[str, object]]:
    """Plain nested data, every key written out (for TOML, and JSON checkpoints);
    ``config_from_dict`` reads it back."""
    return to_table(config, none=VARYING)


def to_toml(config: ExperimentConfig) -> str:
    """The resolved configuration as TOML, every key written out."""
    return toml_text(config, none=VARYING)


def parse_overrides(items: list[str]) -> dict[str, object]:
    """``{"table.key": value}`` of ``table.key=value`` items (``sagabot evolve --set``): the
    value is read as TOML, or kept as a bare word (such as varying) if it is not TOML."""
    overrides: dict[str, object] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise ConfigError(f"expected table.key=value, got {item!r}", source=OVERRIDES)
        try:
            overrides[key.strip()] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            overrides[key.strip()] = text.strip()
    return overrides


def load_config(
    path: str | Path | None = None, overrides: dict[str, object] | None = None
) -> ExperimentConfig:
    """The configuration of a TOML file (None: all defaults), with ``overrides`` such as
    ``{"run.generations": 10}`` applied on top. An error names the file, or ``--set`` where it is
    in an override's key or table (or there is no file)."""
    data = {} if path is None else read_toml(path, what="experiment config")
    overrides = overrides or {}
    for dotted, value in overrides.items():
        table, _, key = dotted.partition(".")
        if not (table and key):
            raise ConfigError(f"expected table.key, got {dotted!r}", source=OVERRIDES)
        values = data.setdefault(table, {})
        if isinstance(values, dict):
            values[key] = value
    if path is None:
        return config_from_dict(data, source=OVERRIDES if overrides else NO_FILE)
    try:
        return config_from_dict(data, source=str(path))
    except ConfigError as error:
        where = error.where
        if where and (where in overrides or any(k.startswith(f"{where}.") for k in overrides)):
            raise ConfigError(error.problem, where=where, source=OVERRIDES) from error
        raise


def file_matches(path: str | Path, config: ExperimentConfig) -> bool:
    """Whether the TOML file at ``path`` holds ``config`` (whatever its layout and comments: a
    run directory's config.toml from an older sagabot lays its arrays out on one line)."""
    try:
        return load_config(path) == config
    except ConfigError:
        return False
