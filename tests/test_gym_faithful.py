"""The environment is sagabot's task: from the same draws, a controller's episode return is the E
that ``sagabot trial`` prints and that evaluation scores, exactly."""

import gymnasium
import numpy as np
import pytest

import sagabot.gym
from sagabot.evolution.controller.batch import evolved
from sagabot.evolution.controller.genotype import decode
from sagabot.evolution.controller.handwritten import ACCEPT, MOUNT, braitenberg
from sagabot.evolution.demo import demo_trial
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.source import load_genotype
from sagabot.evolution.task import Task, TrialDraws, TrialParams
from sagabot.gym.spaces import sensed
from tests.test_transfer import EVOLVED

ID = sagabot.gym.ENV_ID


def run_episode(env, policy, *, seed, options=None):
    """The rewards (steps,) of one episode of ``policy`` (observations (1, 8) -> (1, 2))."""
    obs, _ = env.reset(seed=seed, options=options)
    rewards, truncated = [], False
    while not truncated:
        obs, reward, _, truncated, _ = env.step(policy(obs[None])[0])
        rewards.append(reward)
    return np.array(rewards)


def test_the_hand_written_policy_returns_the_e_sagabot_trial_prints(tmp_path):
    seed = 1
    made = demo_trial(tmp_path, seed=seed)
    # ``sagabot trial --seed S`` draws its start from default_rng(S), as reset(seed=S) does,
    # and uses S itself as the noise seed.
    env = gymnasium.make(ID, mount=MOUNT, accept=ACCEPT)
    _, info = env.reset(seed=seed, options={"noise_seed": seed})
    assert np.array_equal(info["start"], made.start)
    rewards = run_episode(
        env, lambda o: braitenberg(sensed(o)), seed=seed, options={"noise_seed": seed}
    )
    trace = np.loadtxt(made.trace, delimiter=",", skiprows=1, usecols=-1)
    assert np.array_equal(np.round(rewards, 6), trace)
    assert rewards.sum() == made.score
    assert f"E = {sum(rewards):.2f}" == f"E = {made.score:.2f}" == "E = 74.08"


@pytest.mark.parametrize("seed", [0, 11])
def test_the_evolved_controller_returns_the_e_evaluation_gives_for_the_same_draws(seed):
    genotype, config = load_genotype(EVOLVED)
    eyes, _ = decode(genotype)
    task = Task(TrialParams(trials=1, steps=40), config.fitness)
    draws = task.draw(np.random.default_rng(seed), 1)
    (expected,) = evaluate([genotype], draws, task=task, params=config.network)[0]

    env = gymnasium.make(ID, mount=eyes.mount, accept=eyes.accept, steps=40)
    _, info = env.reset(seed=seed)
    replayed = TrialDraws.single(info["start"], info["wall_height"], info["noise_seed"])
    controller = evolved([genotype], replayed.network_keys(), config.network)
    rewards = run_episode(env, lambda o: controller(sensed(o)), seed=seed)
    assert rewards.sum() == expected
