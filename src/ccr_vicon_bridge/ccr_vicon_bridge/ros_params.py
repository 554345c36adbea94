"""The parameters an rclpy node of this package was given, ready for its own validation."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

#: parameters every rclpy node has; not ours to validate
ROS_OWN = frozenset({"use_sim_time", "start_type_description_service"})


def given_parameters(node: Node, defaults: Mapping[str, Any]) -> dict[str, Any]:
    """The node's parameters by name: every default is declared with any type (a wrong type
    then reaches the validation, whose error names the parameter); ROS's own parameters, QoS
    overrides and unset ones are left out; arrays become lists."""
    any_type = ParameterDescriptor(dynamic_typing=True)
    for name, default in defaults.items():
        if not node.has_parameter(name):
            node.declare_parameter(name, default, any_type)
    values: dict[str, Any] = {}
    for name, param in node.get_parameters_by_prefix("").items():
        if (name in ROS_OWN or name.startswith("qos_overrides.")
                or param.type_ == Parameter.Type.NOT_SET):
            continue
        v = param.value
        values[name] = list(v) if isinstance(v, list | tuple) or type(v).__name__ == "array" \
            else v
    return values
