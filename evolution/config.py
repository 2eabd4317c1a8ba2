"""An experiment's configuration: TOML files a person can read, every key checked.

A file has the tables ``[run]``, ``[trials]``, ``[saga]``, ``[network]``, ``[genotype]`` and
``[fitness]``; every key is optional (the defaults are the paper's values, and ours where the paper
is silent) and every key is checked: an unknown table or key, or a value of the wrong type, is an
error naming it and the expected type. ``trials.wall_height = "varying"`` draws each trial's wall
height from ``trials.wall_range``. The resolved configuration is written back as TOML into every
run directory.
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from pathlib import Path

from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.saga.generation import SagaParams
from sagabot.evolution.task import FitnessParams, TrialParams

VARYING = "varying"
MIN_INITIAL_BITS = 112


class ConfigError(ValueError):
    """A configuration file or override is wrong; the message says where and what."""


@dataclasses.dataclass(frozen=True)
class RunParams:
    """How many populations, for how long, from which seed."""

    populations: int = 1
    generations: int = 100
    seed: int = 1

    def __post_init__(self) -> None:
        for name in ("populations", "generations"):
            if getattr(self, name) < 1:
                raise ConfigError(f"run.{name} must be >= 1, got {getattr(self, name)}")
        if self.seed < 0:
            raise ConfigError(f"run.seed must be >= 0, got {self.seed}")


@dataclasses.dataclass(frozen=True)
class GenotypeParams:
    initial_bits: int = 1000
    """Network chromosome length in generation 0 (*paper*: about 1000)."""

    def __post_init__(self) -> None:
        if self.initial_bits < MIN_INITIAL_BITS:
            raise ConfigError(
                f"genotype.initial_bits must be >= {MIN_INITIAL_BITS} (12 + 2 unit markers), "
                f"got {self.initial_bits}"
            )


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    run: RunParams = dataclasses.field(default_factory=RunParams)
    trials: TrialParams = dataclasses.field(default_factory=TrialParams)
    saga: SagaParams = dataclasses.field(default_factory=SagaParams)
    network: NetworkParams = dataclasses.field(default_factory=NetworkParams)
    genotype: GenotypeParams = dataclasses.field(default_factory=GenotypeParams)
    fitness: FitnessParams = dataclasses.field(default_factory=FitnessParams)

    def __post_init__(self) -> None:
        bits = self.genotype.initial_bits
        if not self.saga.min_bits <= bits <= self.saga.max_bits:
            raise ConfigError(
                f"genotype.initial_bits = {bits} must lie within saga.min_bits = "
                f"{self.saga.min_bits} and saga.max_bits = {self.saga.max_bits}, or no "
                "crossover child would be kept"
            )


def _type_name(hint: object) -> str:
    if hint is float:
        return "a number"
    if hint is int:
        return "an integer"
    if hint is bool:
        return "true or false"
    if typing.get_origin(hint) is tuple:
        return "an array of two numbers"
    if _is_optional_float(hint):
        return f'a number or "{VARYING}"'
    return str(hint)


def _is_optional_float(hint: object) -> bool:
    return isinstance(hint, types.UnionType) and set(typing.get_args(hint)) == {float, type(None)}


def _convert(where: str, hint: object, value: object) -> object:
    """``value`` as the field's type, or ConfigError naming ``where`` and the expected type."""
    wrong = ConfigError(f"{where} must be {_type_name(hint)}, got {value!r}")
    if hint is bool:
        if not isinstance(value, bool):
            raise wrong
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise wrong
        return float(value)
    if _is_optional_float(hint):
        if value == VARYING:
            return None
        return _convert(where, float, value) if not isinstance(value, str) else _raise(wrong)
    if typing.get_origin(hint) is tuple:
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise wrong
        return tuple(_convert(f"{where}[{i}]", float, v) for i, v in enumerate(value))
    raise TypeError(f"no conversion for {hint}")


def _raise(error: Exception) -> typing.NoReturn:
    raise error


def _build(cls: type, table: str, values: dict[str, object]) -> object:
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in values:
        if key not in names:
            raise ConfigError(f"unknown key {table}.{key}; {table} has: {', '.join(sorted(names))}")
    kwargs = {k: _convert(f"{table}.{k}", hints[k], v) for k, v in values.items()}
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as error:
        raise ConfigError(f"[{table}] {error}") from error


def config_from_dict(data: dict[str, object]) -> ExperimentConfig:
    """Check and build a configuration from parsed TOML tables."""
    tables = {f.name: f for f in dataclasses.fields(ExperimentConfig)}
    hints = typing.get_type_hints(ExperimentConfig)
    built = {}
    for table, values in data.items():
        if table not in tables:
            raise ConfigError(f"unknown table [{table}]; expected: {', '.join(tables)}")
        if not isinstance(values, dict):
            raise ConfigError(f"[{table}] must be a table, got {values!r}")
        built[table] = _build(hints[table], table, values)
    return ExperimentConfig(**built)


def load_config(
    path: str | Path | None = None, overrides: dict[str, object] | None = None
) -> ExperimentConfig:
    """The configuration of a TOML file (None: all defaults), with ``overrides`` such as
    ``{"run.generations": 10}`` applied on top."""
    data: dict[str, dict[str, object]] = {}
    if path is not None:
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(f"{path}: not valid TOML: {error}") from error
    for dotted, value in (overrides or {}).items():
        table, _, key = dotted.partition(".")
        if not key:
            raise ConfigError(f"an override must be table.key, got {dotted!r}")
        data.setdefault(table, {})[key] = value
    return config_from_dict(data)


def to_toml(config: ExperimentConfig) -> str:
    """The resolved configuration as TOML, every key written out."""
    lines = []
    for table in dataclasses.fields(config):
        lines.append(f"[{table.name}]")
        section = getattr(config, table.name)
        for field in dataclasses.fields(section):
            lines.append(f"{field.name} = {_toml_value(getattr(section, field.name))}")
        lines.append("")
    return "\n".join(lines)


def _toml_value(value: object) -> str:
    if value is None:
        return f'"{VARYING}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def config_to_dict(config: ExperimentConfig) -> dict[str, dict[str, object]]:
    """Plain nested data (for JSON checkpoints); ``config_from_dict`` reads it back."""
    return {
        table.name: {
            f.name: (VARYING if (v := getattr(getattr(config, table.name), f.name)) is None
                     else list(v) if isinstance(v, tuple) else v)
            for f in dataclasses.fields(getattr(config, table.name))
        }
        for table in dataclasses.fields(config)
    }  # fmt: skip
