"""Parameter checking shared by ccr_recorder and ccr_player (no ROS import).

A node collects the parameters it was given (params file, ``-p``), and the dataclass of its
core validates them here: unknown names are refused (a typo must not fall back to a default
silently) and every error names the parameter. The nodes exit with status 2 on such errors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

#: parameters every rclpy node has; accepted and left to rclpy
ROS_BUILTIN = frozenset({"use_sim_time", "start_type_description_service"})


class ParameterError(ValueError):
    """A node parameter is invalid; the message names it."""


def check_known(node: str, given: Mapping[str, Any], defaults: Mapping[str, Any]) -> None:
    for name in given:
        if name in ROS_BUILTIN or name.startswith("qos_overrides."):
            continue
        if name not in defaults:
            raise ParameterError(f"unknown parameter {name!r} for {node} "
                                 f"(known: {', '.join(sorted(defaults))})")


def as_float(name: str, value: Any, *, minimum: float | None = None,
             exclusive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"parameter {name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"parameter {name}: must be finite, got {value!r}")
    if minimum is not None and (v <= minimum if exclusive else v < minimum):
        rel = ">" if exclusive else ">="
        raise ParameterError(f"parameter {name}: must be {rel} {minimum:g}, got {value!r}")
    return v


def as_int(name: str, value: Any, *, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
        raise ParameterError(f"parameter {name}: expected an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ParameterError(f"parameter {name}: must be >= {minimum}, got {value!r}")
    return v


def as_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ParameterError(f"parameter {name}: expected true or false, got {value!r}")
    return value


def as_str(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ParameterError(f"parameter {name}: expected a string, got {value!r}")
    return value


def as_patterns(name: str, value: Any) -> tuple[str, ...]:
    """Topic patterns from a string list or one comma-separated string ("" = none).

    A params file cannot give an empty list (its type is unknown to ROS), hence the string
    form. Each pattern is a shell-style glob over the full topic name (``*`` also matches
    ``/``), and must start with ``/``.
    """
    if isinstance(value, str):
        items = [p.strip() for p in value.split(",")]
    elif isinstance(value, list | tuple) and all(isinstance(p, str) for p in value):
        items = [p.strip() for p in value]
    else:
        raise ParameterError(f"parameter {name}: expected a list of topic patterns, "
                             f"got {value!r}")
    items = [p for p in items if p]
    for p in items:
        if not p.startswith("/"):
            raise ParameterError(f"parameter {name}: pattern {p!r} must start with '/'")
    return tuple(items)
