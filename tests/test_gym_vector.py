"""The vector environment: N robots stepped as one SimBackend batch, behaving exactly as
Gymnasium's own SyncVectorEnv of N single environments does, autoreset included, in every
autoreset mode; and the checks a Gymnasium vector environment must pass."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.utils.passive_env_checker import check_obs
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

import sagabot.gym
from sagabot.cli import main
from sagabot.evolution.controller.batch import evolved
from sagabot.evolution.controller.genotype import decode
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.source import load_genotype
from sagabot.evolution.task import Task, TrialDraws, TrialParams
from sagabot.evolution.trial import TraceRecorder
from sagabot.gym.episodes import EpisodeOver
from sagabot.gym.spaces import sensed
from sagabot.hal.sim import SimBackend
from tests.test_transfer import EVOLVED

ID = sagabot.gym.ENV_ID
STEPS = 5


def ours(n, mode=AutoresetMode.NEXT_STEP, **kwargs):
    return gymnasium.make_vec(
        ID, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs
    )


def gymnasiums(n, mode=AutoresetMode.NEXT_STEP, **kwargs):
    return gymnasium.make_vec(
        ID, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kwargs
    )


def transitions(envs, actions, *, seed, options=None):
    """reset's results, then every step's, as a list."""
    out = [envs.reset(seed=seed, options=options)]
    out += [envs.step(a) for a in actions]
    return out


def test_make_vec_gives_a_vector_env_stepping_64_robots_as_one_batch(monkeypatch):
    envs = ours(64)
    assert isinstance(envs, VectorEnv) and envs.num_envs == 64
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    steps = []
    real = SimBackend.step
    monkeypatch.setattr(SimBackend, "step", lambda self: (steps.append(self.n), real(self))[1])
    obs, _ = envs.reset(seed=0)
    for _ in range(3):
        obs, rewards, terminations, _, _ = envs.step(envs.action_space.sample())
    assert steps == [64, 64, 64], "one batch of 64 robots, one step call a timestep"
    assert obs.shape == (64, 8) and rewards.shape == terminations.shape == (64,)
    envs.close()


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_every_step_equals_gymnasiums_sync_vector_env_of_single_environments(mode):
    n = 3
    actions = np.random.default_rng(0).uniform(-1, 1, (2 * STEPS + 3, n, 2))
    if mode is AutoresetMode.DISABLED:
        actions = actions[:STEPS]
    kwargs = {"steps": STEPS, "wall_height": (5.0, 40.0)}
    ours_, theirs = ours(n, mode, **kwargs), gymnasiums(n, mode, **kwargs)
    got = transitions(ours_, actions, seed=42)
    want = transitions(theirs, actions, seed=42)
    for t, (a, b) in enumerate(zip(got, want, strict=True)):
        assert data_equivalence(a, b, exact=True), f"transition {t} differs: {a} != {b}"
    ended = sum(bool(step[3].all()) for step in got[1:])
    assert ended == (1 if mode is AutoresetMode.DISABLED else 2)
    # After that, a plain reset() draws on from every robot's generator, as sync's does.
    assert data_equivalence(ours_.reset(), theirs.reset(), exact=True)


def test_options_are_shaped_per_robot_and_sync_cannot_take_per_robot_ones():
    n = 4
    starts = np.array([[float(i), 0.0, 0.0] for i in range(n)])
    envs = ours(n, steps=STEPS)
    _, info = envs.reset(seed=0, options={"start": starts, "noise_seed": np.arange(n)})
    assert np.array_equal(info["start"], starts)
    assert np.array_equal(info["noise_seed"], np.arange(n))
    _, info = envs.reset(seed=0, options={"start": (1.0, 2.0, 3.0), "mount": np.linspace(0, 3, n)})
    assert np.array_equal(info["start"], np.tile((1.0, 2.0, 3.0), (n, 1)))
    assert np.allclose(envs.unwrapped._episodes.backend.world.mount, np.linspace(0, 3, n))


def test_a_population_scored_in_the_vector_env_scores_as_evaluation_does():
    genotype, config = load_genotype(EVOLVED)
    eyes, _ = decode(genotype)
    n = 4
    genotypes = [genotype] * n
    envs = ours(n, steps=30, mount=eyes.mount, accept=eyes.accept)
    obs, info = envs.reset(seed=9)
    draws = TrialDraws(
        info["start"].reshape(n, 1, 3),
        info["wall_height"].reshape(n, 1),
        info["noise_seed"].reshape(n, 1),
    )
    controller = evolved(genotypes, draws.network_keys(), config.network)
    rewards = []
    for _ in range(30):
        obs, reward, _, _, _ = envs.step(controller(sensed(obs)))
        rewards.append(reward)
    task = Task(TrialParams(trials=1, steps=30), config.fitness)
    recorder = TraceRecorder(activity=False)
    scores = evaluate(genotypes, draws, task=task, params=config.network, observers=[recorder])
    assert np.array_equal(np.array(rewards), recorder.trace().scores)
    assert np.array_equal(np.sum(rewards, axis=0), scores[:, 0])


def test_vector_checks_spaces_observations_and_seeding():
    n = 5
    envs = ours(n, steps=STEPS)
    assert envs.single_observation_space == gymnasium.spaces.Box(0, 1, (8,), np.float32)
    assert envs.single_action_space == gymnasium.spaces.Box(-1, 1, (2,), np.float32)
    assert envs.observation_space == batch_space(envs.single_observation_space, n)
    assert envs.action_space == batch_space(envs.single_action_space, n)
    obs, info = envs.reset(seed=123)
    check_obs(obs, envs.observation_space, "reset")
    assert isinstance(info, dict)
    again, _ = envs.reset(seed=123)
    assert np.array_equal(obs, again) and obs is not again
    assert envs.np_random_seed == 123
    other, _ = envs.reset(seed=124)
    assert np.array_equal(other[:-1], obs[1:]), "seed s seeds robot i with s + i"
    step = envs.step(envs.action_space.sample())
    check_obs(step[0], envs.observation_space, "step")
    assert step[1].dtype == np.float64 and step[2].dtype == step[3].dtype == np.bool_
    envs.close()
    envs.close()
    assert envs.closed


def test_disabled_autoreset_needs_a_reset_selecting_every_robot():
    n = 3
    envs = ours(n, AutoresetMode.DISABLED, steps=2)
    envs.reset(seed=0)
    for _ in range(2):
        truncations = envs.step(np.zeros((n, 2)))[3]
    assert truncations.all()
    with pytest.raises(EpisodeOver, match="call reset"):
        envs.step(np.zeros((n, 2)))
    with pytest.raises(ValueError, match="selecting every robot"):
        envs.reset(options={"reset_mask": np.array([True, False, True])})
    envs.reset(options={"reset_mask": truncations})
    envs.step(np.zeros((n, 2)))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"render_mode": "rgb_array"}, "renders nothing"),
        ({"autoreset_mode": "Sometimes"}, "autoreset_mode must be one of"),
        ({"start": np.zeros((2, 3))}, r"start must have shape \(3, 3\)"),
    ],
)
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gymnasium.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)


def test_bad_actions_and_seeds_are_refused():
    envs = ours(3, steps=STEPS)
    with pytest.raises(ValueError, match="3 seeds"):
        envs.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="3 seeds"):
        envs.reset(seed=np.arange(3))
    assert data_equivalence(envs.reset(seed=np.int64(4)), envs.reset(seed=4), exact=True)
    envs.reset(seed=[1, None, 3])
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 2\)"):
        envs.step(np.zeros(2))


def test_sagabot_bench_gym_prints_each_contender_and_its_ratio_to_the_bare_backend(capsys):
    assert main(["bench", "gym", "--n", "3", "--rounds", "1", "--sync"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("3 robots, episodes of 100 steps")
    assert [line.split()[0] for line in lines[1:]] == ["bare", "vector", "SyncVectorEnv"]
    assert all(float(line.split("ratio")[1].split()[0]) > 0 for line in lines[1:])
