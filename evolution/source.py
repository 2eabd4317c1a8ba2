"""Where an evolved controller comes from: a run directory (its best.json), a best.json, or a
genotype JSON, with its run's configuration where there is one beside it."""

from __future__ import annotations

import json
import os
from pathlib import Path

from sagabot.evolution.config import ExperimentConfig, load_config
from sagabot.evolution.controller.genotype import Genotype


def load_genotype(path: str | os.PathLike[str]) -> tuple[Genotype, ExperimentConfig]:
    """The genotype in a run directory's best.json, in a best.json, or in a genotype JSON
    ({"eyes": bits, "network": bits}), with its run's configuration where there is one beside
    it (else the defaults)."""
    path = Path(path)
    file = path / "best.json" if path.is_dir() else path
    if not file.is_file():
        raise ValueError(f"{path} is neither a run directory with best.json nor a JSON file")
    try:
        data = json.loads(file.read_text())
        genotype = Genotype.from_dict(data.get("genotype", data))
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"{file} holds no genotype: {error}") from error
    beside = file.parent / "config.toml"
    return genotype, load_config(beside) if beside.is_file() else ExperimentConfig()
