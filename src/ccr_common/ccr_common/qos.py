"""The QoS profiles of the CCR graph's streams (the depths are in topics.py).

Sensor streams (markers, midpoint, tip poses) keep only their newest samples: a late sample is
worthless, and a control path's inputs keep one (newest_sample, newest_command). Their
publishers are reliable and their subscribers best effort, so a subscriber
hears either kind of publisher. Commands and states are reliable at both ends.
"""

from __future__ import annotations

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import topics


def _profile(depth: int, reliability: ReliabilityPolicy) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability)


def sensor_publisher() -> QoSProfile:
    """Publisher of a sensor stream: keep-last SENSOR_DEPTH, reliable."""
    return _profile(topics.SENSOR_DEPTH, ReliabilityPolicy.RELIABLE)


def sensor_subscriber() -> QoSProfile:
    """Subscriber of a sensor stream: keep-last SENSOR_DEPTH, best effort (hears both kinds)."""
    return _profile(topics.SENSOR_DEPTH, ReliabilityPolicy.BEST_EFFORT)


def newest_sample() -> QoSProfile:
    """A control path's sensor input: keep-last NEWEST_DEPTH, best effort (hears both kinds)."""
    return _profile(topics.NEWEST_DEPTH, ReliabilityPolicy.BEST_EFFORT)


def newest_command() -> QoSProfile:
    """A control path's command input: keep-last NEWEST_DEPTH, reliable (a reliable
    publisher's resent history then delivers only its newest sample, never a stale burst)."""
    return _profile(topics.NEWEST_DEPTH, ReliabilityPolicy.RELIABLE)


def reliable() -> QoSProfile:
    """Commands, states, /clock and /diagnostics: keep-last COMMAND_DEPTH, reliable."""
    return _profile(topics.COMMAND_DEPTH, ReliabilityPolicy.RELIABLE)
