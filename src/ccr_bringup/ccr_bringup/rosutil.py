"""Small rclpy-side helpers of the recorder and the player."""

from __future__ import annotations

import importlib
from typing import Any

from .msgdefs import split_type


def import_message_type(type_name: str) -> Any:
    """The Python class of a ROS type name (``pkg/msg/Type``); ImportError if not installed."""
    pkg, ns, name = split_type(type_name)
    module = importlib.import_module(f"{pkg}.{ns}")
    try:
        return getattr(module, name)
    except AttributeError as exc:
        raise ImportError(f"{pkg}.{ns} has no type {name} ({type_name})") from exc
