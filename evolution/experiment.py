"""Running an experiment: P populations evolved side by side, into a run directory.

The run directory, readable without sagabot:

    config.toml             the resolved configuration
    generations.csv         one row per population and generation: fitness, lengths, sizes
    populations/pK/gNNN.json  population K's generation NNN: every genotype, its trial scores
    best.json               the best individual so far (its genotype, eyes, network, scores)
    fitness.png, lengths.png  best and mean fitness, genotype lengths, per population
    checkpoint.json         everything --resume needs to continue bit-identically

Every file is written atomically; the checkpoint after every generation. Each population has its
own generator, spawned from ``run.seed``; all populations' individuals are evaluated as one batch,
which changes no score (each robot's noise is its own).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sagabot.evolution.config import (
    ExperimentConfig,
    config_from_dict,
    config_to_dict,
    file_matches,
    to_toml,
)
from sagabot.evolution.controller.genotype import Genotype, decode, random_genotype
from sagabot.evolution.executors.local import Executor, LocalExecutor
from sagabot.evolution.saga.generation import GenerationStats, generation_stats, next_generation
from sagabot.evolution.task import Task, TrialDraws
from sagabot.files.atomic import write_text

CHECKPOINT = "checkpoint.json"
CHECKPOINT_VERSION = 1
STATS_COLUMNS = ("population",) + tuple(f.name for f in dataclasses.fields(GenerationStats))


class RunError(RuntimeError):
    """A run directory cannot be used as asked; nothing in it was changed."""


@dataclasses.dataclass
class PopulationState:
    """One population between generations."""

    generation: int
    genotypes: list[Genotype]
    rng: np.random.Generator
    history: list[GenerationStats]


def _config_hash(table: dict[str, object]) -> str:
    """The hash of a configuration as a checkpoint stores it (``config_to_dict``'s tables): of
    the stored tables themselves, so a checkpoint written before a key was added, which reads
    back with that key's default, still matches its own hash."""
    text = json.dumps(table, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def start_states(config: ExperimentConfig) -> list[PopulationState]:
    """Generation 0 of every population, each from its own generator."""
    seeds = np.random.SeedSequence(config.run.seed).spawn(config.run.populations)
    states = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        genotypes = [
            random_genotype(
                rng, bits=config.genotype.initial_bits, junk=config.genotype.initial_junk
            )
            for _ in range(config.saga.population)
        ]
        states.append(PopulationState(0, genotypes, rng, []))
    return states


def refuse_existing_run(directory: str | Path) -> None:
    """Raise RunError if ``directory`` already holds a run, which a fresh run never overwrites:
    ``Experiment`` checks this, and a caller can too before it starts an executor."""
    directory = Path(directory)
    if (directory / CHECKPOINT).exists():
        raise RunError(
            f"{directory} already holds a run; resume it with --resume {directory}, or choose "
            "another directory"
        )


class Experiment:
    """An experiment in its run directory: start it fresh or resume it, then run generations.

    Args:
      directory: the run directory.
      config: the configuration of a fresh run; None to resume the one in ``directory``.
      report: where progress lines go (default: stdout).
      executor: what evaluates (default: this process); scores do not depend on it.
    """

    def __init__(
        self,
        directory: str | Path,
        config: ExperimentConfig | None = None,
        *,
        report: Callable[[str], None] | None = None,
        executor: Executor | None = None,
    ) -> None:
        self.directory = Path(directory)
        self.executor = executor or LocalExecutor()
        self.report = report or (lambda line: print(line, flush=True))
        self.best: dict[str, object] | None = None
        if config is None:
            self.config, self.states = self._load()
            self.best = self._read_best()
        else:
            refuse_existing_run(self.directory)
            self.config = config
            self.states = start_states(config)
            self.directory.mkdir(parents=True, exist_ok=True)
            write_text(self.directory / "config.toml", to_toml(config))
            self._write_checkpoint()

    # Loading and saving.
    def _load(self) -> tuple[ExperimentConfig, list[PopulationState]]:
        path = self.directory / CHECKPOINT
        if not path.is_file():
            raise RunError(f"no checkpoint in {self.directory}: nothing to resume")
        try:
            data = json.loads(path.read_text())
            if data.get("version") != CHECKPOINT_VERSION:
                raise RunError(
                    f"{path} is checkpoint version {data.get('version')!r}; this sagabot reads "
                    f"version {CHECKPOINT_VERSION}"
                )
            config = config_from_dict(data["config"])
            if data["config_hash"] != _config_hash(data["config"]):
                raise RunError(f"{path} is corrupt: its configuration does not match its hash")
            states = []
            for item in data["populations"]:
                rng = np.random.default_rng()
                rng.bit_generator.state = item["rng"]
                states.append(
                    PopulationState(
                        generation=int(item["generation"]),
                        genotypes=[Genotype.from_dict(g) for g in item["genotypes"]],
                        rng=rng,
                        history=[GenerationStats(**h) for h in item["history"]],
                    )
                )
        except RunError:
            raise
        except (ValueError, KeyError, TypeError, AttributeError) as error:
            raise RunError(f"{path} is corrupt or not a sagabot checkpoint: {error}") from error
        if len(states) != config.run.populations or any(
            len(s.genotypes) != config.saga.population for s in states
        ):
            raise RunError(f"{path} does not match its configuration's population sizes")
        on_disk = self.directory / "config.toml"
        if on_disk.is_file() and not file_matches(on_disk, config):
            raise RunError(
                f"{on_disk} differs from the configuration in {path}: the run directory was "
                "edited; restore config.toml or start a new run"
            )
        return config, states

    def _write_checkpoint(self) -> None:
        table = config_to_dict(self.config)
        data = {
            "version": CHECKPOINT_VERSION,
            "config": table,
            "config_hash": _config_hash(table),
            "populations": [
                {
                    "generation": s.generation,
                    "genotypes": [g.to_dict() for g in s.genotypes],
                    "rng": s.rng.bit_generator.state,
                    "history": [dataclasses.asdict(h) for h in s.history],
                }
                for s in self.states
            ],
        }
        write_text(self.directory / CHECKPOINT, json.dumps(data))

    def _read_best(self) -> dict[str, object] | None:
        path = self.directory / "best.json"
        if not path.is_file():
            return None
        try:
            best = json.loads(path.read_text())
            float(best["fitness"])
        except (ValueError, KeyError, TypeError) as error:
            raise RunError(f"{path} is corrupt: {error}") from error
        return best

    @property
    def generation(self) -> int:
        return min(s.generation for s in self.states)

    @property
    def done(self) -> bool:
        return self.generation >= self.config.run.generations

    # Running.
    def lengthen(self, generations: int) -> None:
        """Make the run ``generations`` long (at least as long as it is): resumed, it goes on
        from where it stands to there, bit-identical to a run started that long, since no
        generation depends on the run's length. It rewrites config.toml, then the checkpoint; a
        crash between leaves the two differing, which loading refuses, so lengthen a copy where
        that matters."""
        if generations < self.config.run.generations:
            raise RunError(
                f"cannot shorten {self.directory} from {self.config.run.generations} to "
                f"{generations} generations"
            )
        run = dataclasses.replace(self.config.run, generations=generations)
        self.config = dataclasses.replace(self.config, run=run)
        write_text(self.directory / "config.toml", to_toml(self.config))
        self._write_checkpoint()

    def run(self, generations: int | None = None) -> None:
        """Run until the configured number of generations (or ``generations`` more)."""
        stop = self.config.run.generations
        if generations is not None:
            stop = min(stop, self.generation + generations)
        while self.generation < stop:
            self.step()

    def step(self) -> None:
        """Evaluate the current generation of every population, record it, breed the next."""
        start = time.perf_counter()
        c = self.config
        task = Task(c.trials, c.fitness, c.world.params())
        draws = [task.draw(s.rng, len(s.genotypes)) for s in self.states]
        everyone = [g for s in self.states for g in s.genotypes]
        scores = self.executor.evaluate(
            everyone,
            _concatenate(draws),
            task=task,
            params=c.network,
            progress=self._progress,
            max_accept=c.genotype.max_accept,
        )
        p = c.saga.population
        lines = []
        for k, state in enumerate(self.states):
            own = scores[k * p : (k + 1) * p]
            fit = task.worst(own)
            stats = generation_stats(state.generation, state.genotypes, fit)
            state.history.append(stats)
            self._write_generation(k, state, own, fit)
            self._consider_best(k, state, own, fit)
            lines.append(f"p{k} best {stats.best:6.2f} mean {stats.mean:6.2f}")
            state.genotypes = next_generation(state.genotypes, fit, state.rng, c.saga)
            state.generation += 1
        self._write_tables()
        self._write_checkpoint()
        seconds = time.perf_counter() - start
        self._clear_progress()
        populations = "  |  ".join(lines)
        self.report(
            f"generation {self.generation:3d}/{c.run.generations}  {populations}  ({seconds:.1f} s)"
        )

    def _progress(self, t: int, steps: int) -> None:
        if sys.stderr.isatty():
            done = (t + 1) * 30 // steps
            sys.stderr.write(f"\r  [{'#' * done}{'.' * (30 - done)}] timestep {t + 1}/{steps}")
            sys.stderr.flush()

    def _clear_progress(self) -> None:
        if sys.stderr.isatty():
            sys.stderr.write("\r" + " " * 60 + "\r")

    def _write_generation(
        self, k: int, state: PopulationState, scores: np.ndarray, fit: np.ndarray
    ) -> None:
        individuals = [
            {"fitness": float(f), "scores": s.tolist(), "length": len(g), **g.to_dict()}
            for g, s, f in zip(state.genotypes, scores, fit, strict=True)
        ]
        path = self.directory / "populations" / f"p{k}" / f"g{state.generation:03d}.json"
        table = {"population": k, "generation": state.generation, "individuals": individuals}
        write_text(path, json.dumps(table))

    def _consider_best(
        self, k: int, state: PopulationState, scores: np.ndarray, fit: np.ndarray
    ) -> None:
        i = int(np.argmax(fit))
        if self.best is not None and float(fit[i]) <= float(self.best["fitness"]):
            return
        genotype = state.genotypes[i]
        eyes, network = decode(genotype, self.config.genotype.max_accept)
        self.best = {
            "population": k,
            "generation": state.generation,
            "fitness": float(fit[i]),
            "scores": scores[i].tolist(),
            "genotype": genotype.to_dict(),
            "eyes": dataclasses.asdict(eyes),
            "network": network.to_dict(),
        }
        write_text(self.directory / "best.json", json.dumps(self.best, indent=1))

    def _write_tables(self) -> None:
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(STATS_COLUMNS)
        for k, state in enumerate(self.states):
            for h in state.history:
                writer.writerow([k, *(_csv_value(v) for v in dataclasses.astuple(h))])
        write_text(self.directory / "generations.csv", out.getvalue())
        from sagabot.evolution.figures import plot_fitness, plot_lengths

        histories = [s.history for s in self.states]
        plot_fitness(self.directory / "fitness.png", histories)
        plot_lengths(self.directory / "lengths.png", histories)


def _csv_value(value: object) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _concatenate(draws: list[TrialDraws]) -> TrialDraws:
    return TrialDraws(
        poses=np.concatenate([d.poses for d in draws]),
        wall_heights=np.concatenate([d.wall_heights for d in draws]),
        seeds=np.concatenate([d.seeds for d in draws]),
    )
