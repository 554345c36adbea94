"""A node's parameters declared from its schema (params.py), one descriptor per parameter.

``declare`` reads what the node was given (params files, ``-p``), checks it against the schema
before anything is declared (so a malformed value is refused naming the parameter, instead of
rclpy's own type error), and declares every schema parameter with its checked value or default:
its own ParameterDescriptor with the ROS type, the range (FloatingPointRange / IntegerRange),
the description and ``read_only`` for the parameters a restart must change. So a parameter
listing shows every parameter, and the describe service says what each one is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from .params import Param, Schema, is_ros_own

T = TypeVar("T")


def plain(value: Any) -> Any:
    """rclpy hands arrays back as array.array or tuples; the schema checks lists."""
    if isinstance(value, list | tuple) or type(value).__name__ == "array":
        return list(value)
    return value


def given_parameters(node: Node) -> dict[str, Any]:
    """What the node was given for its own parameters (params files and ``-p``), by name.

    rclpy keeps these overrides until a parameter is declared; it has no public accessor for
    them, hence the one private attribute read here.
    """
    overrides: Mapping[str, Parameter] = node._parameter_overrides  # noqa: SLF001
    return {name: plain(p.value) for name, p in overrides.items()
            if not is_ros_own(name) and p.type_ != Parameter.Type.NOT_SET}


def descriptor(p: Param) -> ParameterDescriptor:
    """The ROS descriptor of one schema parameter."""
    d = ParameterDescriptor(name=p.name, type=getattr(ParameterType, p.ros_type),
                            description=p.full_description, read_only=not p.dynamic)
    if p.choices:
        d.additional_constraints = f"one of: {', '.join(p.choices)}"
    rng = p.range
    if rng is not None:
        if p.is_integer:
            d.integer_range = [IntegerRange(from_value=rng[0], to_value=rng[1], step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=rng[0], to_value=rng[1],
                                                         step=0.0)]
    return d


def declare(node: Node, schema: Schema, build: Callable[[dict[str, Any]], T] | None = None,
            *, extra: Mapping[str, Any] | None = None,
            on_refused: Callable[[str], None] | None = None) -> T | dict[str, Any]:
    """Check the node's given parameters and declare every parameter of ``schema``.

    ``build`` (e.g. a dataclass's ``from_mapping``) gets the defaults overridden by the given
    mapping and ``extra`` (values from elsewhere, e.g. a command-line argument), and does the
    node's own checks over the schema's; its result is returned (else the validated mapping).
    Both raise ParameterError naming the parameter, before anything is declared.
    ``on_refused`` hears every attempt to change a read-only parameter while running (rclpy
    refuses it).
    """
    given = given_parameters(node)
    if extra:
        given.update(extra)
    # the node has every default, so a parameter required of a bare mapping is never missing
    given = {**{p.name: p.default for p in schema if p.default is not None}, **given}
    values = schema.validate(given)
    result = build(given) if build is not None else None
    for p in schema:
        value = values[p.name]
        initial: Any = (Parameter.Type(getattr(ParameterType, p.ros_type)) if value is None
                        else p.to_ros(value))
        node.declare_parameter(p.name, initial, descriptor(p), ignore_override=True)
    if on_refused is not None:
        read_only = {p.name for p in schema if not p.dynamic}

        def _pre_set(params: list[Parameter]) -> list[Parameter]:
            for prm in params:
                if prm.name in read_only:
                    on_refused(f"{prm.name}: read-only while running "
                               "(restart the node to change it)")
            return params

        node.add_pre_set_parameters_callback(_pre_set)
    return result if build is not None else values
