"""Physics settings held to a fine reference: what ``sagabot bench fidelity`` measures.

A fixed set of seeded trials (``starts`` start poses, noise seeds and network noise keys) is run
by three controllers, the hand-written one, a saved evolved one (``examples/evolved``) and one
random evolved-style network per start, first under a fine reference (1 ms substeps, the RK4
integrator, a tight solver), then under each candidate setting of the physics. Each setting is
scored against the reference trial for trial: how far its robots end up from the reference's
(mean and largest distance over the trial), how far its E is from the reference's, and how
often its touch sensors agree; and it is timed on the physics alone, the same commands driven
open loop through every setting's world, rounds interleaved (their order rotated round by round)
so that all settings see the same machine load. A setting's cost is the median over rounds of
its time against the default's in the same round; it counts as cheaper only if it was cheaper
in every round, so that a burst of load on a busy machine cannot pick a setting.

The trials are closed loop, so a setting's robots drift from the reference's wherever a sensor
reads differently; a setting "holds" when it is no further from the reference than the
default on every measure.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from sagabot.evolution.controller.batch import Controller, evolved, from_networks, hand_written
from sagabot.evolution.controller.genotype import random_genotype
from sagabot.evolution.source import load_controller
from sagabot.evolution.task import Task, TrialDraws, TrialParams
from sagabot.evolution.trial import TrialTrace, drive_open_loop, run_trial
from sagabot.hal.api import HalFault
from sagabot.hal.sim import SimBackend
from sagabot.model.params import WALL_HEIGHT, WorldParams

#: The fine reference: 1 ms substeps, a fourth-order integrator and a solver run to convergence.
REFERENCE: dict[str, object] = {
    "substeps": 100,
    "integrator": "RK4",
    "solver_iterations": 500,
    "solver_tolerance": 1e-12,
}
#: Features that this model does not need (see ``model.params.DISABLE_FLAGS``).
UNNEEDED = ("equality", "frictionloss", "filterparent", "clampctrl")
#: Candidate settings by name: overrides of the default ``WorldParams``.
CANDIDATES: dict[str, dict[str, object]] = {
    "default": {},
    "flags off": {"disabled": UNNEEDED},
    "tolerance 1e-5": {"solver_tolerance": 1e-5},
    "iterations 4": {"solver_iterations": 4},
    "CG solver": {"solver": "CG"},
    "elliptic cone": {"cone": "elliptic"},
    "implicitfast": {"integrator": "implicitfast"},
    "sphere wheels": {"wheel_shape": "sphere"},
    "substeps 20": {"substeps": 20},
    "substeps 8": {"substeps": 8},
    "substeps 5": {"substeps": 5},
    "substeps 5, implicitfast": {"substeps": 5, "integrator": "implicitfast"},
    "substeps 8, elliptic cone, flags off": {
        "substeps": 8,
        "cone": "elliptic",
        "disabled": UNNEEDED,
    },
    "elliptic cone, tolerance 1e-5, flags off": {
        "cone": "elliptic",
        "solver_tolerance": 1e-5,
        "disabled": UNNEEDED,
    },
    "planar": {"drive": "planar"},
    "planar, substeps 6": {"drive": "planar", "substeps": 6},
    "planar, substeps 8": {"drive": "planar", "substeps": 8},
    "planar, substeps 10": {"drive": "planar", "substeps": 10},
}
#: What a setting is measured on against the reference (``SettingResult``'s fields).
MEASURES = (
    "mean_distance",
    "max_distance",
    "mean_score_change",
    "touch_agreement",
    "touch_overlap",
)
STARTS = 64
SEED = 1993
ROUNDS = 5
#: Where the evolved controller comes from, relative to the working directory by default.
EVOLVED = Path("examples/evolved")


@dataclasses.dataclass(frozen=True)
class SettingResult:
    """One setting against the reference, over every trial of every controller."""

    name: str
    overrides: dict[str, object]
    microseconds: float
    """Median physics cost per robot control timestep."""
    cost: float
    """Median over rounds of its physics time against the default's in the same round."""
    cheaper_rounds: int
    """Rounds in which its physics took less time than the default's."""
    rounds: int
    """Rounds timed."""
    mean_distance: float
    """Mean over trials and timesteps of the distance (arena units) from the reference's pose."""
    max_distance: float
    """The largest such distance."""
    mean_score_change: float
    """Mean over trials of |E - E of the reference|."""
    touch_agreement: float
    """Fraction of (trial, timestep, sensor) readings equal to the reference's."""
    touch_overlap: float
    """Touches felt in both, as a fraction of touches felt in either (1 where neither felt any)."""
    per_controller: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    failed: str = ""
    """Why the setting could not run its trials (its physics became unstable), else empty."""

    def to_dict(self) -> dict[str, object]:
        return dataclasses.asdict(self)


def setting(overrides: Mapping[str, object], base: WorldParams | None = None) -> WorldParams:
    """The world parameters of a candidate: ``base`` (``WorldParams()`` if None) under
    ``overrides``."""
    return dataclasses.replace(base or WorldParams(), **overrides)


def _controllers(starts: int, seed: int, evolved_path: Path) -> dict[str, Controller]:
    """The three controllers of ``starts`` robots each (network noise from the draws' keys)."""
    if not (Path(evolved_path) / "best.json").is_file() and not Path(evolved_path).is_file():
        raise ValueError(
            f"{evolved_path}: no evolved controller there (a run directory or a genotype or "
            "controller JSON); run from the repository's root or give --evolved"
        )
    saved = load_controller(evolved_path)
    rng = np.random.default_rng(seed + 1)
    genotypes = [random_genotype(rng) for _ in range(starts)]
    keys = trial_draws(starts, seed).network_keys()
    return {
        "hand-written": hand_written(starts),
        "evolved": from_networks(
            [saved.eyes], [saved.network], keys, saved.config.network, trials=starts
        ),
        "random networks": evolved(genotypes, keys, trials=1),
    }


def trial_draws(starts: int = STARTS, seed: int = SEED) -> TrialDraws:
    """The fixed set of trials: ``starts`` start poses near the wall at the paper's height 15,
    with their noise seeds, shaped (starts, 1)."""
    task = Task(TrialParams(trials=1, wall_height=WALL_HEIGHT))
    return task.draw(np.random.default_rng(seed), starts)


def run_setting(
    world: WorldParams, controllers: Mapping[str, Controller], draws: TrialDraws, task: Task
) -> dict[str, TrialTrace]:
    """Each controller's trials under ``world`` (HalFault where its physics became unstable)."""
    traces = {}
    for name, controller in controllers.items():
        with SimBackend(draws.seeds.size, config=world) as robots:
            traces[name] = run_trial(robots, controller, task, draws, activity=False)
    return traces


def compare(trace: TrialTrace, reference: TrialTrace) -> dict[str, float]:
    """The measures of one controller's trials against the reference's."""
    distance = np.hypot(*(trace.poses[1:, :, :2] - reference.poses[1:, :, :2]).transpose(2, 0, 1))
    touched, touched_ref = trace.tactile > 0, reference.tactile > 0
    either = np.logical_or(touched, touched_ref).sum()
    return {
        "mean_distance": float(distance.mean()),
        "max_distance": float(distance.max()),
        "mean_score_change": float(np.abs(trace.score - reference.score).mean()),
        "touch_agreement": float((touched == touched_ref).mean()),
        "touch_overlap": float(np.logical_and(touched, touched_ref).sum() / either)
        if either
        else 1.0,
        "touches": float(touched_ref.sum()),
    }


def _pooled(parts: Mapping[str, dict[str, float]]) -> dict[str, float]:
    """The measures over every controller's trials (each controller has as many)."""
    values = list(parts.values())
    weights = np.array([v["touches"] for v in values])
    overlap = [v["touch_overlap"] for v in values]
    return {
        "mean_distance": float(np.mean([v["mean_distance"] for v in values])),
        "max_distance": float(np.max([v["max_distance"] for v in values])),
        "mean_score_change": float(np.mean([v["mean_score_change"] for v in values])),
        "touch_agreement": float(np.mean([v["touch_agreement"] for v in values])),
        "touch_overlap": float(np.average(overlap, weights=weights))
        if weights.sum()
        else float(np.mean(overlap)),
    }


def physics_cost(
    worlds: Mapping[str, WorldParams],
    draws: TrialDraws,
    motors: np.ndarray,
    rounds: int = ROUNDS,
) -> dict[str, list[float]]:
    """Microseconds of physics per robot control timestep of each world in each round (NaN
    where it became unstable), driving the same (T, N, 2) commands open loop from the draws'
    starts; rounds interleaved, their order rotated round by round."""
    steps, n = motors.shape[:2]
    # The commands are controller after controller, each over every start.
    copies = n // draws.seeds.size
    poses = np.tile(draws.poses.reshape(-1, 3), (copies, 1))
    seeds = np.tile(draws.seeds.reshape(-1), copies)
    times: dict[str, list[float]] = {name: [] for name in worlds}
    backends = {name: SimBackend(n, config=world) for name, world in worlds.items()}
    names = list(backends)
    try:
        for r in range(rounds):
            k = r % len(names)
            for name in names[k:] + names[:k]:
                robots = backends[name]
                robots.reset(poses, seeds=seeds)
                start = time.perf_counter()
                try:
                    drive_open_loop(robots, motors)
                except HalFault:
                    times[name].append(float("nan"))
                    continue
                times[name].append(time.perf_counter() - start)
    finally:
        for robots in backends.values():
            robots.close()
    return {name: [t / (steps * n) * 1e6 for t in seconds] for name, seconds in times.items()}


def bench_fidelity(
    candidates: Mapping[str, Mapping[str, object]] | None = None,
    *,
    starts: int = STARTS,
    seed: int = SEED,
    rounds: int = ROUNDS,
    evolved_path: str | Path = EVOLVED,
    reference_settings: Mapping[str, object] = REFERENCE,
    report: Callable[[str], None] = lambda line: None,
) -> tuple[dict[str, float], list[SettingResult]]:
    """Every candidate (name -> overrides of the default; default: CANDIDATES, which must hold
    the default itself, named with no overrides) against the reference (``reference_settings``:
    overrides of the default). Returns the reference's cost and one result per candidate, in
    order."""
    candidates = dict(CANDIDATES if candidates is None else candidates)
    if not any(not overrides for overrides in candidates.values()):
        raise ValueError("the candidates must include the default (a setting with no overrides)")
    draws = trial_draws(starts, seed)
    task = Task(TrialParams(trials=1, wall_height=WALL_HEIGHT))
    controllers = _controllers(starts, seed, Path(evolved_path))
    fine = setting(reference_settings)
    report(f"reference ({', '.join(f'{k} = {v}' for k, v in reference_settings.items())})")
    reference = run_setting(fine, controllers, draws, task)
    measured: dict[str, dict[str, dict[str, float]]] = {}
    failed: dict[str, str] = {}
    for name, overrides in candidates.items():
        report(f"{name}")
        try:
            traces = run_setting(setting(overrides), controllers, draws, task)
        except (HalFault, ValueError) as error:
            failed[name] = str(error)
            continue
        measured[name] = {c: compare(traces[c], reference[c]) for c in controllers}
    report("timing the physics")
    # Every controller's reference commands, driven open loop through every world.
    motors = np.concatenate([reference[c].motors for c in controllers], axis=1)
    worlds = {name: setting(overrides) for name, overrides in candidates.items()}
    times = physics_cost(worlds, draws, motors, rounds)
    # The reference is dear: timed once.
    reference_time = float(
        np.median(physics_cost({"reference": fine}, draws, motors, 1)["reference"])
    )
    default_times = np.array(times[next(n for n, o in candidates.items() if not o)])
    results = []
    for name, overrides in candidates.items():
        ratios = np.array(times[name]) / default_times
        timing = {
            "microseconds": float(np.median(times[name])),
            "cost": float(np.median(ratios)),
            "cheaper_rounds": int(np.sum(ratios < 1)),
            "rounds": rounds,
        }
        if name in failed:
            nan = float("nan")
            unmeasured = dict.fromkeys(MEASURES, nan)
            results.append(
                SettingResult(name, dict(overrides), **timing, **unmeasured, failed=failed[name])
            )
            continue
        pooled = _pooled(measured[name])
        results.append(
            SettingResult(name, dict(overrides), **timing, **pooled, per_controller=measured[name])
        )
    return {"microseconds": reference_time}, results


def holds(result: SettingResult, default: SettingResult) -> bool:
    """Whether a setting is no further from the reference than the default on every measure."""
    if result.failed:
        return False
    return (
        result.mean_distance <= default.mean_distance
        and result.max_distance <= default.max_distance
        and result.mean_score_change <= default.mean_score_change
        and result.touch_agreement >= default.touch_agreement
        and result.touch_overlap >= default.touch_overlap
    )


def cheaper(result: SettingResult) -> bool:
    """Whether a setting's physics was cheaper than the default's in every round timed."""
    return result.rounds > 0 and result.cheaper_rounds == result.rounds


def cheapest_holding(results: list[SettingResult]) -> SettingResult:
    """Of the settings that hold against the default and were cheaper than it in every round,
    the one of least cost; the default itself if none."""
    default = next(r for r in results if not r.overrides)
    holding = [r for r in results if r is not default and holds(r, default) and cheaper(r)]
    return min(holding, key=lambda r: r.cost, default=default)


def format_table(reference: Mapping[str, float], results: list[SettingResult]) -> list[str]:
    """The results as a Markdown table, the reference's cost and the cheapest setting that holds
    after it."""
    default = next(r for r in results if not r.overrides)
    lines = [
        "| setting | µs per step | cost | cheaper in | mean distance | max distance "
        "| mean abs ΔE | touch agreement | touch overlap | holds |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in results:
        timing = f"{r.microseconds:.1f} | {r.cost:.2f} | {r.cheaper_rounds} of {r.rounds}"
        if r is default:
            timing = f"{r.microseconds:.1f} | 1.00 | -"
        if r.failed:
            lines.append(f"| {r.name} | {timing} | unstable: {r.failed} |")
            continue
        mark = "default" if r is default else ("yes" if holds(r, default) else "no")
        lines.append(
            f"| {r.name} | {timing} | {r.mean_distance:.3f} "
            f"| {r.max_distance:.2f} | {r.mean_score_change:.3f} | {r.touch_agreement:.4f} "
            f"| {r.touch_overlap:.3f} | {mark} |"
        )
    best = cheapest_holding(results)
    if best is default:
        verdict = "default (no setting that holds was cheaper in every round)"
    else:
        verdict = (
            f"{best.name} ({best.cost:.2f} of the default's cost, cheaper in "
            f"{best.cheaper_rounds} of {best.rounds} rounds)"
        )
    lines += [
        "",
        f"reference: {reference['microseconds']:.0f} µs per robot control timestep "
        f"({reference['microseconds'] / default.microseconds:.0f} x the default)",
        f"cheapest that holds: {verdict}",
    ]
    return lines
