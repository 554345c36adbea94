"""ccr_msgs: the field layout other tools rely on, and a CDR round trip through rclpy."""

from __future__ import annotations

import importlib
import inspect
import math
import random
import re

import pytest
from rclpy.serialization import deserialize_message, serialize_message

import ccr_msgs.msg

EXPECTED_TYPES = ("MarkerArray", "TendonCommand", "ControllerState", "PlantState",
                  "CommandApplied", "LoopTiming")

# Field names and types other tools rely on; more fields may be added, none removed.
REQUIRED_FIELDS = {
    "MarkerArray": {
        "header": "std_msgs/Header",
        "names": "sequence<string>",
        "positions": "sequence<geometry_msgs/Point>",
        "occluded": "sequence<boolean>",
        "frame_number": "uint64",
    },
    "TendonCommand": {
        "header": "std_msgs/Header",
        "names": "sequence<string>",
        "tension": "sequence<double>",
        "displacement": "sequence<double>",
        "saturated": "sequence<boolean>",
    },
    "ControllerState": {
        "header": "std_msgs/Header",
        "mode": "string",
        "x": "geometry_msgs/Point",
        "x_desired": "geometry_msgs/Point",
        "error": "geometry_msgs/Vector3",
        "error_norm": "double",
        "s": "sequence<double>",
        "theta_hat": "sequence<double>",
        "tau": "sequence<double>",
        "lyapunov": "double",
        "saturation_events": "uint32",
    },
    "PlantState": {
        "header": "std_msgs/Header",
        "q": "sequence<double>",
        "qdot": "sequence<double>",
        "midpoint": "geometry_msgs/Point",
        "constraint_error": "double",
        "kinetic_energy": "double",
        "potential_energy": "double",
        "tension": "sequence<double>",
    },
    "CommandApplied": {
        "header": "std_msgs/Header",
        "applied": "builtin_interfaces/Time",
        "names": "sequence<string>",
        "displacement": "sequence<double>",
    },
    "LoopTiming": {
        "header": "std_msgs/Header",
        "input_age": "double",
        "compute_time": "double",
        "delay_estimate": "double",
        "horizon": "double",
        "skipped_inputs": "uint32",
    },
}

_INT_RANGES = {
    "uint8": (0, 2**8 - 1), "uint16": (0, 2**16 - 1), "uint32": (0, 2**32 - 1),
    "uint64": (0, 2**64 - 1), "int8": (-(2**7), 2**7 - 1), "int16": (-(2**15), 2**15 - 1),
    "int32": (-(2**31), 2**31 - 1), "int64": (-(2**63), 2**63 - 1),
    "octet": (0, 255), "byte": (0, 255),
}


def _message_class(type_name: str) -> type:
    pkg, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _value(type_name: str, rng: random.Random):
    """A non-default value of a rosidl field type, so a dropped field shows up."""
    m = re.fullmatch(r"sequence<(.+?)(?:, \d+)?>", type_name)
    if m:
        return [_value(m.group(1), rng) for _ in range(rng.randint(2, 5))]
    if type_name in ("double", "float"):
        # float32 fields round; use values exact in binary32 so equality still holds
        return rng.randint(-(2**20), 2**20) / 1024.0
    if type_name == "boolean":
        return rng.random() < 0.5
    if type_name == "string":
        return "".join(rng.choice("abcxyz_019") for _ in range(rng.randint(1, 12)))
    if type_name in _INT_RANGES:
        lo, hi = _INT_RANGES[type_name]
        return rng.choice([lo, hi, rng.randint(lo, hi)])
    if "/" in type_name:
        return _filled(_message_class(type_name), rng)
    raise AssertionError(f"no filler for field type {type_name!r}")


def _filled(cls: type, rng: random.Random):
    msg = cls()
    for field, type_name in cls.get_fields_and_field_types().items():
        setattr(msg, field, _value(type_name, rng))
    return msg


# Every message type the package has: a type added later gets the round trip for free.
ALL_TYPES = tuple(sorted(
    name for name, obj in inspect.getmembers(ccr_msgs.msg, inspect.isclass)
    if hasattr(obj, "get_fields_and_field_types")
))


def test_expected_types_exist() -> None:
    assert set(EXPECTED_TYPES) <= set(ALL_TYPES), ALL_TYPES


@pytest.mark.parametrize("type_name", EXPECTED_TYPES)
def test_required_fields(type_name: str) -> None:
    fields = getattr(ccr_msgs.msg, type_name).get_fields_and_field_types()
    for field, ftype in REQUIRED_FIELDS[type_name].items():
        assert fields.get(field) == ftype, (type_name, field, fields.get(field))


@pytest.mark.parametrize("type_name", ALL_TYPES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_round_trip_unchanged(type_name: str, seed: int) -> None:
    cls = getattr(ccr_msgs.msg, type_name)
    msg = _filled(cls, random.Random(f"{type_name}-{seed}"))
    assert msg != cls(), "filler produced a default message: the test would prove nothing"
    data = serialize_message(msg)
    assert isinstance(data, bytes) and len(data) > 20
    back = deserialize_message(data, cls)
    assert back == msg
    # and it re-encodes to the same content: not always the same bytes, since the serializer
    # leaves the CDR alignment padding after a string uninitialized (seen after the header's
    # frame_id when a float64 follows it)
    again = serialize_message(back)
    assert len(again) == len(data)
    assert deserialize_message(again, cls) == msg


def test_tendon_command_values_survive_exactly() -> None:
    msg = ccr_msgs.msg.TendonCommand()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_000_000
    msg.header.frame_id = "world"
    msg.names = ["u1", "u2", "u3"]
    msg.tension = [20.0, -19.999999999, 1e-300]
    msg.displacement = [0.0123, -4.5e-6, 0.0]
    msg.saturated = [True, False, False]
    back = deserialize_message(serialize_message(msg), ccr_msgs.msg.TendonCommand)
    assert list(back.names) == ["u1", "u2", "u3"]
    assert list(back.tension) == [20.0, -19.999999999, 1e-300]
    assert list(back.displacement) == [0.0123, -4.5e-6, 0.0]
    assert list(back.saturated) == [True, False, False]
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (12, 345_000_000)


def test_marker_array_large_frame_number_and_positions() -> None:
    from geometry_msgs.msg import Point

    msg = ccr_msgs.msg.MarkerArray(frame_number=2**64 - 2)
    msg.names = ["base_0", "arm1_tip_3"]
    msg.positions = [Point(x=0.001, y=-0.629, z=0.3316), Point()]
    msg.occluded = [False, True]
    back = deserialize_message(serialize_message(msg), ccr_msgs.msg.MarkerArray)
    assert back.frame_number == 2**64 - 2
    assert (back.positions[0].x, back.positions[0].y, back.positions[0].z) == (
        0.001, -0.629, 0.3316,
    )
    assert list(back.occluded) == [False, True]


def test_controller_state_nan_lyapunov_survives() -> None:
    msg = ccr_msgs.msg.ControllerState(mode="adaptive", lyapunov=math.nan, error_norm=2.03e-3)
    back = deserialize_message(serialize_message(msg), ccr_msgs.msg.ControllerState)
    assert math.isnan(back.lyapunov)
    assert back.mode == "adaptive" and back.error_norm == 2.03e-3
