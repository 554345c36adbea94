"""Parameters of ccr_vicon_source_node (config/source.yaml); errors name the parameter."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ccr_common.params import Param, ParameterError, Schema
from ccr_model.paths import package_config_file

NODE_NAME = "ccr_vicon_source"
BACKENDS = ("datastream", "csv")

SCHEMA = Schema(NODE_NAME, [
    Param("backend", "string", "datastream",
          "datastream (live Vicon, needs pyvicon-datastream) | csv (replay)", choices=BACKENDS),
    Param("host", "string", "localhost:801", "DataStream server, host:port"),
    # [""]: every subject the server streams (a ROS list cannot be empty)
    Param("subjects", "string_array", [""], "subjects to read; [''] = every subject"),
    Param("csv_file", "string", "", "backend csv: capture file (mm)"),
    Param("loop", "bool", False, "backend csv: start over at the end (else exit 0)"),
    Param("rate", "double", 250.0, "Hz: DataStream polling rate, or CSV frames per second",
          positive=True),
    Param("frame_id", "string", "vicon", "frame of the published positions"),
    Param("reconnect_initial", "double", 0.5,
          "s before the first reconnect attempt; doubles after each failure", positive=True),
    Param("reconnect_max", "double", 5.0, "s, cap of the reconnect backoff", positive=True),
    Param("wait_for_subscribers", "integer", 0,
          "> 0: publish only once /ccr/vicon/markers has this many subscribers", minimum=0),
    Param("wait_timeout", "double", 10.0, "s (wall clock) of such waiting, then it publishes",
          positive=True),
])
DEFAULTS = SCHEMA.defaults()


def validate(values: Mapping[str, Any]) -> dict[str, Any]:
    """The source's parameters over the defaults; ParameterError names a bad one."""
    d = SCHEMA.validate(values)
    if d["backend"] == "csv" and not d["csv_file"]:
        raise ParameterError("csv_file", f"expected a capture file (backend csv), got "
                             f"{d['csv_file']!r}")
    d["subjects"] = [s for s in d["subjects"] if s]
    return d


def default_param_file() -> Path:
    """config/source.yaml next to the package (source tree) or in its install share directory."""
    return package_config_file(__file__, "ccr_vicon_bridge", "source.yaml")
