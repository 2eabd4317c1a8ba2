"""The MJCF export, the arena's geometry and the noise streams."""

import math

import mujoco
import numpy as np
import pytest

from sagabot.cli import main
from sagabot.model import noise
from sagabot.model.mjcf import WHISKER_ANGLES, build_model
from sagabot.model.params import WorldParams


def test_exported_model_loads_standalone(tmp_path, capsys):
    path = tmp_path / "sagabot.xml"
    assert main(["model", "--out", str(path)]) == 0
    assert "mujoco.viewer --mjcf" in capsys.readouterr().out
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nu == 2 and model.nsensor == 6
    assert [model.sensor(i).name for i in range(6)] == ["FB", "BB", "FRW", "BRW", "BLW", "FLW"]


def test_body_and_arena_have_the_papers_dimensions():
    scale = 0.01
    model = build_model(WorldParams(scale=scale))
    radius, half_height = model.geom("chassis").size[:2] / scale
    assert (radius, 2 * half_height) == pytest.approx((2.0, 4.0))
    walls = [i for i in range(model.ngeom) if model.geom(i).name.startswith("wall")]
    # Inner faces of the wall panels are tangent to the circle of radius 20.
    inner = [
        np.hypot(*model.geom_pos[i][:2]) / scale - model.geom_size[i][0] / scale for i in walls
    ]
    assert inner == pytest.approx([20.0] * len(walls))


def test_whiskers_point_out_at_the_papers_angles():
    model = build_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for name, angle in WHISKER_ANGLES.items():
        tip = data.site(f"{name.lower()}_touch").xpos
        assert math.atan2(tip[1], tip[0]) == pytest.approx(angle, abs=1e-6)
    papers = {"FRW": -math.pi / 4, "BRW": -3 * math.pi / 4, "BLW": 3 * math.pi / 4}
    assert papers | {"FLW": math.pi / 4} == WHISKER_ANGLES


def test_scale_is_configurable():
    small = build_model(WorldParams(scale=0.01))
    large = build_model(WorldParams(scale=0.05))
    assert large.geom("chassis").size[0] == pytest.approx(5 * small.geom("chassis").size[0])


def test_noise_is_zero_mean_bounded_and_counter_addressed():
    keys = noise.robot_keys(7, 1000)
    values = np.stack([noise.uniform(keys, t, 5) for t in range(20)])
    assert values.min() >= -1 and values.max() < 1
    assert abs(values.mean()) < 0.01
    assert values.std() == pytest.approx(1 / math.sqrt(3), rel=0.02)
    np.testing.assert_array_equal(noise.uniform(keys[5:6], 3, 5), values[3, 5:6])
    assert not np.array_equal(values[0], values[1])


@pytest.mark.parametrize(
    ("field", "value"),
    [("scale", 0), ("substeps", 0), ("motor_noise", 2.0), ("wheel_base", 5.0), ("top_speed", -1)],
)
def test_bad_world_config_is_refused(field, value):
    with pytest.raises(ValueError, match=field):
        WorldParams(**{field: value})
