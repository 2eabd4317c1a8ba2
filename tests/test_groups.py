"""The trial loop's groups: robots run in groups of consecutive robots, one group's physics
stepping on a thread of its own while the next group senses and acts. Trials, scores and what
the observers see are the same, bit for bit, for any number of groups, threads and workers."""

import threading

import numpy as np
import pytest

from sagabot.evolution.bench import bench_evaluation
from sagabot.evolution.controller.batch import evolved, from_networks, hand_written
from sagabot.evolution.controller.genotype import decode, random_genotype
from sagabot.evolution.controller.network import NetworkParams
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.executors.local import LocalExecutor
from sagabot.evolution.source import load_genotype
from sagabot.evolution.task import Task, TrialParams
from sagabot.evolution.trial import Observer, TraceRecorder, run_trial
from sagabot.hal.api import BackendClosed, HalError, HalFault
from sagabot.hal.sim import SimBackend
from sagabot.model.world import World, WorldDiverged
from tests.test_transfer import EVOLVED

FIELDS = ("poses", "tactile", "photo", "motors", "scores", "activity")


@pytest.fixture(scope="module")
def generation():
    """Seven genotypes of different sizes (random ones, the example's), 4 trials each at
    random wall heights: 28 robots, so that groups cut across individuals."""
    rng = np.random.default_rng(12)
    genotypes = [random_genotype(rng, bits=bits) for bits in (400, 1000, 1000, 2000, 3000, 1000)]
    genotypes.insert(3, load_genotype(EVOLVED)[0])
    task = Task(TrialParams(trials=4, steps=40, wall_height=None))
    return genotypes, task, task.draw(rng, len(genotypes))


def test_scores_are_identical_for_any_groups_threads_and_workers(generation):
    genotypes, task, draws = generation
    n = draws.seeds.size
    whole = evaluate(genotypes, draws, task=task, groups=1)
    for nthread in (1, 2):
        with SimBackend(n, nthread=nthread) as robots:
            for groups in (1, 2, 3, 5, n):
                scores = evaluate(genotypes, draws, task=task, backend=robots, groups=groups)
                assert (scores == whole).all(), (nthread, groups)
    with LocalExecutor(2) as executor:
        scores = executor.evaluate(genotypes, draws, task=task, params=NetworkParams())
    assert (scores == whole).all()


def trace_in_groups(controller, draws, task, groups, observers=()):
    with SimBackend(draws.seeds.size) as robots:
        return run_trial(robots, controller(), task, draws, observers=observers, groups=groups)


@pytest.mark.parametrize("kind", ["evolved", "lesioned", "hand-written"])
def test_a_trial_in_groups_is_the_trial_run_whole(generation, kind):
    genotypes, task, draws = generation
    keys = draws.network_keys()
    one = [genotypes[3]] * len(genotypes)  # one network everywhere: the trace has activity
    silenced = np.zeros((len(genotypes), 8), dtype=bool)
    silenced[::2, 6] = True  # the left photoreceptor of every other network
    controller = {
        "evolved": lambda: evolved(one, keys, trials=4),
        "lesioned": lambda: from_networks(
            *zip(*[decode(g) for g in genotypes], strict=True), keys, trials=4, silenced=silenced
        ),
        "hand-written": lambda: hand_written(draws.seeds.size),
    }[kind]
    whole = trace_in_groups(controller, draws, task, 1)
    assert (whole.activity is not None) == (kind == "evolved")
    for groups in (2, 3, 6):
        trace = trace_in_groups(controller, draws, task, groups)
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(trace, field), getattr(whole, field), field)


class Calls(Observer):
    """Keeps every call an observer gets, with what it was given."""

    def __init__(self):
        self.calls = []

    def sensed(self, t, sensors):
        self.calls.append(("sensed", t, sensors.tactile.copy(), sensors.photo.copy()))

    def stepped(self, step):
        self.calls.append(("stepped", step.t, step.pose, step.scores, np.asarray(step.motors)))

    def ended(self):
        self.calls.append(("ended",))


def test_observers_see_the_same_calls_in_the_same_order_in_any_groups(generation):
    genotypes, task, draws = generation
    keys = draws.network_keys()
    seen = {}
    for groups in (1, 4):
        calls = Calls()
        trace_in_groups(lambda: evolved(genotypes, keys, trials=4), draws, task, groups, [calls])
        seen[groups] = calls.calls
    assert len(seen[1]) == 2 * task.steps + 1
    for a, b in zip(seen[1], seen[4], strict=True):
        assert a[:2] == b[:2]
        for x, y in zip(a[2:], b[2:], strict=True):
            np.testing.assert_array_equal(x, y)


def stepping_threads():
    return [t for t in threading.enumerate() if t.name.startswith("sagabot-step")]


class Watch(Observer):
    """Notes at each ``sensed`` whether some robots are stepping on a thread of their own."""

    def __init__(self, *, live):
        self.live = live
        self.background = []

    def sensed(self, t, sensors):
        self.background.append(bool(stepping_threads()))


def test_an_observer_that_reads_the_backend_keeps_the_robots_in_one_group(generation):
    _, task, draws = generation
    for live in (True, False):
        watch = Watch(live=live)
        trace_in_groups(lambda: hand_written(draws.seeds.size), draws, task, 4, [watch])
        assert watch.background == [not live] * task.steps


def test_a_group_whose_step_fails_in_the_background_ends_the_trial(generation, monkeypatch):
    _, task, draws = generation
    step = World.step
    second = []  # the second group's steps

    def diverge_late(world, motors, rows=slice(None)):
        if rows.start:
            second.append(rows)
            if len(second) == 6:
                raise WorldDiverged(np.array([rows.start]), world.steps)
        step(world, motors, rows)

    monkeypatch.setattr(World, "step", diverge_late)
    recorder = TraceRecorder()
    with pytest.raises(HalFault, match="unstable"):
        trace_in_groups(lambda: hand_written(draws.seeds.size), draws, task, 2, [recorder])
    assert recorder.steps == 5, "the timesteps every group finished"
    assert not stepping_threads(), "the stepping thread is gone"


def test_a_part_of_the_sim_backend_is_its_robots():
    rng = np.random.default_rng(4)
    with SimBackend(6) as robots:
        robots.set_eyes(rng.uniform(0.2, 2.5, 6), rng.uniform(0.1, 1.5, 6))
        robots.reset(np.column_stack([rng.uniform(-9, 9, (6, 2)), rng.uniform(-3, 3, 6)]))
        part = robots.part(2, 5)
        assert part.n == 3 and part.control_dt == robots.control_dt
        whole = robots.read()
        np.testing.assert_array_equal(part.read().photo, whole.photo[2:5])
        np.testing.assert_array_equal(part.read().tactile, whole.tactile[2:5])
        np.testing.assert_array_equal(part.pose(), robots.pose()[2:5])
        with pytest.raises(HalError, match="whole backend"):
            part.reset(np.zeros((3, 3)))
        with pytest.raises(HalError, match="whole backend"):
            part.set_eyes(np.ones(3), np.ones(3))
        with pytest.raises(ValueError, match=r"start\.\.stop-1"):
            robots.part(4, 7)
    with pytest.raises(BackendClosed):
        part.read()


def test_a_controller_or_backend_that_cannot_be_split_runs_in_one_group(generation):
    _, task, draws = generation
    n = draws.seeds.size
    plain = hand_written(n)
    plain.split = None  # a function of every robot's sensors at once, say
    watch = Watch(live=False)
    trace_in_groups(lambda: plain, draws, task, 4, [watch])
    assert not any(watch.background)
    with SimBackend(2, photo_mode="camera") as robots:
        assert robots.part(0, 1) is None, "the camera renders the whole batch"


def test_the_evaluation_bench_times_physics_evaluation_and_the_pipeline_of_each_drive():
    results = bench_evaluation(2, rounds=1, steps=3)
    assert list(results) == ["wheels", "planar"]
    for result in results.values():
        assert result.robots == 16 and result.pipelined_groups == 2
        seconds = (
            result.physics_seconds,
            result.evaluation_seconds,
            result.pipelined_seconds,
            result.random_seconds,
        )
        assert min(seconds) > 0


def test_replaying_a_trials_motor_commands_steps_the_same_physics():
    """What the evaluation bench's physics-only rounds rest on: the physics does not depend on
    the sensing, so the trial's recorded commands, replayed open loop from the same reset,
    give the trial's poses bit for bit."""
    task = Task(TrialParams(steps=12, trials=2))
    rng = np.random.default_rng(4)
    genotypes = [random_genotype(rng) for _ in range(3)]
    draws = task.draw(rng, 3)
    with SimBackend(6) as robots:
        recorder = TraceRecorder(activity=False)
        evaluate(genotypes, draws, task=task, backend=robots, observers=[recorder])
        trace = recorder.trace()
        assert np.abs(trace.motors).max() > 0, "the networks drive"
        robots.reset(draws.poses.reshape(6, 3), seeds=draws.seeds.reshape(6))
        for t, command in enumerate(trace.motors):
            robots.drive(command)
            robots.step()
            np.testing.assert_array_equal(robots.pose(), trace.poses[t + 1])
