"""Parameter schemas without ROS: checks, normalisation, ranges, the params-file loader."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from ccr_common.params import Param, ParameterError, Schema, is_ros_own, load_param_file

SCHEMA = Schema("n", [
    Param("rate", "double", 25.0, "Hz", positive=True, maximum=1000.0),
    Param("gain", "double", 1.0, "", minimum=0.0),
    Param("count", "integer", 3, "", minimum=1),
    Param("ticks", "integer_array", [1, 2], "", minimum=0, maximum=1023),
    Param("pose", "double_array", [0.0] * 3, "", size=3),
    Param("gamma", "double_array", None, "unset: derived"),
    Param("mode", "string", "a", "", choices=("a", "b"), dynamic=True),
    Param("flag", "bool", False, ""),
    Param("names", "string_array", ["x"], ""),
    Param("topics", "patterns", ("/a/*",), ""),
])


@pytest.mark.parametrize(("name", "value", "text"), [
    ("rate", 0.0, "0.0 outside (0, 1000]"),
    ("rate", "fast", "expected a number, got 'fast'"),
    ("rate", True, "expected a number"),
    ("rate", math.nan, "a finite number"),
    ("gain", -1.0, "expected a number >= 0"),
    ("count", 2.5, "expected an integer, got 2.5"),
    ("count", 0, "expected an integer >= 1"),
    ("ticks", [1, 1024], "1024 outside 0..1023"),
    ("ticks", [1, True], "expected a list of integers"),
    ("pose", [0.0, 0.0], "expected a list of 3 entries"),
    ("gamma", "big", "expected a number or a list of numbers"),
    ("gamma", [], "at least one number"),
    ("mode", "c", "expected one of ['a', 'b'], got 'c'"),
    ("mode", 3, "expected one of ['a', 'b'], got 3"),
    ("flag", "yes", "expected true or false"),
    ("names", "x", "expected a list of strings"),
    ("topics", ["~/a/*"], "pattern '~/a/*': expected an absolute (/...) or relative"),
    ("bogus", 1, "unknown parameter"),
])
def test_malformed_values_are_refused_naming_the_parameter(name, value, text) -> None:
    with pytest.raises(ParameterError) as info:
        SCHEMA.validate({name: value})
    assert str(info.value).startswith(f"parameter '{name}': "), str(info.value)
    assert text in str(info.value)
    assert info.value.name == name


def test_values_are_normalised_and_defaults_filled() -> None:
    v = SCHEMA.validate({"rate": 50, "count": 4.0, "gamma": 2, "topics": "/x, y/*",
                         "use_sim_time": True, "qos_overrides./a.reliability": "reliable"})
    assert v["rate"] == 50.0 and isinstance(v["rate"], float)
    assert v["count"] == 4 and isinstance(v["count"], int)
    assert v["gamma"] == [2.0] and v["topics"] == ("/x", "y/*")
    assert v["pose"] == [0.0, 0.0, 0.0] and v["mode"] == "a"
    assert SCHEMA.validate({})["gamma"] is None
    assert "use_sim_time" not in v and is_ros_own("qos_overrides./a.depth")
    assert SCHEMA["topics"].to_ros(v["topics"]) == "/x, y/*"


def test_ros_ranges_and_read_only() -> None:
    assert SCHEMA["rate"].range == (0.0, 1000.0)
    assert SCHEMA["gain"].range == (0.0, math.inf)
    assert SCHEMA["count"].range == (1, 2**63 - 1)
    assert SCHEMA["ticks"].range == (0, 1023)
    assert SCHEMA["mode"].range is None and SCHEMA["pose"].range is None
    assert SCHEMA["mode"].dynamic and not SCHEMA["rate"].dynamic


def test_a_schema_refuses_a_malformed_default_or_a_duplicate() -> None:
    with pytest.raises(ParameterError, match="'x'"):
        Param("x", "double", -1.0, "", positive=True)
    with pytest.raises(ValueError, match="kind"):
        Param("x", "float", 1.0, "")
    with pytest.raises(ValueError, match="twice"):
        Schema("n", [Param("x", "bool", True, ""), Param("x", "bool", False, "")])


def test_required_parameter_is_named_when_missing() -> None:
    s = Schema("n", [Param("port", "string", "/dev/x", "", required=True)])
    with pytest.raises(ParameterError, match="'port': is required"):
        s.validate({})
    assert s.validate({"port": "/dev/y"}) == {"port": "/dev/y"}


def test_param_file_sections_and_nesting(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"rate": 1.0, "count": 2}},
        "n": {"ros__parameters": {"rate": 2.0, "gains": {"ks": [1.0]}}},
        "/n": {"ros__parameters": {"count": 5}},
        "other": {"ros__parameters": {"rate": 9.0}},
    }))
    assert load_param_file(path, "n") == {"rate": 2.0, "count": 5, "gains.ks": [1.0]}
    assert load_param_file(path, "other") == {"rate": 9.0, "count": 2}
    path.write_text("- a list\n")
    with pytest.raises(ValueError, match="p.yaml: not a ROS parameter file"):
        load_param_file(path, "n")
    with pytest.raises(ValueError, match="missing.yaml: cannot read"):
        load_param_file(tmp_path / "missing.yaml", "n")
