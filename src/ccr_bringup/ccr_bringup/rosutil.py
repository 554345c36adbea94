"""Small rclpy-side helpers of the recorder and the player."""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from .msgdefs import split_type
from .params import ROS_BUILTIN


def import_message_type(type_name: str) -> Any:
    """The Python class of a ROS type name (``pkg/msg/Type``); ImportError if not installed."""
    pkg, ns, name = split_type(type_name)
    module = importlib.import_module(f"{pkg}.{ns}")
    try:
        return getattr(module, name)
    except AttributeError as exc:
        raise ImportError(f"{pkg}.{ns} has no type {name} ({type_name})") from exc


def given_parameters(node: Node, defaults: Mapping[str, Any]) -> dict[str, Any]:
    """The node's parameters by name, for our own validation: every default is declared with
    any type (a wrong type then reaches the validation and its error names the parameter);
    ROS's own parameters, QoS overrides and unset ones are left out; arrays become lists."""
    any_type = ParameterDescriptor(dynamic_typing=True)
    for name, default in defaults.items():
        if not node.has_parameter(name):
            node.declare_parameter(name, default, any_type)
    given: dict[str, Any] = {}
    for name, param in node.get_parameters_by_prefix("").items():
        if (name in ROS_BUILTIN or name.startswith("qos_overrides.")
                or param.type_ == Parameter.Type.NOT_SET):
            continue
        value = param.value
        given[name] = list(value) if isinstance(value, list | tuple) else value
    return given
