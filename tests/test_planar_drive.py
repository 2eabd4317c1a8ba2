"""The planar drive: the wheeled robot's body on planar joints, with no floor and no gravity;
the same eyes, touch and wall; chosen by ``[world] drive`` and evaluated on it."""

import mujoco
import numpy as np
import pytest

from sagabot.evolution.config import load_config
from sagabot.evolution.controller.genotype import random_genotype
from sagabot.evolution.evaluate import evaluate
from sagabot.evolution.executors.local import LocalExecutor
from sagabot.evolution.task import Task
from sagabot.hal.sim import SimBackend
from sagabot.model.mjcf import arena_geom_ids, build_model
from sagabot.model.params import DRIVE_PHYSICS, WorldParams
from sagabot.model.world import World

PLANAR = WorldParams(drive="planar")


def test_the_planar_robot_has_planar_joints_no_gravity_and_its_own_physics():
    model = build_model(PLANAR)
    root = [model.joint(name) for name in ("root_x", "root_y", "root_yaw")]
    kinds = [int(j.type[0]) for j in root]
    slide, hinge = int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE)
    assert kinds == [slide, slide, hinge]
    assert [int(j.qposadr[0]) for j in root] == [0, 1, 2]
    assert np.all(model.opt.gravity == 0)
    substeps, integrator = DRIVE_PHYSICS["planar"]
    assert model.opt.timestep == pytest.approx(PLANAR.control_dt / substeps)
    assert model.opt.integrator == getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    assert PLANAR.physics_substeps == substeps
    wheels = build_model(WorldParams())
    assert wheels.opt.timestep == pytest.approx(0.01)  # the wheels keep theirs: 10 of 10 ms
    # Same arena, body, whiskers and sensors: only the drive's parts differ.
    assert model.nsensor == wheels.nsensor == 6
    assert {model.geom(i).name for i in range(model.ngeom)} == {
        wheels.geom(i).name for i in range(wheels.ngeom)
    } - {"castor_front", "castor_back", "wheel_left", "wheel_right"}


def test_the_planar_robot_touches_only_the_wall():
    """Driven out into the wall from anywhere, its only contacts are with the wall, and its
    front bumper feels it at every step once there."""
    model = build_model(PLANAR)
    walls = set(arena_geom_ids(model)[0].tolist())
    for heading in np.linspace(-np.pi, np.pi, 7, endpoint=False):
        data = mujoco.MjData(model)
        data.qpos[:3] = 0.14 * np.cos(heading), 0.14 * np.sin(heading), heading
        data.ctrl[:2] = PLANAR.wheel_speed_max
        pressed, touched = [], 0
        for step in range(40):
            mujoco.mj_step(model, data, nstep=PLANAR.physics_substeps)
            for contact in data.contact[: data.ncon]:
                assert walls & {int(contact.geom1), int(contact.geom2)}
                touched += 1
            if step >= 15:
                pressed.append(data.sensor("FB").data[0] > 0)
        assert touched > 0 and all(pressed)


def test_both_drives_see_the_same_at_the_same_poses():
    n = 32
    rng = np.random.default_rng(4)
    poses = np.column_stack(
        [rng.uniform(-12, 12, n), rng.uniform(-12, 12, n), rng.uniform(-np.pi, np.pi, n)]
    )
    mount, accept, heights = (
        rng.uniform(0, np.pi, n),
        rng.uniform(0.1, 1.5, n),
        rng.uniform(5, 40, n),
    )
    seen = []
    for config in (WorldParams(), PLANAR):
        world = World(n, config=config, nthread=1)
        world.set_eyes(mount, accept)
        world.reset(poses, heights, np.arange(n, dtype=np.uint64))
        seen.append((world.poses(), world.photo()))
    np.testing.assert_allclose(seen[0][0], seen[1][0], atol=1e-12)
    np.testing.assert_array_equal(seen[0][1], seen[1][1])


def test_skipping_collision_away_from_the_wall_changes_nothing():
    """A planar robot that cannot reach the wall within a control timestep skips collision
    detection; the trials are bit for bit those of a world that never skips."""
    n, steps = 48, 60
    rng = np.random.default_rng(0)
    starts = np.column_stack(
        [rng.uniform(-12, 12, n), rng.uniform(-12, 12, n), rng.uniform(-np.pi, np.pi, n)]
    )
    motors = rng.uniform(-0.3, 1, (steps, n, 2))
    runs = []
    for skip in (True, False):
        world = World(n, config=PLANAR, nthread=1)
        if not skip:
            world._flags = None  # the per-robot contact switch, off: every robot collides
        world.reset(starts, np.full(n, 15.0), np.arange(n, dtype=np.uint64))
        out = []
        for command in motors:
            world.step(command)
            out.append(np.concatenate([world.poses(), world.tactile()], axis=1))
        runs.append(np.array(out))
    assert runs[0][..., 3:].any(), "some robots met the wall"
    np.testing.assert_array_equal(runs[0], runs[1])


def test_the_world_table_chooses_the_drive_the_evaluation_runs_on():
    config = load_config(None, {"world.drive": "planar", "trials.steps": 20})
    assert config.world.params() == PLANAR
    rng = np.random.default_rng(1)
    genotypes = [random_genotype(rng) for _ in range(3)]
    task = Task(config.trials, config.fitness, config.world.params())
    draws = task.draw(rng, 3)
    planar = evaluate(genotypes, draws, task=task)
    with SimBackend(draws.seeds.size, config=PLANAR) as robots:
        np.testing.assert_array_equal(evaluate(genotypes, draws, task=task, backend=robots), planar)
    wheels = evaluate(genotypes, draws, task=Task(config.trials, config.fitness))
    assert not np.array_equal(wheels, planar)
    with LocalExecutor(2) as executor:
        spread = executor.evaluate(genotypes, draws, task=task, params=config.network)
    np.testing.assert_array_equal(spread, planar)
    with (
        SimBackend(draws.seeds.size) as robots,
        pytest.raises(ValueError, match="the backend simulates another world"),
    ):
        evaluate(genotypes, draws, task=task, backend=robots)


def test_a_world_table_names_its_drives():
    with pytest.raises(Exception, match=r"world\.drive: must be one of wheels, planar, got 'legs'"):
        load_config(None, {"world.drive": "legs"})
    with pytest.raises(ValueError, match=r"WorldParams\.drive must be one of wheels, planar"):
        WorldParams(drive="legs")
