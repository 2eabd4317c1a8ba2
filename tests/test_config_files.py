"""The one mechanism of the three config files (files/config.py): the experiment, the gantry and
the head camera's calibration refuse a malformed key in one format, naming the file and
``table.key``, and each survives a write with the one writer and a read back."""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sagabot.evolution.config import (
    ConfigError,
    ExperimentConfig,
    RunParams,
    config_from_dict,
    config_to_dict,
    load_config,
    to_toml,
)
from sagabot.evolution.task import FitnessParams, TrialParams
from sagabot.files.config import from_table, hook, load_file, save_file, to_table
from sagabot.hal.gantry.calibration import Calibration, CalibrationError, view_rotation
from sagabot.hal.gantry.config import GantryConfig, GantryConfigError, MappingParams
from tests.test_calibration import FRONT_ONLY

ROOT = Path(__file__).resolve().parents[1]

#: Each kind of file: its loader, its error class and a valid file.
GANTRY = "[serial]\nbaud = 115200\n\n[arena]\nwall_height = 15.0\n"
EXPERIMENT = "[run]\nseed = 1\n\n[trials]\nwall_height = 15.0\n"
FILES = {
    "experiment": (load_config, ConfigError, EXPERIMENT),
    "gantry": (GantryConfig.load, GantryConfigError, GANTRY),
    "calibration": (Calibration.load, CalibrationError, FRONT_ONLY),
}
#: In each file, a key of the wrong type, an unknown key and a value out of range: (kind of file,
#: a line, its malformed version, where the error says it is, what it says is wrong).
MALFORMED = [
    ("experiment", "seed = 1", 'seed = "one"', "run.seed", "expected an integer, got 'one'"),
    ("experiment", "seed = 1", "seed = 1\nsede = 2", "run.sede", "unknown key, expected one of"),
    ("gantry", "baud = 115200", "baud = 1.5", "serial.baud", "expected an integer, got 1.5"),
    ("gantry", "baud = 115200", "baud = 115200\nbaudd = 2", "serial.baudd", "unknown key, exp"),
    ("calibration", "fx = 40.0", 'fx = "wide"', "views[0].fx", "expected a finite number, got 'w"),
    ("calibration", "fx = 40.0", "fx = 40.0\nfz = 1.0", "views[0].fz", "unknown key, expected one"),
    ("experiment", "wall_height = 15.0", "wall_height = 99.0", "trials", "wall heights must lie"),
    ("gantry", "wall_height = 15.0", "wall_height = 99.0", "arena.wall_height", "must be in [5,"),
    ("calibration", "threshold = 0.5", "threshold = 1.5", "threshold", "must be in (0, 1), got"),
]


@pytest.mark.parametrize(("kind", "old", "new", "where", "problem"), MALFORMED)
def test_a_malformed_key_is_named_the_same_way_in_every_file(
    tmp_path, kind, old, new, where, problem
):
    load, error, text = FILES[kind]
    assert old in text
    path = tmp_path / f"{kind}.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(error) as caught:
        load(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: {where}: {problem}"), message
    assert isinstance(caught.value, ConfigError) and isinstance(caught.value, ValueError)
    assert (caught.value.source, caught.value.where) == (str(path), where)


def test_data_from_no_file_names_its_source():
    with pytest.raises(ConfigError, match=r"^config: run\.seed: expected an integer, got 'x'$"):
        config_from_dict({"run": {"seed": "x"}})
    with pytest.raises(GantryConfigError, match=r"^gantry config: serial\.baud: expected an int"):
        GantryConfig.from_dict({"serial": {"baud": "x"}})
    with pytest.raises(CalibrationError, match=r"^calibration: width: missing, expected an int"):
        Calibration.from_dict({"height": 96, "views": []})
    with pytest.raises(ConfigError, match=r"^--set: run\.seed: expected an integer, got 'x'$"):
        load_config(None, {"run.seed": "x"})


def test_the_files_in_the_repository_load():
    for path in sorted((ROOT / "configs").glob("*.toml")):
        if path.name.startswith("gantry"):
            GantryConfig.load(path)
        else:
            load_config(path)
    load_config(ROOT / "examples" / "evolved" / "config.toml")


# --- round trips -------------------------------------------------------------------------------


def test_an_experiment_config_survives_a_write_and_a_read(tmp_path):
    varying = ExperimentConfig(
        run=RunParams(populations=3, generations=7, seed=11),
        trials=TrialParams(trials=3, steps=20, wall_height=None, wall_range=(10.0, 20.0)),
        fitness=FitnessParams(s=4, normalised=False),
    )
    for config in (ExperimentConfig(), varying, load_config(ROOT / "configs/varying_height.toml")):
        path = tmp_path / "config.toml"
        path.write_text(to_toml(config))
        assert load_config(path) == config
        assert config_from_dict(config_to_dict(config)) == config
        # Every key is written out, and what is written is what config_to_dict holds.
        written = tomllib.loads(path.read_text())
        assert written == config_to_dict(config)
        for table in dataclasses.fields(config):
            section = getattr(config, table.name)
            assert set(written[table.name]) == {f.name for f in dataclasses.fields(section)}
    assert 'wall_height = "varying"' in to_toml(varying)


def test_a_gantry_config_survives_a_write_and_a_read(tmp_path):
    config = GantryConfig(mapping=MappingParams(scale=4.0, signs=(-1, 1), pan_axis="Z"))
    path = config.save(tmp_path / "gantry.toml")
    assert GantryConfig.load(path) == config
    assert tomllib.loads(path.read_text())["arena"] == {"wall_height": config.wall_height}


def test_a_calibration_survives_a_write_and_a_read(tmp_path):
    views = Calibration.emulated(tile=64).views
    tilted = dataclasses.replace(views[2], name="tilted", rotation=view_rotation(0.3))
    calibration = Calibration(128, 128, (views[0], tilted), threshold=0.25)
    path = calibration.save(tmp_path / "camera.toml")
    loaded = Calibration.load(path)
    assert loaded.to_dict() == calibration.to_dict()
    assert [v.name for v in loaded.views] == ["front", "tilted"]
    np.testing.assert_array_equal(loaded.views[1].rotation, tilted.rotation)
    assert path.read_text().startswith("# sagabot camera calibration")


# --- the mechanism itself ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Point:
    at: np.ndarray = dataclasses.field(
        metadata=hook(file_type=tuple[float, float], read=np.array, write=tuple)
    )
    label: str = "p"


@dataclasses.dataclass(frozen=True)
class _Shape:
    points: tuple[_Point, ...]
    size: int = 1
    height: float | None = None
    colour: str = dataclasses.field(default="red", metadata=hook(table="style"))

    def __post_init__(self) -> None:
        if self.size < 1:
            raise ValueError(f"size must be >= 1, got {self.size}")


def test_arrays_of_tables_hooks_sentinels_and_moved_keys(tmp_path):
    data = {"points": [{"at": [1, 2]}, {"at": [3.5, 4], "label": "q"}], "style": {"colour": "b"}}
    shape = from_table(_Shape, data, none="any")
    assert shape.height is None and shape.colour == "b" and shape.size == 1
    assert [p.label for p in shape.points] == ["p", "q"]
    assert isinstance(shape.points[1].at, np.ndarray) and shape.points[1].at.tolist() == [3.5, 4.0]
    assert to_table(shape, none="any") == {
        "points": [{"at": [1.0, 2.0], "label": "p"}, {"at": [3.5, 4.0], "label": "q"}],
        "size": 1,
        "height": "any",
        "style": {"colour": "b"},
    }
    path = save_file(shape, tmp_path / "shape.toml", none="any")
    assert to_table(load_file(_Shape, path, none="any"), none="any") == to_table(shape, none="any")


@pytest.mark.parametrize(
    ("data", "where", "problem"),
    [
        ({}, "points", "missing, expected an array of tables"),
        ({"points": [{"at": [1, 2, 3]}]}, "points[0].at", "expected an array of 2 finite numbers"),
        ({"points": [{"at": [1, True]}]}, "points[0].at", "expected an array of 2 finite numbers"),
        ({"points": [{"at": [1, math.nan]}]}, "points[0].at", "expected an array of 2 finite"),
        ({"points": [{}]}, "points[0].at", "missing, expected an array of 2 finite numbers"),
        ({"points": [3]}, "points", "expected an array of tables, got [3]"),
        ({"points": [], "height": "tall"}, "height", 'expected a finite number or "any"'),
        ({"points": [], "style": {"color": "b"}}, "style.color", "unknown key, expected one of"),
        ({"points": [], "style": "b"}, "style", "expected a table, got 'b'"),
        ({"points": [], "size": 0}, "", "size must be >= 1, got 0"),
        ({"points": [], "colour": "b"}, "colour", "unknown key, expected one of points, size"),
    ],
)
def test_the_mechanism_names_where_and_what(data, where, problem):
    with pytest.raises(ConfigError) as caught:
        from_table(_Shape, data, source="shape.toml", none="any")
    assert str(caught.value).startswith(": ".join(p for p in ("shape.toml", where, problem) if p))
    assert caught.value.where == where


def test_an_error_pickles_with_its_message():
    import pickle

    error = GantryConfigError("must be > 0, got 0", where="serial.baud", source="g.toml")
    again = pickle.loads(pickle.dumps(error))
    assert type(again) is GantryConfigError and str(again) == str(error)
    assert re.fullmatch(r"g\.toml: serial\.baud: must be > 0, got 0", str(again))
