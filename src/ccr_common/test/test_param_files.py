"""A schema written out (ccr_common.param_files): values that YAML reads back unchanged, the
comments a reader needs, nested names, unset parameters, and the refusal of a file that would
not read back as the schema's defaults."""

from __future__ import annotations

import pytest
import yaml

from ccr_common.param_files import (
    Extra,
    allowed,
    check_round_trip,
    markdown_table,
    meaning,
    params_file,
    yaml_float,
    yaml_string,
    yaml_value,
)
from ccr_common.params import Param, Schema, load_param_file

SCHEMA = Schema("n", [
    Param("rate", "double", 25.0, "Hz, of the loop", positive=True, maximum=1000.0),
    Param("tiny", "double", 3.5e-4, "s", positive=True),
    Param("big", "double", 3.0e6, "N/m", minimum=0.0),
    Param("count", "integer", 3, "how many", minimum=1),
    Param("ticks", "integer_array", [1, 2], "positions", minimum=0, maximum=1023),
    Param("pose", "double_array", [0.0] * 3, "x y z", size=3),
    Param("mode", "string", "a", "the mode", choices=("a", "b"), dynamic=True),
    Param("said", "string", "a", "a: first | b: second", choices=("a", "b")),
    Param("flag", "bool", False, "a switch"),
    Param("names", "string_array", ["x", ""], "names"),
    Param("topics", "patterns", ("ccr/*", "/clock"), "patterns"),
    Param("none", "patterns", (), "no patterns"),
    Param("path", "string", "", "a file; '' = the default one"),
    Param("group.first", "double", 1.0, "first of a group"),
    Param("group.unset", "double_array", None, "unset: derived"),
    Param("unset.only", "double_array", None, "unset: derived " + "word " * 30),
    Param("model_dt", "double", None, "s; unset: derived", positive=True),
])


@pytest.mark.parametrize("x", [0.0, 1.0, -2.5, 0.04, 3.5e-4, 1e-6, 3.0e6, 4194304.0, 1e20,
                               0.1 + 0.2, 1 / 3, -7.25e-9, 123456.789])
def test_a_float_reads_back_as_the_same_float(x: float) -> None:
    text = yaml_float(x)
    back = yaml.safe_load(text)
    assert isinstance(back, float), text
    assert back == x, text


def test_floats_are_written_short() -> None:
    assert [yaml_float(x) for x in (3.5e-4, 3.0e6, 0.04, 20.0, 1e-6)] == \
        ["3.5e-4", "3.0e+6", "0.04", "20.0", "1.0e-6"]


@pytest.mark.parametrize("s", ["", "bags", "/dev/ttyUSB0", "localhost:801", "ccr/*", "true",
                               "1.0", "null", "a: b", "x # y", " lead", "~", "[x]", "'q'",
                               '"dq"', "yes", "no", "on"])
def test_a_string_reads_back_as_the_same_string(s: str) -> None:
    assert yaml.safe_load(yaml_string(s)) == s
    assert yaml.safe_load(yaml_value([s, "x"])) == [s, "x"]


def test_a_list_with_one_quoted_string_quotes_them_all() -> None:
    assert yaml_value(["ccr/*", "/clock"]) == '["ccr/*", "/clock"]'
    assert yaml_value(["u1", "u2"]) == "[u1, u2]"


def test_allowed_values_in_words() -> None:
    s = SCHEMA
    assert allowed(s["rate"]) == "(0, 1000]"
    assert allowed(s["tiny"]) == "> 0"
    assert allowed(s["big"]) == ">= 0"
    assert allowed(s["ticks"]) == "each 0..1023"
    assert allowed(s["pose"]) == "3 entries"
    assert allowed(s["mode"]) == "a | b"
    assert allowed(s["flag"]) == ""


def test_the_comment_says_what_the_description_leaves_out() -> None:
    assert meaning(SCHEMA["mode"]) == "the mode; one of: a | b; may change while running"
    assert meaning(SCHEMA["said"]) == "a: first | b: second"  # its choices already named
    assert meaning(SCHEMA["rate"]).replace("\u00a0", " ") == "Hz, of the loop; (0, 1000]"


def test_the_file_reads_back_as_the_defaults_with_nested_names(tmp_path) -> None:
    text = params_file(SCHEMA, "A header long enough to be wrapped. " * 5,
                       [Extra("use_sim_time", False, "rclpy's own")])
    path = tmp_path / "n.yaml"
    path.write_text(text)
    given = load_param_file(path, "n")
    assert given.pop("use_sim_time") is False
    assert given == {"rate": 25.0, "tiny": 3.5e-4, "big": 3.0e6, "count": 3, "ticks": [1, 2],
                     "pose": [0.0, 0.0, 0.0], "mode": "a", "said": "a", "flag": False,
                     "names": ["x", ""], "topics": ["ccr/*", "/clock"], "none": "",
                     "path": "", "group.first": 1.0}
    assert SCHEMA.validate(given)["topics"] == ("ccr/*", "/clock")
    lines = text.splitlines()
    assert all(len(line) <= 100 for line in lines), [x for x in lines if len(x) > 100]
    assert "    group:" in lines and "    # unset:" in lines  # a group with nothing set
    assert any(line.startswith("      # unset:") for line in lines)
    assert any(line.startswith("    # model_dt:") for line in lines)
    assert lines[0].startswith("# A header") and lines[1].startswith("# ")
    rate = next(line for line in lines if line.startswith("    rate:"))
    assert rate.index("#") == 33 and "(0, 1000]" in rate


def test_a_file_that_reads_back_otherwise_is_refused() -> None:
    text = params_file(SCHEMA)
    check_round_trip(SCHEMA, text)
    for wrong in (text.replace("count: 3", "count: 4"),
                  text.replace("tiny: 3.5e-4", "tiny: 3.5e-04x"),
                  text.replace("rate: 25.0", "rate: 25.0\n    extra: 1")):
        with pytest.raises(ValueError, match="does not read back"):
            check_round_trip(SCHEMA, wrong)


def test_the_table_has_a_row_per_parameter() -> None:
    table = markdown_table(SCHEMA, [Extra("use_sim_time", False, "rclpy's own")])
    rows = table.splitlines()[2:]
    assert [r.split("|")[1].strip() for r in rows] == \
        [f"`{p.name}`" for p in SCHEMA] + ["`use_sim_time`"]
    mode = next(r for r in rows if r.startswith("| `mode`"))
    assert mode == "| `mode` | `a` | a \\| b | the mode (may change while running) |"
    assert "| `model_dt` | unset | > 0 |" in table
