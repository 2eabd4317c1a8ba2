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


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"serail": {}}, r"unknown sections \['serail'\]"),
        ({"motion": {"dt": 0.1}}, r"unknown keys \['dt'\] in \[motion\]"),
        ({"arena": {"radius": 20.0}}, r"unknown keys \['radius'\] in \[arena\]"),
        ({"motion": 0.1}, r"\[motion\] must be a table"),
        ({"serial": {"baud": "fast"}}, r"serial\.baud must be an integer"),
        ({"serial": {"baud": 115200.0}}, r"serial\.baud must be an integer"),
        ({"serial": {"rx_buffer": True}}, r"serial\.rx_buffer must be an integer"),
        ({"serial": {"on_alarm_at_start": 1}}, r"serial\.on_alarm_at_start must be a string"),
        ({"mapping": {"scale": "5"}}, r"mapping\.scale must be a finite number"),
        ({"mapping": {"scale": math.inf}}, r"mapping\.scale must be a finite number"),
        ({"mapping": {"origin": [200.0]}}, r"mapping\.origin must be 2 numbers"),
        ({"mapping": {"origin": 200.0}}, r"mapping\.origin must be 2 numbers"),
        ({"travel": {"x": [0.0, "400"]}}, r"travel\.x must be a finite number"),
        ({"mapping": {"signs": [1, 0]}}, r"mapping\.signs must be \+1 or -1"),
        ({"mapping": {"signs": [2, 1]}}, r"mapping\.signs must be \+1 or -1"),
        ({"mapping": {"signs": [1.0, -1.0]}}, r"mapping\.signs must be an integer"),
        ({"mapping": {"pan_sign": 0}}, r"mapping\.pan_sign must be \+1 or -1"),
        ({"mapping": {"pan_sign": -2}}, r"mapping\.pan_sign must be \+1 or -1"),
        ({"mapping": {"scale": 0.0}}, r"mapping\.scale must be > 0"),
        ({"motion": {"watchdog": 0.16}}, r"motion\.watchdog must be in \(0, 0\.15\]"),
        ({"motion": {"watchdog": 0.5}}, r"motion\.watchdog must be in \(0, 0\.15\]"),
        ({"motion": {"watchdog": 0.0}}, r"motion\.watchdog must be in \(0, 0\.15\]"),
        ({"motion": {"control_dt": 0.0}}, r"motion\.control_dt must be > 0"),
        ({"motion": {"jogs_per_step": 0}}, r"motion\.jogs_per_step must be >= 1"),
        ({"motion": {"move_feed": -1.0}}, r"motion\.move_feed must be > 0"),
        ({"serial": {"baud": 0}}, r"serial\.baud must be > 0"),
        ({"serial": {"rx_buffer": 32}}, r"serial\.rx_buffer must be >= 64"),
        ({"serial": {"answer_timeout": 0.0}}, r"serial\.answer_timeout must be > 0"),
        ({"serial": {"on_alarm_at_start": "reset"}}, r"serial\.on_alarm_at_start must be one of"),
        ({"serial": {"on_alarm_at_start": "Home"}}, r"serial\.on_alarm_at_start must be one of"),
        ({"travel": {"y": [400.0, 0.0]}}, r"travel\.y must be \[low, high\] with low < high"),
        ({"arena": {"wall_height": 4.9}}, r"arena\.wall_height must be in \[5, 40\]"),
        ({"arena": {"wall_height": 40.5}}, r"arena\.wall_height must be in \[5, 40\]"),
        ({"arena": {"wall_height": "high"}}, r"arena\.wall_height must be a finite number"),
        # The arena (robot centres within 18 units = 90 mm of the origin) must fit the travel.
        ({"mapping": {"origin": [89.0, 200.0]}}, r"the arena \(centre x = 89 mm.*travel\.x"),
        ({"mapping": {"origin": [311.0, 200.0]}}, r"the arena \(centre x = 311 mm.*travel\.x"),
        ({"mapping": {"origin": [200.0, 50.0]}}, r"travel\.y = \[0, 400\]"),
        ({"mapping": {"scale": 12.0}}, r"must lie within travel\.x"),
        ({"travel": {"x": [150.0, 400.0]}}, r"must lie within travel\.x = \[150, 400\]"),
    ],
)
def test_a_wrong_value_is_refused_naming_the_key(data, message):
    with pytest.raises(GantryConfigError, match=message):
        GantryConfig.from_dict(data)


def test_a_refusal_from_a_file_names_the_file(tmp_path):
    path = tmp_path / "gantry.toml"
    path.write_text("[motion]\nwatchdog = 0.25\n")
    with pytest.raises(GantryConfigError, match=rf"{path.name}: motion\.watchdog"):
        GantryConfig.load(path)
    path.write_text("[motion\nwatchdog = 0.1\n")
    with pytest.raises(GantryConfigError, match=r"is not valid TOML"):
        GantryConfig.load(path)
    with pytest.raises(GantryConfigError, match=r"cannot read the gantry config .*absent"):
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
    with pytest.raises(GantryConfigError, match=r"mapping\.signs"):
        GantryConfig(mapping=MappingParams(signs=(1, 3)))
    with pytest.raises(GantryConfigError, match=r"travel\.x"):
        GantryConfig(travel=TravelParams(x=(0.0, 200.0)))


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
