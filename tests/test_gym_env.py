"""sagabot/ArenaCentre-v0, one robot: Gymnasium's own checker, registration, the spaces, the
reward (its return is E), truncation, the options, seeding and rendering."""

import importlib.util
import os
import shutil
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import sagabot.gym
from sagabot.evolution.task import FitnessParams, Task, TrialParams
from sagabot.gym.env import ArenaCentreEnv
from sagabot.gym.options import ACCEPT, MOUNT
from sagabot.gym.spaces import OBSERVATION_NAMES
from sagabot.model.params import MAX_CENTRE_DISTANCE

ID = sagabot.gym.ENV_ID
STEPS = 12


def episode(env, actions, *, seed=None, options=None):
    """Observations (T + 1, 8), rewards (T,), truncations (T,) and infos of one episode."""
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, truncations, infos = [obs], [], [], [info]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        assert terminated is False
        observations.append(obs)
        rewards.append(reward)
        truncations.append(truncated)
        infos.append(info)
    return np.array(observations), np.array(rewards), truncations, infos


@pytest.fixture
def env():
    made = gymnasium.make(ID, steps=STEPS)
    yield made
    made.close()


def test_gymnasium_check_env_passes_render_check_included():
    env = gymnasium.make(ID, render_mode="rgb_array", steps=STEPS, render_size=64)
    try:
        check_env(env.unwrapped)
    finally:
        env.close()


def test_gymnasium_makes_it_from_the_id_without_sagabot_imported_first(tmp_path):
    probe = (
        "import sys, gymnasium\n"
        "assert 'sagabot' not in sys.modules\n"
        f"env = gymnasium.make('sagabot.gym:{ID}')\n"
        f"envs = gymnasium.make_vec('sagabot.gym:{ID}', num_envs=2, "
        "vectorization_mode='vector_entry_point')\n"
        "print(type(env.unwrapped).__name__, type(envs).__name__, env.reset(seed=0)[0].shape)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["ArenaCentreEnv", "ArenaCentreVectorEnv", "(8,)"]


def test_importing_sagabot_gym_registers_the_id_and_imports_no_mujoco(tmp_path):
    probe = (
        "import sys, gymnasium, sagabot.gym\n"
        f"print('{ID}' in gymnasium.registry, 'mujoco' in sys.modules)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["True", "False"]


def test_observation_is_tactile_bits_then_photoreceptor_levels_and_action_two_wheels(env):
    space = env.observation_space
    assert space == gymnasium.spaces.Box(0, 1, (8,), np.float32)
    assert env.action_space == gymnasium.spaces.Box(-1, 1, (2,), np.float32)
    assert OBSERVATION_NAMES == (
        "FB",
        "BB",
        "FRW",
        "BRW",
        "BLW",
        "FLW",
        "photo_left",
        "photo_right",
    )
    forward = np.ones((STEPS, 2))
    observations, _, _, _ = episode(env, forward, seed=0, options={"start": (15, 0, 0)})
    assert set(np.unique(observations[:, :6])) <= {0.0, 1.0}
    assert observations[:, :6].any(), "driving into the wall touches it"
    levels = observations[:, 6:] * 16
    assert np.array_equal(levels, np.round(levels))


def test_return_is_e_of_the_poses_and_the_episode_truncates_after_its_steps(env):
    actions = np.random.default_rng(0).uniform(-1, 1, (STEPS, 2))
    _, rewards, truncations, infos = episode(env, actions, seed=3)
    poses = np.array([info["pose"] for info in infos[1:]])
    assert np.array_equal(rewards, Task().pose_scores(poses))
    assert truncations == [False] * (STEPS - 1) + [True]
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(actions[0])


def test_one_hundred_steps_by_default():
    env = gymnasium.make(ID)
    env.reset(seed=0)
    truncated, steps = False, 0
    while not truncated:
        truncated = env.step(np.zeros(2))[3]
        steps += 1
    assert steps == 100


def test_the_fitness_constants_make_the_reward():
    env = gymnasium.make(ID, steps=STEPS, fitness=FitnessParams(s=4.0))
    _, rewards, _, infos = episode(env, np.zeros((STEPS, 2)), seed=1)
    r = np.hypot(*np.array([info["pose"][:2] for info in infos[1:]]).T) / MAX_CENTRE_DISTANCE
    assert np.allclose(rewards, np.exp(-4.0 * r * r), rtol=0, atol=1e-15)


def test_the_same_seed_gives_the_same_episode_and_another_seed_another(env):
    actions = np.random.default_rng(1).uniform(-1, 1, (STEPS, 2))
    first = episode(env, actions, seed=7)
    again = episode(env, actions, seed=7)
    other = episode(env, actions, seed=8)
    assert data_equivalence(first, again, exact=True)
    assert not np.array_equal(first[0], other[0])


def test_the_start_and_the_noise_seed_come_from_np_random(env):
    _, info = env.reset(seed=5)
    rng = np.random.default_rng(5)
    one_trial = Task(TrialParams(trials=1))
    draws = one_trial.draw(rng, 1)
    assert np.array_equal(info["start"], draws.poses[0, 0])
    assert info["noise_seed"] == draws.seeds[0, 0]
    # The next episode draws on from the same generator.
    _, info = env.reset()
    assert np.array_equal(info["start"], one_trial.draw(rng, 1).poses[0, 0])


def test_reset_options_last_one_episode_and_make_keywords_every_episode():
    env = gymnasium.make(ID, steps=STEPS, wall_height=30.0, start=(0.0, 0.0, 1.0))
    _, info = env.reset(seed=0)
    assert info["wall_height"] == 30.0 and np.array_equal(info["start"], (0.0, 0.0, 1.0))
    _, info = env.reset(options={"wall_height": 8.0, "start": "near_wall"})
    assert info["wall_height"] == 8.0 and 14 <= np.hypot(*info["start"][:2]) <= 17
    _, info = env.reset()
    assert info["wall_height"] == 30.0 and np.array_equal(info["start"], (0.0, 0.0, 1.0))


def test_a_varying_wall_height_is_drawn_in_its_range_each_episode():
    env = gymnasium.make(ID, steps=STEPS, wall_height=(5.0, 40.0))
    heights = [env.reset(seed=s)[1]["wall_height"] for s in range(20)]
    assert all(5 <= h <= 40 for h in heights) and len(set(heights)) == 20
    varying = Task(TrialParams(trials=1, wall_height=None, wall_range=(5.0, 40.0)))
    assert heights[0] == varying.draw(np.random.default_rng(0), 1).wall_heights[0, 0]


def test_the_eyes_are_the_options_and_see_what_they_are_set_to():
    env = gymnasium.make(ID, steps=STEPS)
    assert np.allclose(env.unwrapped.options.mount, MOUNT)
    assert np.allclose(env.unwrapped.options.accept, ACCEPT)
    # Facing the wall from close by, a narrow eye looking ahead sees only wall (black), and an
    # eye looking back across the arena sees the floor and ceiling (white).
    start = {"start": (16.0, 0.0, 0.0)}
    ahead, _ = env.reset(seed=0, options={**start, "mount": 0.1, "accept": 0.1})
    behind, _ = env.reset(seed=0, options={**start, "mount": 3.0, "accept": 0.5})
    assert ahead[6:].max() == 0.0
    assert behind[6:].min() > 0.0


def test_without_noise_the_noise_seed_changes_nothing_and_with_it_everything():
    actions = np.random.default_rng(2).uniform(-1, 1, (STEPS, 2))
    quiet = gymnasium.make(ID, steps=STEPS, motor_noise=0.0, motion_noise=0.0)
    noisy = gymnasium.make(ID, steps=STEPS)
    start = {"start": (10.0, 0.0, 0.0)}
    a = episode(quiet, actions, seed=0, options={**start, "noise_seed": 1})[1]
    b = episode(quiet, actions, seed=0, options={**start, "noise_seed": 2})[1]
    c = episode(noisy, actions, seed=0, options={**start, "noise_seed": 1})[1]
    d = episode(noisy, actions, seed=0, options={**start, "noise_seed": 2})[1]
    assert np.array_equal(a, b)
    assert not np.array_equal(c, d)
    # Noise as a reset option: that episode's world, then the environment's again.
    e = episode(
        noisy,
        actions,
        seed=0,
        options={**start, "noise_seed": 1, "motor_noise": 0.0, "motion_noise": 0.0},
    )[1]
    assert np.array_equal(e, a)
    assert np.array_equal(episode(noisy, actions, seed=0, options={**start, "noise_seed": 1})[1], c)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"start": (19.0, 0.0, 0.0)}, "start"),
        ({"start": "centre"}, "start must be 'near_wall'"),
        ({"wall_height": 50.0}, "wall heights must lie in"),
        ({"wall_height": (30.0, 10.0)}, "wall heights must lie in"),
        ({"mount": 4.0}, "mount must be <="),
        ({"accept": 0.0}, "accept must be >="),
        ({"motor_noise": 2.0}, "motor_noise must be in"),
        ({"noise_seed": -1}, "noise_seed"),
        ({"speed": 1.0}, "unknown option"),
    ],
)
def test_bad_options_are_refused_naming_the_option(env, options, message):
    with pytest.raises(ValueError, match=message):
        env.reset(options=options)


def test_bad_actions_are_refused_and_large_ones_clipped(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
        env.step(np.zeros(3))
    big = episode(env, [(5.0, -5.0)] * 3, seed=0)[1]
    clipped = episode(env, [(1.0, -1.0)] * 3, seed=0)[1]
    assert np.array_equal(big, clipped)


def test_rgb_array_renders_the_episode_so_far():
    env = gymnasium.make(ID, render_mode="rgb_array", steps=STEPS, render_size=128)
    env.reset(seed=0, options={"start": (-12.0, 0.0, 0.0)})
    first = env.render()
    for _ in range(STEPS):
        env.step(np.ones(2))
    last = env.render()
    env.close()
    assert first.shape == last.shape == (128, 128, 3) and first.dtype == np.uint8
    assert not np.array_equal(first, last), "the robot moved and left a trail"


def test_human_rendering_without_a_display_says_so(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert ArenaCentreEnv().metadata["render_modes"] == ["rgb_array"]
    with pytest.raises(RuntimeError, match="needs a display"):
        gymnasium.make(ID, render_mode="human")


@pytest.fixture
def x_display(monkeypatch):
    """A virtual X display (Xvfb) for this test, as DISPLAY."""
    if shutil.which("Xvfb") is None or importlib.util.find_spec("tkinter") is None:
        pytest.skip("Xvfb or tkinter is not installed (apt-get install xvfb python3-tk)")
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "320x240x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as numbers:
        number = numbers.readline().strip()  # written once the server accepts connections
    try:
        assert number, "Xvfb did not start"
        monkeypatch.setenv("DISPLAY", f":{number}")
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=30)


def test_human_rendering_shows_every_step_in_a_window_where_there_is_a_display(x_display):
    env = gymnasium.make(ID, render_mode="human", steps=3, render_size=96)
    assert "human" in env.metadata["render_modes"]
    window = env.unwrapped._window
    env.reset(seed=0)
    assert env.render() is None
    for _ in range(3):
        env.step(np.ones(2))
    shown, latest = window._image, env.unwrapped._frames.frame()
    assert (shown.width(), shown.height()) == (96, 96)
    for x, y in ((0, 0), (48, 48), (20, 70)):
        assert shown.get(x, y) == tuple(latest[y, x]), (x, y)
    env.close()
    assert window.closed
