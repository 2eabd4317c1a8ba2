"""CMA-ES tunes the weights of a small fixed-topology recurrent network on the vector environment,
at SAGA's evaluation budget: 60 candidates a generation, each scored as SAGA scores an
individual, the worst E of 8 trials from fresh starts near the wall, so that a generation is one
episode of 480 robots stepped as one batch; at the end, the best network and CMA-ES's final mean
on 480 fresh trials each.

    python examples/cma_network.py [--generations 20] [--seed 1]

Needs the gym extra (``pip install 'sagabot[gym]'``: Gymnasium and cma). The network: the 8
observations and a bias feed 4 tanh hidden units, which also see their own previous outputs; the
hidden units and a bias feed the 2 wheels through tanh. The eyes are the environment's (30
degrees off the midline, 72 degrees acceptance); unlike SAGA, nothing evolves them.
"""

from __future__ import annotations

import argparse
import time

import cma
import gymnasium
import numpy as np

from sagabot.gym import ENV_ID

#: SAGA's population and trials per individual (configs/fixed_height.toml).
POPULATION = 60
TRIALS = 8
INPUTS, HIDDEN, OUTPUTS = 8, 4, 2
SHAPES = {
    "input": (INPUTS + 1, HIDDEN),
    "recurrent": (HIDDEN, HIDDEN),
    "output": (HIDDEN + 1, OUTPUTS),
}
WEIGHTS = sum(a * b for a, b in SHAPES.values())
#: CMA-ES's initial step size, in weight units (the tanh units saturate from about 2).
SIGMA = 1.0


class Networks:
    """P networks of the fixed topology, each running T robots: weights (P, WEIGHTS)."""

    def __init__(self, weights: np.ndarray, trials: int) -> None:
        self.layers = {}
        at = 0
        for name, shape in SHAPES.items():
            size = shape[0] * shape[1]
            layer = weights[:, at : at + size].reshape(-1, *shape)
            self.layers[name] = np.repeat(layer, trials, axis=0)  # robot p * trials + t
            at += size
        self.hidden = np.zeros((len(weights) * trials, HIDDEN))

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """(N, 2) wheel commands of N robots' (N, 8) observations; one step of the networks."""
        ones = np.ones((len(observations), 1))
        x = np.concatenate([observations, ones], axis=1)
        drive = np.einsum("ni,nih->nh", x, self.layers["input"])
        drive += np.einsum("ni,nih->nh", self.hidden, self.layers["recurrent"])
        self.hidden = np.tanh(drive)
        h = np.concatenate([self.hidden, ones], axis=1)
        return np.tanh(np.einsum("ni,nio->no", h, self.layers["output"]))


def returns(envs: gymnasium.vector.VectorEnv, weights: np.ndarray, seed: int) -> np.ndarray:
    """(P, T) the E of each of P networks' T = num_envs / P trials, from the episodes that
    ``seed`` draws: one episode of the vector environment."""
    trials = envs.num_envs // len(weights)
    networks = Networks(weights, trials)
    observations, _ = envs.reset(seed=seed)
    total = np.zeros(envs.num_envs)
    truncated = False
    while not truncated:
        observations, rewards, _, truncations, _ = envs.step(networks(observations))
        total += rewards
        truncated = truncations.all()
    return total.reshape(len(weights), trials)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--generations", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    envs = gymnasium.make_vec(
        ENV_ID, num_envs=POPULATION * TRIALS, vectorization_mode="vector_entry_point"
    )
    es = cma.CMAEvolutionStrategy(
        np.zeros(WEIGHTS), SIGMA, {"popsize": POPULATION, "seed": args.seed, "verbose": -9}
    )
    print(f"CMA-ES over {WEIGHTS} weights, {POPULATION} networks x {TRIALS} trials a generation")
    best = (-np.inf, 0, np.zeros(WEIGHTS))
    for generation in range(args.generations):
        start = time.perf_counter()
        candidates = np.array(es.ask())
        scores = returns(envs, candidates, int(rng.integers(2**31))).min(axis=1)  # SAGA's
        es.tell(list(candidates), list(-scores))  # cma minimises
        if scores.max() > best[0]:
            best = (float(scores.max()), generation, candidates[scores.argmax()])
        print(
            f"generation {generation + 1:3d}/{args.generations}  best {scores.max():6.2f}  "
            f"mean {scores.mean():6.2f}  ({time.perf_counter() - start:.1f} s)"
        )
    print(f"best fitness {best[0]:.2f} (generation {best[1]}, counting from 0)")
    # A generation's best is the luckiest of 60 noisy scores: fresh trials say what was learnt,
    # of the best network (as `sagabot replay` scores SAGA's best) and of CMA-ES's final mean.
    for name, weights in (("best network", best[2]), ("final mean network", es.result.xfavorite)):
        fresh = returns(envs, np.array([weights]), int(rng.integers(2**31)))[0]
        low, median = np.percentile(fresh, [5, 50])
        print(
            f"the {name} on {fresh.size} fresh trials: median E {median:.1f}, "
            f"5th percentile {low:.1f}, worst {fresh.min():.1f}"
        )
    envs.close()


if __name__ == "__main__":
    main()
