"""Parameters of ccr_vicon_source_node (config/source.yaml); errors name the parameter."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ccr_model.paths import package_config_file

from .params import ParameterError

NODE_NAME = "ccr_vicon_source"
BACKENDS = ("datastream", "csv")
DEFAULTS: dict[str, Any] = {
    "backend": "datastream",
    "host": "localhost:801",
    "subjects": [""],  # [""]: every subject the server streams (ROS lists cannot be empty)
    "csv_file": "",
    "loop": False,
    "rate": 250.0,
    "frame_id": "vicon",
    "reconnect_initial": 0.5,
    "reconnect_max": 5.0,
    "wait_for_subscribers": 0,  # > 0: publish only once /ccr/vicon/markers has this many
    "wait_timeout": 10.0,       # s (wall clock) of such waiting, then it publishes anyway
}


def _fail(key: str, expected: str, got: Any) -> ParameterError:
    return ParameterError(f"parameter '{key}': expected {expected}, got {got!r}")


def validate(values: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(values) - set(DEFAULTS))
    if unknown:
        raise ParameterError(f"parameter '{unknown[0]}': unknown (known: {sorted(DEFAULTS)})")
    d = {**DEFAULTS, **values}
    if d["backend"] not in BACKENDS:
        raise _fail("backend", f"one of {list(BACKENDS)}", d["backend"])
    for key in ("host", "csv_file", "frame_id"):
        if not isinstance(d[key], str):
            raise _fail(key, "a string", d[key])
    if d["backend"] == "csv" and not d["csv_file"]:
        raise _fail("csv_file", "a capture file (backend csv)", d["csv_file"])
    if not isinstance(d["loop"], bool):
        raise _fail("loop", "true or false", d["loop"])
    subjects = d["subjects"]
    if not isinstance(subjects, list) or not all(isinstance(s, str) for s in subjects):
        raise _fail("subjects", "a list of subject names ([''] = all)", subjects)
    d["subjects"] = [s for s in subjects if s]
    w = d["wait_for_subscribers"]
    if isinstance(w, bool) or not isinstance(w, int) or w < 0:
        raise _fail("wait_for_subscribers", "an integer >= 0", w)
    for key in ("rate", "reconnect_initial", "reconnect_max", "wait_timeout"):
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                or v <= 0:
            raise _fail(key, "a positive number", v)
        d[key] = float(v)
    return d


def default_param_file() -> Path:
    """config/source.yaml next to the package (source tree) or in its install share directory."""
    return package_config_file(__file__, "ccr_vicon_bridge", "source.yaml")
