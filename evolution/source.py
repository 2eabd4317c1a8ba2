"""Where an evolved controller comes from: a run directory (its best.json), a best.json, a
genotype JSON ({"eyes": bits, "network": bits}), or a controller JSON written by analysis
({"eyes": {"mount", "accept"}, "network": {"n_hidden", "links"}}: a pruned network, which no
genotype encodes), with its run's configuration where there is one beside it."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

from sagabot.evolution.config import ExperimentConfig, load_config
from sagabot.evolution.controller.genotype import Eyes, Genotype, decode
from sagabot.evolution.controller.network import Network
from sagabot.files.atomic import write_text


@dataclasses.dataclass(frozen=True)
class Saved:
    """A saved controller: its eyes and network, the genotype where one encodes them, and the
    configuration of the run it came from (else the defaults)."""

    eyes: Eyes
    network: Network
    config: ExperimentConfig
    genotype: Genotype | None = None


def _file(path: Path) -> Path:
    file = path / "best.json" if path.is_dir() else path
    if not file.is_file():
        raise ValueError(f"{path} is neither a run directory with best.json nor a JSON file")
    return file


def _config_beside(file: Path) -> ExperimentConfig:
    beside = file.parent / "config.toml"
    return load_config(beside) if beside.is_file() else ExperimentConfig()


def load_controller(path: str | os.PathLike[str]) -> Saved:
    """The controller in a run directory, a best.json, a genotype JSON or a controller JSON."""
    file = _file(Path(path))
    try:
        data = json.loads(file.read_text())
        if "genotype" in data or isinstance(data.get("eyes"), str):
            genotype = Genotype.from_dict(data.get("genotype", data))
            eyes, network = decode(genotype, _config_beside(file).genotype.max_accept)
        else:
            genotype = None
            eyes = Eyes(float(data["eyes"]["mount"]), float(data["eyes"]["accept"]))
            network = Network.from_dict(data["network"])
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"{file} holds no genotype or controller: {error}") from error
    return Saved(eyes, network, _config_beside(file), genotype)


def load_genotype(path: str | os.PathLike[str]) -> tuple[Genotype, ExperimentConfig]:
    """The genotype in a run directory's best.json, in a best.json, or in a genotype JSON
    ({"eyes": bits, "network": bits}), with its run's configuration where there is one beside
    it (else the defaults)."""
    saved = load_controller(path)
    if saved.genotype is None:
        raise ValueError(f"{_file(Path(path))} holds a controller but no genotype")
    return saved.genotype, saved.config


def save_controller(
    path: str | os.PathLike[str], eyes: Eyes, network: Network, **extra: object
) -> Path:
    """Write a controller JSON (eyes, network and ``extra`` keys) that ``load_controller``
    reads back, atomically."""
    data = {**extra, "eyes": dataclasses.asdict(eyes), "network": network.to_dict()}
    return write_text(path, json.dumps(data, indent=1) + "\n")
