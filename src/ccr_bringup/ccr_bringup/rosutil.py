"""Small rclpy-side helpers of the recorder, the player and ccr-experiment."""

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


def take_serialized(subscription: Any, msg_type: Any, limit: int) -> list[tuple[bytes, dict]]:
    """Up to ``limit`` messages already queued on ``subscription``, serialized, with their
    infos, taken without an executor (the subscription's node need not be spun)."""
    handle = subscription.handle
    taken_all = []
    for _ in range(limit):
        with handle:
            taken = handle.take_message(msg_type, True)
        if taken is None:
            break
        taken_all.append(taken)
    return taken_all
