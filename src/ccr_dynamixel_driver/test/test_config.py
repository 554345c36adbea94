"""Parameter validation and the displacement -> ticks mapping (no bus needed)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from ccr_dynamixel_driver import protocol as p
from ccr_dynamixel_driver.config import (
    DEFAULT_PARAMETERS,
    ConfigError,
    DriverConfig,
    load_config,
    load_parameters,
)

DRIVER_YAML = Path(__file__).resolve().parents[1] / "config" / "driver.yaml"


def test_driver_yaml_has_exactly_the_issue_parameters_and_validates() -> None:
    values = load_parameters(DRIVER_YAML)
    assert set(values) == {
        "port", "baud_rate", "ids", "tendons", "directions", "zero_ticks", "min_ticks",
        "max_ticks", "shaft_diameter", "rate", "command_timeout", "torque_off_timeout",
        "resume_ramp_time", "moving_speed", "torque_limit", "return_delay", "check_stamp_age"}
    assert set(DriverConfig.names()) == set(values)
    assert values == DEFAULT_PARAMETERS  # the node's fallbacks are the file's values
    cfg = load_config(DRIVER_YAML)
    assert (cfg.ids, cfg.tendons, cfg.baud_rate, cfg.rate) == ((1, 2, 3), ("u1", "u2", "u3"),
                                                               1_000_000, 25.0)


@pytest.mark.parametrize(("key", "value", "words"), [
    ("directions", [1, 0, 1], "+1 or -1"),
    ("directions", [1, 1], "2 entries, expected 3"),
    ("tendons", ["u1", "u1", "u3"], "duplicate"),
    ("ids", [1, 1, 3], "duplicate"),
    ("ids", [1, 2, 254], "outside"),
    ("zero_ticks", [512, 512, 900], "outside [300, 700]"),
    ("min_ticks", [300, 800, 300], "below"),
    ("max_ticks", [700, 700, 1024], "outside 0..1023"),
    ("shaft_diameter", -0.01, "plausible"),
    ("shaft_diameter", "ten", "number"),
    ("rate", 0.0, "outside"),
    ("command_timeout", 0.0, "positive"),
    ("moving_speed", 2000, "0..1023"),
    ("torque_limit", 0, "1..1023"),
    ("return_delay", 300, "0..254"),
    ("baud_rate", 115201, "not one of"),
    ("port", "", "non-empty"),
    ("ids", [1, 2, True], "integer"),
    ("speed", 3, "unknown parameter"),
])
def test_bad_parameter_named_in_error(make_config: Callable[..., DriverConfig], key: str,
                                      value: Any, words: str) -> None:
    with pytest.raises(ConfigError) as info:
        make_config("/dev/null", **{key: value})
    assert info.value.key == key
    assert key in str(info.value) and words in str(info.value)


def test_missing_required_parameter_is_named() -> None:
    values = dict(DEFAULT_PARAMETERS)
    del values["shaft_diameter"]
    with pytest.raises(ConfigError, match="'shaft_diameter': is required"):
        DriverConfig.from_mapping(values)


def test_displacement_to_ticks_sign_zero_and_clamp(
        make_config: Callable[..., DriverConfig]) -> None:
    cfg = make_config("/dev/null")  # zero 512/500/530, directions +1/-1/+1, radius 5 mm
    # S = 1 mm on a 5 mm radius = 0.2 rad = 39.08 ticks
    per_mm = 0.2 / p.RAD_PER_TICK
    assert per_mm == pytest.approx(39.08, abs=0.01)
    assert cfg.goal_ticks(0, 0.0) == (512, False)
    assert cfg.goal_ticks(1, 0.0) == (500, False)
    assert cfg.goal_ticks(0, 0.001) == (512 + 39, False)
    assert cfg.goal_ticks(1, 0.001) == (500 - 39, False)  # direction -1
    assert cfg.goal_ticks(2, -0.002) == (530 - 78, False)
    assert cfg.goal_ticks(0, 0.1) == (700, True)
    assert cfg.goal_ticks(1, 0.1) == (300, True)
    assert cfg.goal_ticks(2, -0.1) == (300, True)
    # and back: the published angle times the radius is the displacement
    assert cfg.angle_of(1, 461) * cfg.shaft_radius == pytest.approx(
        0.001, abs=p.RAD_PER_TICK * cfg.shaft_radius)
    assert math.isclose(cfg.angle_of(0, 512), 0.0)
