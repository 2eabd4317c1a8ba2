"""Physics settings: they reach the compiled model, and the fidelity bench holds each to a fine
reference and picks the cheapest that is no further from it than the default."""

import dataclasses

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
from sagabot.model.mjcf import build_mjcf
from sagabot.model.params import WorldParams


def compiled(**overrides):
    return mujoco.MjModel.from_xml_string(build_mjcf(WorldParams(**overrides)))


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


def result(name, microseconds, distance, overrides=None, **measures):
    values = {
        "mean_distance": distance,
        "max_distance": 2.0,
        "mean_score_change": 0.5,
        "touch_agreement": 0.99,
        "touch_overlap": 0.8,
    } | measures
    return SettingResult(name, {"x": 1} if overrides is None else overrides, microseconds, **values)


def test_the_cheapest_setting_no_further_from_the_reference_on_every_measure_is_picked():
    default = result("default", 100.0, 0.2, overrides={})
    closer_dearer = result("fine", 200.0, 0.1)
    cheap_but_worse_touch = result("cheap", 40.0, 0.1, touch_overlap=0.7)
    cheaper_holding = result("better", 60.0, 0.2)
    results = [default, closer_dearer, cheap_but_worse_touch, cheaper_holding]
    assert holds(closer_dearer, default) and not holds(cheap_but_worse_touch, default)
    assert cheapest_holding(results) is cheaper_holding
    assert cheapest_holding([default, cheap_but_worse_touch]) is default
    unstable = dataclasses.replace(cheaper_holding, failed="unstable")
    assert cheapest_holding([default, unstable]) is default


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
    assert table[2].startswith("| default |") and "| default |" in table[2]
    assert table[-1].startswith("cheapest that holds: ")


def test_a_setting_whose_physics_blows_up_is_reported_not_raised():
    candidates = {"default": {}, "unstable": {"substeps": 1, "disabled": ("refsafe",)}}
    cost, results = bench_fidelity(
        candidates, starts=4, rounds=1, reference_settings={"substeps": 20}
    )
    assert not results[0].failed
    assert "unstable" in results[1].failed
    assert "unstable" in format_table(cost, results)[3]


def test_the_candidates_must_include_the_default():
    with pytest.raises(ValueError, match="must include the default"):
        bench_fidelity({"coarse": {"substeps": 4}}, starts=2)
