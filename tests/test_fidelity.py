"""Physics settings: they reach the compiled model, and the fidelity bench holds each to a fine
reference and picks the cheapest that is no further from it than the default."""

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from sagabot.evolution.fidelity import (
    SettingResult,
    bench_fidelity,
    cheapest_holding,
    format_table,
    holds,
)
from sagabot.model.mjcf import build_model
from sagabot.model.params import WorldParams


def compiled(**overrides):
    return build_model(WorldParams(**overrides))


def test_the_physics_options_reach_the_compiled_model():
    m = compiled(
        substeps=20,
        integrator="RK4",
        solver="CG",
        cone="elliptic",
        solver_iterations=7,
        solver_tolerance=1e-5,
        disabled=("equality", "clampctrl"),
    )
    assert m.opt.timestep == pytest.approx(0.005)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_CG
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert (m.opt.iterations, m.opt.tolerance) == (7, pytest.approx(1e-5))
    flags = mujoco.mjtDisableBit
    assert m.opt.disableflags == flags.mjDSBL_EQUALITY | flags.mjDSBL_CLAMPCTRL
    default = compiled()
    assert default.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert default.opt.disableflags == 0


@pytest.mark.parametrize(("shape", "contacts"), [("cylinder", 2), ("sphere", 1)])
def test_wheel_shape_sets_the_contacts_each_wheel_makes_with_the_floor(shape, contacts):
    model = compiled(wheel_shape=shape)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=50)
    names = [model.geom(int(g)).name for g in data.contact.geom[: data.ncon].ravel()]
    assert names.count("wheel_left") == contacts
    assert names.count("wheel_right") == contacts
    assert names.count("floor") == data.ncon  # it rests on its wheels and castors only


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("integrator", "Verlet"),
        ("solver", "Jacobi"),
        ("cone", "round"),
        ("wheel_shape", "cube"),
        ("solver_iterations", 0),
        ("solver_tolerance", -1.0),
        ("disabled", ("gravity",)),
        ("disabled", "equality"),
    ],
)
def test_bad_physics_options_are_named(field, value):
    with pytest.raises(ValueError, match=f"WorldParams.{field}"):
        WorldParams(**{field: value})


def result(name, microseconds, distance, overrides=None, cheaper_rounds=5, **measures):
    """A setting's result, its cost against a default of 100 µs, timed in 5 rounds."""
    values = {
        "mean_distance": distance,
        "max_distance": 2.0,
        "mean_score_change": 0.5,
        "touch_agreement": 0.99,
        "touch_overlap": 0.8,
    } | measures
    timing = {"cost": microseconds / 100.0, "cheaper_rounds": cheaper_rounds, "rounds": 5}
    overrides = {"x": 1} if overrides is None else overrides
    return SettingResult(name, overrides, microseconds, **timing, **values)


def test_the_cheapest_setting_no_further_from_the_reference_on_every_measure_is_picked():
    default = result("default", 100.0, 0.2, overrides={}, cheaper_rounds=0)
    closer_dearer = result("fine", 200.0, 0.1, cheaper_rounds=0)
    cheap_but_worse_touch = result("cheap", 40.0, 0.1, touch_overlap=0.7)
    cheaper_holding = result("better", 60.0, 0.2)
    results = [default, closer_dearer, cheap_but_worse_touch, cheaper_holding]
    assert holds(closer_dearer, default) and not holds(cheap_but_worse_touch, default)
    assert cheapest_holding(results) is cheaper_holding
    assert cheapest_holding([default, cheap_but_worse_touch]) is default
    unstable = dataclasses.replace(cheaper_holding, failed="unstable")
    assert cheapest_holding([default, unstable]) is default


def test_a_setting_cheaper_in_only_some_rounds_is_not_picked():
    """On a busy machine a setting that costs the same as the default can come out a little
    cheaper by its median: it must have been cheaper in every round to be picked."""
    default = result("default", 100.0, 0.2, overrides={}, cheaper_rounds=0)
    same_physics = result("flags off", 85.0, 0.2, cheaper_rounds=4)
    assert holds(same_physics, default)
    assert cheapest_holding([default, same_physics]) is default
    table = format_table({"microseconds": 1800.0}, [default, same_physics])
    assert "| flags off | 85.0 | 0.85 | 4 of 5 |" in table[3]
    assert table[-1] == (
        "cheapest that holds: default (no setting that holds was cheaper in every round)"
    )
    truly = dataclasses.replace(same_physics, cheaper_rounds=5)
    assert cheapest_holding([default, truly]) is truly
    assert format_table({"microseconds": 1800.0}, [default, truly])[-1] == (
        "cheapest that holds: flags off (0.85 of the default's cost, cheaper in 5 of 5 rounds)"
    )


def test_finer_substeps_come_closer_to_the_reference():
    reference = {"substeps": 40, "integrator": "RK4"}
    candidates = {"default": {}, "substeps 20": {"substeps": 20}, "substeps 4": {"substeps": 4}}
    cost, results = bench_fidelity(candidates, starts=6, rounds=1, reference_settings=reference)
    default, fine, coarse = results
    assert fine.mean_distance < default.mean_distance < coarse.mean_distance
    assert cost["microseconds"] > 0 and all(r.microseconds > 0 for r in results)
    assert set(default.per_controller) == {"hand-written", "evolved", "random networks"}
    for r in results:
        assert 0 < r.touch_agreement <= 1 and 0 <= r.touch_overlap <= 1
        assert np.isfinite(r.mean_score_change) and not r.failed
    table = format_table(cost, results)
    assert table[2].startswith("| default |") and "| 1.00 | - |" in table[2]
    assert default.cost == 1.0 and default.cheaper_rounds == 0 and default.rounds == 1
    assert table[-1].startswith("cheapest that holds: ")


def test_a_setting_whose_physics_blows_up_is_reported_not_raised(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the working dir
    candidates = {"default": {}, "unstable": {"substeps": 1, "disabled": ("refsafe",)}}
    evolved = Path(__file__).resolve().parents[1] / "examples" / "evolved"
    cost, results = bench_fidelity(
        candidates,
        starts=4,
        rounds=1,
        reference_settings={"substeps": 20},
        evolved_path=evolved,
    )
    assert not results[0].failed
    assert "unstable" in results[1].failed
    assert "unstable" in format_table(cost, results)[3]


def test_the_candidates_must_include_the_default():
    with pytest.raises(ValueError, match="must include the default"):
        bench_fidelity({"coarse": {"substeps": 4}}, starts=2)
