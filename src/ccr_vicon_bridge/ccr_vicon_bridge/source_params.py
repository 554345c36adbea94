"""Parameters of ccr_vicon_source_node (config/source.yaml); errors name the parameter."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ccr_common.params import Param, ParameterError, Schema
from ccr_model.paths import package_config_file

from .sources import MOTIONCAPTURE_TYPES

NODE_NAME = "ccr_vicon_source"
BACKENDS = ("motioncapture", "datastream", "csv")

SCHEMA = Schema(NODE_NAME, [
    Param("backend", "string", "datastream",
          "motioncapture (rigid-body poses of any capture system) | datastream (Vicon "
          "markers, needs pyvicon-datastream) | csv (marker replay)", choices=BACKENDS),
    Param("host", "string", "localhost:801", "capture server (DataStream: host:port)"),
    # [""]: every subject the server streams (a ROS list cannot be empty)
    Param("subjects", "string_array", [""],
          "datastream: subjects to read, [''] = every subject | motioncapture: the base "
          "plate's subject, then one per tip in marker-set order (required)"),
    Param("mocap_type", "string", "vicon", "motioncapture: the capture system",
          choices=MOTIONCAPTURE_TYPES),
    # [""]: none (a ROS list cannot be empty)
    Param("mocap_options", "string_array", [""],
          "motioncapture: extra key=value settings of the library (e.g. mock's rigid_bodies)"),
    Param("csv_file", "string", "",
          "backend csv: capture file, a header row frame_number, <name>_x, <name>_y, <name>_z "
          "per marker, then one row per frame (mm; an empty or all-zero trio: occluded)"),
    Param("loop", "bool", False, "backend csv: start over at the end (else exit 0)"),
    Param("rate", "double", 250.0, "Hz: DataStream polling rate, or CSV frames per second",
          positive=True),
    Param("frame_id", "string", "vicon", "frame of the published positions"),
    Param("reconnect_initial", "double", 0.5,
          "s before the first reconnect attempt; doubles after each failure", positive=True),
    Param("reconnect_max", "double", 5.0, "s, cap of the reconnect backoff", positive=True),
    Param("wait_for_subscribers", "integer", 0,
          "> 0: publish only once the output topic has this many subscribers", minimum=0),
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
    options: dict[str, str] = {}
    for item in (o for o in d["mocap_options"] if o):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError("mocap_options", f"expected key=value items, got {item!r}")
        options[key.strip()] = value.strip()
    d["mocap_options"] = options
    if d["backend"] == "motioncapture" and len(d["subjects"]) < 2:
        raise ParameterError("subjects", "expected the base plate's subject, then one per tip "
                             f"(backend motioncapture), got {d['subjects']!r}")
    return d


def default_param_file() -> Path:
    """config/source.yaml next to the package (source tree) or in its install share directory."""
    return package_config_file(__file__, "ccr_vicon_bridge", "source.yaml")
