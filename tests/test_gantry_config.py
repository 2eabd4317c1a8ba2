"""The gantry's configuration (hal/gantry/config.py): defaults, the repo's file, every refusal
naming its key, and the arena-to-machine mapping."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from sagabot.hal.gantry.config import (
    LIMIT_SLACK_MM,
    GantryConfig,
    GantryConfigError,
    MappingParams,
    MotionParams,
    SerialParams,
    TravelParams,
)
from sagabot.model.params import MAX_CENTRE_DISTANCE

REPO_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "gantry.toml"


def test_the_defaults_are_a_valid_configuration():
    config = GantryConfig()
    assert GantryConfig.from_dict({}) == config
    sections = ("serial", "mapping", "travel", "motion", "arena")
    assert GantryConfig.from_dict({name: {} for name in sections}) == config
    # The default arena (robot centres within 18 units of 5 mm) fits the default travel.
    reach = MAX_CENTRE_DISTANCE * config.mapping.scale
    assert config.travel.x[0] <= config.mapping.origin[0] - reach
    assert config.mapping.origin[0] + reach <= config.travel.x[1]


def test_the_repo_gantry_config_loads():
    assert REPO_CONFIG.is_file(), f"{REPO_CONFIG} is part of the checkout and is missing"
    assert isinstance(GantryConfig.load(REPO_CONFIG), GantryConfig)


def test_a_file_sets_the_keys_it_names_and_leaves_the_rest(tmp_path):
    path = tmp_path / "gantry.toml"
    path.write_text(
        '[serial]\nrx_buffer = 1024\non_alarm_at_start = "home"\n'
        "[mapping]\nscale = 4\norigin = [150, 250.5]\nsigns = [-1, 1]\npan_sign = -1\n"
        "[motion]\njogs_per_step = 2\nwatchdog = 0.1\n"
        "[arena]\nwall_height = 22\n"
    )
    config = GantryConfig.load(path)
    assert config.serial == SerialParams(rx_buffer=1024, on_alarm_at_start="home")
    assert config.mapping == MappingParams(
        scale=4.0, origin=(150.0, 250.5), signs=(-1, 1), pan_sign=-1
    )
    assert config.motion == MotionParams(jogs_per_step=2, watchdog=0.1)
    assert config.travel == TravelParams() and config.wall_height == 22.0
    assert isinstance(config.mapping.scale, float) and isinstance(config.wall_height, float)


NUMBERS_2 = r"expected an array of 2 finite numbers"
INTEGERS_2 = r"expected an array of 2 integers"
ARENA = r"must hold the arena"


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"serail": {}}, r"serail: unknown table, expected one of serial, mapping, travel, motion"),
        ({"motion": {"dt": 0.1}}, r"motion\.dt: unknown key, expected one of control_dt, jogs"),
        ({"arena": {"radius": 20.0}}, r"arena\.radius: unknown key, expected one of wall_height$"),
        ({"motion": 0.1}, r"motion: expected a table, got 0\.1"),
        ({"arena": 15}, r"arena: expected a table, got 15"),
        ({"serial": {"baud": "fast"}}, r"serial\.baud: expected an integer, got 'fast'"),
        ({"serial": {"baud": 115200.0}}, r"serial\.baud: expected an integer, got 115200\.0"),
        ({"serial": {"rx_buffer": True}}, r"serial\.rx_buffer: expected an integer, got True"),
        ({"serial": {"on_alarm_at_start": 1}}, r"serial\.on_alarm_at_start: expected a string"),
        ({"mapping": {"scale": "5"}}, r"mapping\.scale: expected a finite number, got '5'"),
        ({"mapping": {"scale": math.inf}}, r"mapping\.scale: expected a finite number, got inf"),
        ({"mapping": {"origin": [200.0]}}, rf"mapping\.origin: {NUMBERS_2}, got \[200\.0\]"),
        ({"mapping": {"origin": 200.0}}, rf"mapping\.origin: {NUMBERS_2}, got 200\.0"),
        ({"travel": {"x": [0.0, "400"]}}, rf"travel\.x: {NUMBERS_2}, got \[0\.0, '400'\]"),
        ({"mapping": {"signs": [1, 0]}}, r"mapping\.signs: must be \+1 or -1, got \(1, 0\)"),
        ({"mapping": {"signs": [2, 1]}}, r"mapping\.signs: must be \+1 or -1"),
        ({"mapping": {"signs": [1.0, -1.0]}}, rf"mapping\.signs: {INTEGERS_2}, got \[1\.0, -1"),
        ({"mapping": {"pan_sign": 0}}, r"mapping\.pan_sign: must be \+1 or -1"),
        ({"mapping": {"pan_sign": -2}}, r"mapping\.pan_sign: must be \+1 or -1"),
        ({"mapping": {"scale": 0.0}}, r"mapping\.scale: must be > 0"),
        ({"mapping": {"pan_axis": "X"}}, r"mapping\.pan_axis: must be one of \['A', 'B', 'C'"),
        ({"motion": {"watchdog": 0.16}}, r"motion\.watchdog: must be in \(0, 0\.15\]"),
        ({"motion": {"watchdog": 0.5}}, r"motion\.watchdog: must be in \(0, 0\.15\]"),
        ({"motion": {"watchdog": 0.0}}, r"motion\.watchdog: must be in \(0, 0\.15\]"),
        ({"motion": {"control_dt": 0.0}}, r"motion\.control_dt: must be > 0"),
        ({"motion": {"jogs_per_step": 0}}, r"motion\.jogs_per_step: must be >= 1"),
        ({"motion": {"move_feed": -1.0}}, r"motion\.move_feed: must be > 0, got -1\.0"),
        ({"serial": {"baud": 0}}, r"serial\.baud: must be > 0, got 0"),
        ({"serial": {"rx_buffer": 32}}, r"serial\.rx_buffer: must be >= 64"),
        ({"serial": {"answer_timeout": 0.0}}, r"serial\.answer_timeout: must be > 0"),
        ({"serial": {"on_alarm_at_start": "reset"}}, r"serial\.on_alarm_at_start: must be one of"),
        ({"serial": {"on_alarm_at_start": "Home"}}, r"serial\.on_alarm_at_start: must be one of"),
        ({"travel": {"y": [400.0, 0.0]}}, r"travel\.y: must be \[low, high\] with low < high"),
        ({"arena": {"wall_height": 4.9}}, r"arena\.wall_height: must be in \[5, 40\], got 4\.9"),
        ({"arena": {"wall_height": 40.5}}, r"arena\.wall_height: must be in \[5, 40\]"),
        ({"arena": {"wall_height": "high"}}, r"arena\.wall_height: expected a finite number"),
        # The arena (robot centres within 18 units = 90 mm of the origin) must fit the travel.
        ({"mapping": {"origin": [89.0, 200.0]}}, rf"travel\.x: {ARENA} \(mapping\.origin x = 89 "),
        ({"mapping": {"origin": [311.0, 200.0]}}, rf"travel\.x: {ARENA} \(mapping\.origin x = 311"),
        ({"mapping": {"origin": [200.0, 50.0]}}, rf"travel\.y: {ARENA}.*got \[0, 400\]"),
        ({"mapping": {"scale": 12.0}}, rf"travel\.x: {ARENA}"),
        ({"travel": {"x": [150.0, 400.0]}}, rf"travel\.x: {ARENA}.*got \[150, 400\]"),
    ],
)
def test_a_wrong_value_is_refused_naming_the_key(data, message):
    with pytest.raises(GantryConfigError, match=rf"^gantry config: {message}") as caught:
        GantryConfig.from_dict(data)
    assert caught.value.source == "gantry config"


def test_every_value_out_of_range_is_named():
    with pytest.raises(GantryConfigError) as caught:
        GantryConfig.from_dict({"serial": {"baud": 0, "rx_buffer": 32}})
    assert str(caught.value) == (
        "gantry config: serial.baud: must be > 0, got 0; "
        "serial.rx_buffer: must be >= 64 bytes, got 32"
    )


def test_a_refusal_from_a_file_names_the_file(tmp_path):
    path = tmp_path / "gantry.toml"
    path.write_text("[motion]\nwatchdog = 0.25\n")
    with pytest.raises(GantryConfigError, match=rf"{path.name}: motion\.watchdog: must be in"):
        GantryConfig.load(path)
    path.write_text("[motion\nwatchdog = 0.1\n")
    with pytest.raises(GantryConfigError, match=rf"{path.name}: not valid TOML"):
        GantryConfig.load(path)
    with pytest.raises(GantryConfigError, match=r"absent\.toml: cannot read the gantry config"):
        GantryConfig.load(tmp_path / "absent.toml")


@pytest.mark.parametrize(
    "data",
    [
        {"motion": {"watchdog": 0.15}},
        {"arena": {"wall_height": 5}},
        {"arena": {"wall_height": 40.0}},
        # The arena exactly at the travel's edge is allowed.
        {"mapping": {"origin": [90.0, 310.0]}},
        {"travel": {"x": [110.0, 290.0], "y": [110.0, 290.0]}},
        {"serial": {"on_alarm_at_start": "unlock"}},
    ],
)
def test_values_at_the_edge_of_what_is_allowed_are_accepted(data):
    GantryConfig.from_dict(data)


def test_configs_are_checked_when_made_in_code_too():
    with pytest.raises(GantryConfigError, match=r"^mapping\.signs: must be \+1 or -1"):
        GantryConfig(mapping=MappingParams(signs=(1, 3)))
    with pytest.raises(GantryConfigError, match=r"^travel\.x: must hold the arena"):
        GantryConfig(travel=TravelParams(x=(0.0, 200.0)))


def test_a_configuration_survives_a_save_and_load(tmp_path):
    for config in (
        GantryConfig(),
        GantryConfig.load(REPO_CONFIG),
        GantryConfig(
            serial=SerialParams(rx_buffer=1024, on_alarm_at_start="home"),
            mapping=MappingParams(scale=4.0, origin=(150.0, 250.5), signs=(-1, 1), pan_axis="Z"),
            motion=MotionParams(jogs_per_step=2, watchdog=0.1),
            wall_height=22.5,
        ),
    ):
        path = config.save(tmp_path / "gantry.toml")
        assert GantryConfig.load(path) == config
        assert GantryConfig.from_dict(config.to_dict()) == config


# --- the mapping -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("signs", "pan_sign"), [((sx, sy), sa) for sx, sy, sa in itertools.product((1, -1), repeat=3)]
)
def test_machine_and_arena_coordinates_round_trip(signs, pan_sign):
    mapping = MappingParams(
        scale=3.5, origin=(123.0, 287.5), signs=signs, pan_sign=pan_sign, pan_offset=-47.25
    )
    rng = np.random.default_rng([signs[0] + 1, signs[1] + 1, pan_sign + 1])
    xy = rng.uniform(-MAX_CENTRE_DISTANCE, MAX_CENTRE_DISTANCE, (500, 2))
    heading = rng.uniform(-40 * np.pi, 40 * np.pi, 500)  # unwrapped: many turns either way
    machine = mapping.to_machine(xy, heading)
    assert machine.shape == (500, 3)
    np.testing.assert_allclose(
        mapping.to_arena(machine), np.column_stack([xy, heading]), rtol=0, atol=1e-9
    )
    # Each axis moves the way its sign says.
    step = mapping.to_machine(xy + [1.0, 1.0], heading + 1.0) - machine
    expected = [signs[0] * 3.5, signs[1] * 3.5, pan_sign * np.degrees(1.0)]
    np.testing.assert_allclose(step, np.broadcast_to(expected, step.shape), atol=1e-9)


def test_the_arena_centre_is_the_origin_and_the_axes_follow_their_signs():
    mapping = MappingParams(
        scale=5.0, origin=(200.0, 150.0), signs=(-1, 1), pan_sign=-1, pan_offset=10.0
    )
    np.testing.assert_allclose(mapping.to_machine([0.0, 0.0], 0.0), [200.0, 150.0, 10.0])
    np.testing.assert_allclose(mapping.to_machine([1.0, 0.0], 0.0), [195.0, 150.0, 10.0])
    np.testing.assert_allclose(mapping.to_machine([0.0, 2.0], 0.0), [200.0, 160.0, 10.0])
    np.testing.assert_allclose(mapping.to_machine([0.0, 0.0], 0.5 * np.pi), [200.0, 150.0, -80.0])
    np.testing.assert_allclose(mapping.to_machine([0.0, 0.0], 4 * np.pi), [200.0, 150.0, -710.0])
    np.testing.assert_allclose(mapping.to_arena([200.0, 150.0, 10.0]), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(mapping.to_arena([195.0, 155.0, 100.0]), [1.0, 1.0, -0.5 * np.pi])
    default = MappingParams()
    np.testing.assert_allclose(default.to_machine([0.0, 0.0], 0.0), [200.0, 200.0, 0.0])
    np.testing.assert_allclose(default.to_machine([1.0, -1.0], np.pi), [205.0, 195.0, 180.0])


# --- the soft-limit predicates -----------------------------------------------------------------


def test_travel_limits_allow_the_rounding_slack_and_no_more():
    travel = TravelParams(x=(10.0, 390.0), y=(0.0, 400.0), a=(-720.0, 720.0))
    inside = np.array(
        [[10.0, 0.0, -720.0], [390.0, 400.0, 720.0], [10.0 - 0.9 * LIMIT_SLACK_MM, 200.0, 0.0]]
    )
    outside = np.array(
        [
            [10.0 - 2 * LIMIT_SLACK_MM, 200.0, 0.0],
            [200.0, 400.01, 0.0],
            [200.0, 200.0, -720.01],
            [np.inf, 200.0, 0.0],
        ]
    )
    assert not travel.outside(inside).any()
    assert travel.outside(outside).all()
    assert travel.outside(np.zeros((4, 5, 3))).shape == (4, 5)


def test_the_arena_limit_is_the_robot_centre_distance():
    config = GantryConfig(mapping=MappingParams(scale=4.0, origin=(180.0, 220.0), signs=(-1, -1)))
    angles = np.linspace(-np.pi, np.pi, 37)
    rim = np.column_stack([np.cos(angles), np.sin(angles)]) * MAX_CENTRE_DISTANCE
    machine = config.mapping.to_machine(rim, angles)
    assert not config.arena_outside(machine).any()
    slack = LIMIT_SLACK_MM / config.mapping.scale
    beyond = config.mapping.to_machine(rim * (1 + 2 * slack / MAX_CENTRE_DISTANCE), angles)
    assert config.arena_outside(beyond).all()
