"""The planar drive's fitted constants (``model/spec/planar.py``, ``PLANAR_*``): found by
coordinate descent so that the planar robot follows the wheeled robot's 1 ms reference
(``sagabot.evolution.fidelity.REFERENCE``) under the same open-loop commands, without noise,
from starts within 3 of the centre (``--near-wall``: anywhere within 16, so that some meet the
wall); a setting whose physics becomes unstable is refused. The measure is the mean over robots
and timesteps of the distance between the two robots' centres plus the body's radius times
their heading difference (how far the rim is off), arena units; today's wheeled default is
measured beside it.

    .venv/bin/python -m tests.planar_fit --substeps 10 [--robots 96] [--steps 30] [--rounds 4]
    .venv/bin/python -m tests.planar_fit --near-wall

It prints the constants it found; they are written into planar.py by hand.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from sagabot.evolution.fidelity import REFERENCE
from sagabot.model.params import ROBOT_RADIUS, WorldParams
from sagabot.model.spec import planar
from sagabot.model.world import World, WorldDiverged

#: The constants fitted, and the first step of each in the search.
FITTED = {
    "PLANAR_LINEAR_INERTIA": 0.1,
    "PLANAR_YAW_INERTIA": 0.1,
    "PLANAR_LINEAR_DAMPING": 0.2,
    "PLANAR_YAW_DAMPING": 1e-4,
    "PLANAR_GRIP": 4.0,
    "PLANAR_ROLLING_RADIUS": 0.004,
    "PLANAR_TRACK": 0.01,
}
QUIET = {"motor_noise": 0.0, "motion_noise": 0.0}


def commands(
    robots: int, steps: int, seed: int, reach: float = 3.0
) -> tuple[np.ndarray, np.ndarray]:
    """Start poses within ``reach`` of the centre and (steps, robots, 2) commands held for 3
    timesteps."""
    rng = np.random.default_rng(seed)
    held = np.repeat(rng.uniform(-1, 1, (-(-steps // 3), robots, 2)), 3, axis=0)[:steps]
    radius = np.sqrt(rng.uniform(0, reach**2, robots))
    angle = rng.uniform(-np.pi, np.pi, robots)
    heading = rng.uniform(-np.pi, np.pi, robots)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), heading]), held


def trajectories(config: WorldParams, starts: np.ndarray, held: np.ndarray) -> np.ndarray:
    """(steps, robots, 3) poses under the commands, open loop."""
    world = World(len(starts), config=config, nthread=1)
    world.reset(starts, np.full(len(starts), 15.0), np.arange(len(starts), dtype=np.uint64))
    poses = []
    for motors in held:
        world.step(motors)
        poses.append(world.poses())
    return np.array(poses)


def error(poses: np.ndarray, reference: np.ndarray) -> float:
    """Mean centre distance plus ROBOT_RADIUS times the mean heading difference."""
    distance = np.linalg.norm(poses[..., :2] - reference[..., :2], axis=-1)
    turn = np.abs(np.angle(np.exp(1j * (poses[..., 2] - reference[..., 2]))))
    return float(distance.mean() + ROBOT_RADIUS * turn.mean())


def fit(
    robots: int,
    steps: int,
    rounds: int,
    substeps: int | None = None,
    reach: float = 3.0,
    seed: int = 1993,
) -> dict[str, float]:
    starts, held = commands(robots, steps, seed, reach)
    reference = trajectories(WorldParams(**REFERENCE, **QUIET), starts, held)
    default = error(trajectories(WorldParams(**QUIET), starts, held), reference)
    world = WorldParams(drive="planar", substeps=substeps, **QUIET)

    def measure(values: dict[str, float]) -> float:
        for name, value in values.items():
            setattr(planar, name, value)
        try:
            return error(trajectories(world, starts, held), reference)
        except WorldDiverged:
            return math.inf

    values = {name: getattr(planar, name) for name in FITTED}
    best = measure(values)
    print(f"wheels default {default:.4f}; planar as it is {best:.4f}")
    steps_of = dict(FITTED)
    for round_ in range(rounds):
        for name in FITTED:
            for sign in (1, -1):
                while True:
                    trial = dict(values)
                    trial[name] = max(0.0, values[name] + sign * steps_of[name])
                    found = measure(trial)
                    if found >= best - 1e-5:
                        break
                    best, values = found, trial
        print(f"round {round_ + 1}: {best:.4f}  {values}")
        steps_of = {k: v / 2 for k, v in steps_of.items()}
    measure(values)
    held_out = commands(robots, steps, seed + 1, reach)
    reference = trajectories(WorldParams(**REFERENCE, **QUIET), *held_out)
    wheels = error(trajectories(WorldParams(**QUIET), *held_out), reference)
    flat = error(trajectories(world, *held_out), reference)
    print(f"held-out commands: wheels default {wheels:.4f}, planar {flat:.4f}")
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=96)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--substeps", type=int, help="the planar drive's (default: its own)")
    parser.add_argument("--near-wall", action="store_true", help="starts within 16, not 3")
    args = parser.parse_args()
    reach = 16.0 if args.near_wall else 3.0
    values = fit(args.robots, args.steps, args.rounds, args.substeps, reach)
    for name, value in values.items():
        print(f"{name} = {value:.6g}")


if __name__ == "__main__":
    main()
