"""Parameter schemas of the CCR nodes: one entry per parameter, the only place its default lives.

A node's schema is a ``Schema`` of ``Param`` entries (name, kind, default, description, range,
choices, whether it may change while running). From it come

- the validation of what the node was given (``Schema.validate``: unknown names refused, every
  value checked and normalised, defaults filled in; every error is a ``ParameterError`` that
  names the parameter),
- the ROS declaration with one descriptor per parameter (``ccr_common.node.declare``),
- the reading of a ``--params-file`` (``load_param_file``),
- the shipped YAML files and docs/parameters.md (``ccr_common.param_files`` writes them,
  ``make params``).

Adding a parameter is one entry, e.g.
``Param("gamma_leak", "double", 0.0, "1/s, leakage of the adaptation law", minimum=0.0)``;
its value then arrives, checked, in the mapping ``validate`` returns. Checks that involve
several parameters (one bound below another, a file that must exist) stay with the node's own
parameter dataclass, after ``validate``. No ROS import here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

#: parameters rclpy gives every node; accepted and left to rclpy
ROS_OWN = frozenset({"use_sim_time", "start_type_description_service"})

#: the kinds a parameter can have, each with its ROS parameter type name
#: (``patterns``: shell-style topic globs, given as a list or one comma-separated string; ROS
#: holds them as that string, since a params file cannot give an empty list)
KINDS: dict[str, str] = {
    "bool": "PARAMETER_BOOL",
    "integer": "PARAMETER_INTEGER",
    "double": "PARAMETER_DOUBLE",
    "string": "PARAMETER_STRING",
    "integer_array": "PARAMETER_INTEGER_ARRAY",
    "double_array": "PARAMETER_DOUBLE_ARRAY",
    "string_array": "PARAMETER_STRING_ARRAY",
    "patterns": "PARAMETER_STRING",
}

INT64_MAX = 2**63 - 1


def is_ros_own(name: str) -> bool:
    """rclpy's own parameters and QoS overrides: not part of any schema."""
    return name in ROS_OWN or name.startswith("qos_overrides.")


class ParameterError(ValueError):
    """A node parameter is missing, unknown or malformed; the message names it."""

    def __init__(self, name: str, detail: str) -> None:
        super().__init__(f"parameter '{name}': {detail}")
        self.name = name
        self.key = name
        self.detail = detail


def _g(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Param:
    """One parameter. ``default`` None: not set unless given (the node then derives a value).

    Range: ``minimum``/``maximum`` inclusive, ``positive`` strictly above 0 (the ROS range then
    starts at 0); for arrays they bound every entry. ``choices``: the allowed strings.
    ``size``: the exact length of an array. ``dynamic``: may change while the node runs
    (otherwise the ROS descriptor is read-only). ``required``: a mapping validated without it
    is refused (the node itself always has the default).
    """

    name: str
    kind: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    positive: bool = False
    choices: tuple[str, ...] = ()
    size: int | None = None
    dynamic: bool = False
    required: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"parameter '{self.name}': unknown kind {self.kind!r} "
                             f"(one of {sorted(KINDS)})")
        if self.default is not None:
            self.check(self.default)  # a schema with a malformed default fails at import

    # ------------------------------------------------------------------ what ROS is told
    @property
    def ros_type(self) -> str:
        return KINDS[self.kind]

    @property
    def is_integer(self) -> bool:
        return self.kind in ("integer", "integer_array")

    @property
    def is_number(self) -> bool:
        return self.kind in ("integer", "integer_array", "double", "double_array")

    @property
    def range(self) -> tuple[float, float] | None:
        """(from, to) of the ROS descriptor, or None; an open end is the type's limit."""
        if not self.is_number or (self.minimum is None and self.maximum is None
                                  and not self.positive):
            return None
        lo = 0.0 if self.positive and self.minimum is None else self.minimum
        if self.is_integer:
            return (int(lo) if lo is not None else -INT64_MAX - 1,
                    int(self.maximum) if self.maximum is not None else INT64_MAX)
        return (float(lo) if lo is not None else -math.inf,
                float(self.maximum) if self.maximum is not None else math.inf)

    @property
    def full_description(self) -> str:
        text = self.description
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        if self.positive:
            text += " (> 0)"
        if not self.dynamic:
            text += " [restart to change]"
        return text

    # ------------------------------------------------------------------ checking
    def fail(self, detail: str) -> ParameterError:
        return ParameterError(self.name, detail)

    def check(self, value: Any) -> Any:
        """The value in its normalised form (float, int, bool, str, list, patterns tuple), or
        ParameterError naming this parameter and what was expected."""
        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise self.fail(f"expected true or false, got {value!r}")
            return value
        if kind == "string":
            if self.choices and (not isinstance(value, str) or value not in self.choices):
                raise self.fail(f"expected one of {list(self.choices)}, got {value!r}")
            if not isinstance(value, str):
                raise self.fail(f"expected a string, got {value!r}")
            return value
        if kind == "patterns":
            return self._patterns(value)
        if kind in ("integer", "double"):
            return self._bounded(self._scalar(value, value), value)
        return self._array(value)

    def _scalar(self, v: Any, shown: Any) -> float | int:
        if isinstance(v, bool) or not isinstance(v, int | float):
            what = "an integer" if self.is_integer else "a number"
            raise self.fail(f"expected {what}, got {shown!r}")
        if not math.isfinite(v):
            raise self.fail(f"expected a finite number, got {shown!r}")
        if self.is_integer:
            if v != int(v):
                raise self.fail(f"expected an integer, got {shown!r}")
            return int(v)
        return float(v)

    def _bounded(self, x: float | int, shown: Any) -> float | int:
        lo, hi = self.minimum, self.maximum
        if hi is not None:
            if self.is_integer:
                interval = f"{lo if lo is not None else '-inf'}..{hi}"
            else:
                interval = (f"(0, {_g(hi)}]" if self.positive else
                            f"[{_g(lo) if lo is not None else '-inf'}, {_g(hi)}]")
            if x > hi or (lo is not None and x < lo) or (self.positive and x <= 0):
                raise self.fail(f"{shown!r} outside {interval}")
            return x
        if self.positive and x <= 0:
            raise self.fail(f"expected a positive number, got {shown!r}")
        if lo is not None and x < lo:
            what = "an integer" if self.is_integer else "a number"
            raise self.fail(f"expected {what} >= {_g(lo)}, got {shown!r}")
        return x

    def _array(self, value: Any) -> list:
        kind = self.kind
        if kind == "double_array" and self.size is None and isinstance(value, int | float) \
                and not isinstance(value, bool):
            value = [value]  # one number for a list of any length
        if kind == "string_array":
            if not isinstance(value, list | tuple) or not all(isinstance(s, str) for s in value):
                raise self.fail(f"expected a list of strings, got {value!r}")
            items: list = list(value)
        else:
            what = "integers" if self.is_integer else "numbers"
            if not isinstance(value, list | tuple):
                expected = (f"a list of {self.size} {what}" if self.size is not None else
                            f"a number or a list of {what}" if kind == "double_array" else
                            f"a list of {what}")
                raise self.fail(f"expected {expected}, got {value!r}")
            if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
                raise self.fail(f"expected a list of {what}, got {value!r}")
            items = [self._bounded(self._scalar(v, value), v) for v in value]
            if not items and kind == "double_array":
                raise self.fail("expected at least one number")
        if self.size is not None and len(items) != self.size:
            raise self.fail(f"expected a list of {self.size} entries, got {value!r}")
        return items

    def _patterns(self, value: Any) -> tuple[str, ...]:
        if isinstance(value, str):
            items = [p.strip() for p in value.split(",")]
        elif isinstance(value, list | tuple) and all(isinstance(p, str) for p in value):
            items = [p.strip() for p in value]
        else:
            raise self.fail(f"expected a list of topic patterns, got {value!r}")
        items = [p for p in items if p]
        for p in items:  # absolute, or relative to the node's namespace; never private
            if p.startswith("~"):
                raise self.fail(f"pattern {p!r}: expected an absolute (/...) or relative "
                                "(ccr/...) topic pattern")
        return tuple(items)

    def to_ros(self, value: Any) -> Any:
        """A checked value as ROS holds it."""
        if self.kind == "patterns":
            return ", ".join(value)
        return value


class Schema:
    """The parameters of one node, in declaration order."""

    def __init__(self, node_name: str, params: Iterable[Param]) -> None:
        self.node_name = node_name
        self.params: dict[str, Param] = {}
        for p in params:
            if p.name in self.params:
                raise ValueError(f"{node_name}: parameter '{p.name}' listed twice")
            self.params[p.name] = p

    def __iter__(self):
        return iter(self.params.values())

    def __getitem__(self, name: str) -> Param:
        return self.params[name]

    def __contains__(self, name: object) -> bool:
        return name in self.params

    def names(self) -> tuple[str, ...]:
        return tuple(self.params)

    def defaults(self) -> dict[str, Any]:
        """name -> default (None: not set), as a params file would give them."""
        return {p.name: (list(p.default) if isinstance(p.default, list | tuple) else p.default)
                for p in self}

    def validate(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """Every parameter by name: the given value checked, else the default (None: not set).

        Unknown names are refused (a typo must not fall back to a default silently); rclpy's
        own parameters are skipped; a given None counts as not given.
        """
        for name in given:
            if name not in self.params and not is_ros_own(name):
                raise ParameterError(name, f"unknown parameter (known: {sorted(self.params)})")
        out: dict[str, Any] = {}
        for p in self:
            value = given.get(p.name)
            if value is None:
                if p.required:
                    raise p.fail("is required")
                out[p.name] = None if p.default is None else p.check(p.default)
            else:
                out[p.name] = p.check(value)
        return out

    def load_file(self, path: str | Path) -> dict[str, Any]:
        return load_param_file(path, self.node_name)


def flatten_parameters(section: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'gains': {'ks': [1e-3]}} -> {'gains.ks': [1e-3]}: ROS 2 names nested parameters so."""
    out: dict[str, Any] = {}
    for key, value in section.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten_parameters(value, name + "."))
        else:
            out[name] = value
    return out


def load_param_file(path: str | Path, node_name: str) -> dict[str, Any]:
    """The parameters a ROS 2 params file gives node ``node_name``.

    Sections ``/**``, ``node_name`` and ``/node_name`` in that order, a later one overriding an
    earlier one (as rcl reads them for a node without namespace); nested mappings become dotted
    names (``gains: {ks: ...}`` is ``gains.ks``), as ROS flattens them.
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read the parameter file: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a ROS parameter file (expected a mapping of nodes)")
    out: dict[str, Any] = {}
    for key in ("/**", node_name, "/" + node_name):
        section = data.get(key)
        if isinstance(section, dict):
            params = section.get("ros__parameters") or {}
            if not isinstance(params, dict):
                raise ValueError(f"{path}: {key}.ros__parameters is not a mapping")
            out.update(flatten_parameters(params))
    return out
