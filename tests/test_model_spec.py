"""The model built with MjSpec is, field for field, the model the MJCF text used to compile to,
and its exported MJCF compiles back to it exactly.

tests/data/mjcf/*.xml are the MJCF texts that the ElementTree writer, which ``build_spec``
replaced, wrote for the configs of ``REFERENCES`` (commit 4d0f583): they pin the compiled model,
and so every trial, bit for bit.
"""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from sagabot.model.mjcf import DRIVES, build_mjcf, build_model, build_spec
from sagabot.model.params import DISABLE_FLAGS, WorldParams
from sagabot.model.spec import export

DATA = Path(__file__).parent / "data" / "mjcf"
#: The configs the reference texts were written for, by file name.
REFERENCES = {
    "default": {},
    "scale_005": {"scale": 0.05},
    "scale_002": {"scale": 0.02},
    "sphere_wheels": {"wheel_shape": "sphere"},
    "implicitfast": {"integrator": "implicitfast", "substeps": 20},
    "disabled": {"disabled": DISABLE_FLAGS},
    "cg_elliptic": {
        "solver": "CG",
        "cone": "elliptic",
        "solver_iterations": 7,
        "solver_tolerance": 1e-5,
        "disabled": ("equality", "clampctrl"),
    },
    "pgs_rk4": {"solver": "PGS", "integrator": "RK4", "substeps": 7, "control_dt": 0.07},
    "odd_body": {
        "scale": 0.013,
        "top_speed": 7.3,
        "wheel_radius": 0.7,
        "wheel_base": 3.3,
        "wheel_friction": 0.85,
        "body_mass": 0.27,
        "bumper_half_arc": math.pi / 4,
        "whisker_length": 1.7,
        "whisker_stiffness": 3e-4,
        "wall_segments": 17,
        "wall_height_max": 23.5,
        "wheel_shape": "sphere",
    },
}


def differences(a: object, b: object, prefix: str = "") -> list[str]:
    """Names of the fields in which two MjModels (or two of their structs: ``opt``, ``vis``
    and its parts, ``stat``) differ: arrays by dtype, shape and every element exactly, numbers,
    flags and texts (``names``, ``paths``) by equality."""
    found = []
    for name in dir(a):
        if name.startswith("_"):
            continue
        x, y = getattr(a, name), getattr(b, name)
        if callable(x) or isinstance(x, type):
            continue
        if isinstance(x, np.ndarray):
            same = (
                x.dtype == y.dtype
                and x.shape == y.shape
                and np.array_equal(x, y, equal_nan=x.dtype.kind == "f")
            )
        elif isinstance(x, float):
            same = x == y or (math.isnan(x) and math.isnan(y))
        elif isinstance(x, bool | int | bytes | str):
            same = x == y
        else:
            found += differences(x, y, f"{prefix}{name}.")
            continue
        if not same:
            found.append(prefix + name)
    return found


def test_the_comparison_sees_one_ulp_in_any_part_of_the_model():
    model, changed = build_model(), build_model()
    changed.geom_pos[3, 0] = np.nextafter(changed.geom_pos[3, 0], 1)
    changed.opt.timestep = np.nextafter(changed.opt.timestep, 1)
    changed.vis.headlight.ambient[0] = np.nextafter(changed.vis.headlight.ambient[0], 1)
    changed.stat.extent = np.nextafter(changed.stat.extent, 1)
    assert differences(model, build_model()) == []
    assert differences(model, changed) == [
        "geom_pos",
        "opt.timestep",
        "stat.extent",
        "vis.headlight.ambient",
    ]


@pytest.mark.parametrize("name", REFERENCES)
def test_the_spec_compiles_to_the_model_the_mjcf_text_did(name):
    reference = mujoco.MjModel.from_xml_path(str(DATA / f"{name}.xml"))
    assert differences(reference, build_model(WorldParams(**REFERENCES[name]))) == []


@pytest.mark.parametrize("name", REFERENCES)
def test_the_exported_mjcf_compiles_to_the_same_model(name):
    config = WorldParams(**REFERENCES[name])
    exported = mujoco.MjModel.from_xml_string(build_mjcf(config))
    assert differences(build_model(config), exported) == []


def test_the_export_leaves_mujocos_own_precision_as_it_was():
    library = export._library()
    before = library._mjPRIVATE__get_xml_precision()
    build_mjcf()
    assert library._mjPRIVATE__get_xml_precision() == before
    assert "0.0183726 " in build_spec().to_xml()  # MuJoCo's 6 digits of a wall's half length


@pytest.mark.parametrize("drive", DRIVES)
def test_every_drive_gives_the_wheel_actuators_first(drive):
    model = build_model(WorldParams(drive=drive))
    assert [model.actuator(i).name for i in range(2)] == ["left", "right"]
    assert model.nsensor == 6


def test_an_unknown_drive_is_refused():
    with pytest.raises(ValueError, match="drive must be one of wheels, planar, got 'legs'"):
        build_spec(WorldParams(drive="legs"))
