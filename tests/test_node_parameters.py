"""Every node's parameters against its schema: the shipped YAML files, what the running node's
describe service reports, and the exit status 2 with one line naming a malformed parameter."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ccr_common.params import load_param_file
from ccr_nodes import NODES, NodeEntry, entry
from ros_helpers import RosPeer, console_script, wait_until

READY_TIMEOUT = 180.0  # the controller compiles its model kernels on a cold cache
EXIT_TIMEOUT = 90.0


@pytest.mark.parametrize("node", NODES, ids=lambda e: e.executable)
def test_shipped_yaml_holds_exactly_the_schema_defaults(node: NodeEntry) -> None:
    """The shipped file, read as rcl reads it for the node, sets every parameter that has a
    default, to it (checked as the node checks it), and nothing else but the keys the file
    lists as extras (rclpy's own); a parameter without a default ("derived") stays unset."""
    schema = node.schema
    given = load_param_file(node.config, schema.node_name)
    assert given, f"{node.config} gives {schema.node_name} nothing"
    checked = schema.validate(given)
    for p in schema:
        if p.default is None:
            assert p.name not in given, f"{node.config}: {p.name} has no default but is set"
            continue
        assert p.name in given, f"{node.config}: {p.name} (default {p.default!r}) missing"
        assert checked[p.name] == p.check(p.default), (
            f"{node.config}: {p.name} is {given[p.name]!r}, the schema's default {p.default!r}")
    extras = set(given) - set(schema.names())
    assert extras == node.extras, f"{node.config}: keys no schema holds: {sorted(extras)}"


@pytest.mark.parametrize("node", NODES, ids=lambda e: e.executable)
def test_every_parameter_is_described(node: NodeEntry) -> None:
    for p in node.schema:
        assert p.description.strip(), f"{node.executable}: {p.name} has no description"


# ---------------------------------------------------------------------------- running nodes
@pytest.fixture
def peer() -> Iterator[RosPeer]:
    p = RosPeer("ccr_parameter_probe")
    yield p
    p.close()


@pytest.fixture
def emulator():
    from ccr_dynamixel_driver.emulator_process import EmulatorProcess

    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        yield emu


def _inputs(tmp_path: Path, emulator_port: str) -> dict[str, list[str]]:
    """-p overrides that let each node start here (no hardware, no network)."""
    from ccr_bringup.bag_writer import BagWriter
    from ccr_vicon_bridge.sources import RawFrame, write_csv

    write_csv(tmp_path / "cap.csv", [RawFrame(("m0",), np.array([[1.0, 2.0, 3.0]]),
                                              np.zeros(1, bool), i) for i in range(3)])
    with BagWriter(tmp_path / "in.mcap") as w:
        w.write("/ccr/a", "std_msgs/msg/String", bytes([0, 1, 0, 0, 2, 0, 0, 0, 65, 0]),
                1_000_000_000)
    return {
        "ccr_sim_node": ["start_paused:=true"],
        "ccr_controller_node": [],
        "ccr_vicon_bridge_node": [],
        "ccr_vicon_source_node": ["backend:=csv", f"csv_file:={tmp_path / 'cap.csv'}",
                                  "loop:=true", "rate:=10.0"],
        "ccr_dynamixel_driver_node": [f"port:={emulator_port}"],
        "ccr_dynamixel_emulator_node": [f"link:={tmp_path / 'ttyDXL'}"],
        "ccr_recorder": [f"output:={tmp_path / 'out.mcap'}"],
        "ccr_player": [f"input:={tmp_path / 'in.mcap'}", "start_delay:=600.0"],
    }


def _cmd(executable: str, overrides: list[str]) -> list[str]:
    args: list[str] = [str(console_script(executable)), "--ros-args"]
    for o in overrides:
        args += ["-p", o]
    return args


def _wait_up(peer: RosPeer, service: str, proc, exe: str) -> None:
    """Until the node's service is there, or the node has exited."""
    from rcl_interfaces.srv import ListParameters

    client = peer.node.create_client(ListParameters, service)
    try:
        wait_until(lambda: client.wait_for_service(timeout_sec=0.5)
                   or proc.returncode is not None, READY_TIMEOUT, what=f"{exe} up")
    finally:
        peer.node.destroy_client(client)


def _range(descriptor, integer: bool) -> tuple[float, float] | None:
    ranges = descriptor.integer_range if integer else descriptor.floating_point_range
    return None if not ranges else (ranges[0].from_value, ranges[0].to_value)


def test_every_node_describes_every_parameter_as_its_schema(spawn, peer, tmp_path,
                                                            emulator) -> None:
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters

    inputs = _inputs(tmp_path, emulator.port)
    procs = {e.executable: spawn(_cmd(e.executable, inputs[e.executable]), name=e.executable)
             for e in NODES}
    for exe, proc in procs.items():
        node = entry(exe)
        schema = node.schema
        fqn = f"/{schema.node_name}"
        names = list(schema.names())
        _wait_up(peer, f"{fqn}/list_parameters", proc, exe)
        assert proc.returncode is None, f"{exe} exited:\n{proc.output()[-3000:]}"
        listed = peer.call(ListParameters, f"{fqn}/list_parameters", ListParameters.Request())
        assert set(names) <= set(listed.result.names), (exe, set(names) - set(listed.result.names))
        described = peer.call(DescribeParameters, f"{fqn}/describe_parameters",
                              DescribeParameters.Request(names=names)).descriptors
        assert [d.name for d in described] == names, exe
        for p, d in zip(schema, described, strict=True):
            where = f"{exe}: {p.name}"
            assert d.type == getattr(ParameterType, p.ros_type), where
            assert d.read_only == (not p.dynamic), where
            assert d.description == p.full_description, where
            assert _range(d, p.is_integer) == p.range, (where, d)
            assert _range(d, not p.is_integer) is None, where
        # every parameter nobody set has its schema default
        given = {o.split(":=")[0] for o in inputs[exe]}
        unset = [p for p in schema if p.default is not None and p.name not in given]
        values = peer.call(GetParameters, f"{fqn}/get_parameters",
                           GetParameters.Request(names=[p.name for p in unset])).values
        for p, v in zip(unset, values, strict=True):
            assert _value(v) == _expected(p.to_ros(p.check(p.default))), f"{exe}: {p.name}"
    for exe, proc in procs.items():
        assert proc.returncode is None, f"{exe} exited:\n{proc.output()[-3000:]}"


def _value(v):
    from rcl_interfaces.msg import ParameterType as T

    return {T.PARAMETER_BOOL: lambda: v.bool_value,
            T.PARAMETER_INTEGER: lambda: v.integer_value,
            T.PARAMETER_DOUBLE: lambda: v.double_value,
            T.PARAMETER_STRING: lambda: v.string_value,
            T.PARAMETER_INTEGER_ARRAY: lambda: list(v.integer_array_value),
            T.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
            T.PARAMETER_STRING_ARRAY: lambda: list(v.string_array_value)}[v.type]()


def _expected(x):
    return list(x) if isinstance(x, list | tuple) else x


# one malformed value per node: ranges, types (caught before rclpy's own type check), choices
BAD = [
    ("ccr_sim_node", "dt:=-1.0", "dt"),
    ("ccr_controller_node", "tension_bound:=abc", "tension_bound"),
    ("ccr_vicon_bridge_node", "estimator:=spline", "estimator"),
    ("ccr_vicon_source_node", "rate:=0.0", "rate"),
    ("ccr_dynamixel_driver_node", "torque_limit:=0", "torque_limit"),
    ("ccr_dynamixel_emulator_node", "publish_rate:=0.0", "publish_rate"),
    ("ccr_recorder", "flush_messages:=many", "flush_messages"),
    ("ccr_player", "rate:=-2.0", "rate"),
]


def test_every_node_exits_2_with_one_line_naming_a_bad_parameter(spawn) -> None:
    assert sorted(exe for exe, _, _ in BAD) == sorted(e.executable for e in NODES)
    procs = [(exe, name, spawn(_cmd(exe, [override]), name=f"{exe}-bad"))
             for exe, override, name in BAD]
    for exe, name, proc in procs:
        rc = proc.wait(timeout=EXIT_TIMEOUT)
        out = proc.output()
        assert rc == 2, f"{exe}: exit {rc}\n{out[-3000:]}"
        lines = [line for line in out.splitlines() if f"'{name}'" in line]
        assert len(lines) == 1, (exe, out[-3000:])
        assert lines[0].startswith(f"{exe}: invalid parameters: parameter '{name}': "), lines
        assert "Traceback" not in out, out[-3000:]


def test_inf_is_a_valid_range_end() -> None:
    """Open ranges go to ROS as +-inf (doubles) or the int64 limits; rclpy compares with them."""
    from ccr_common.node import descriptor

    p = entry("ccr_controller_node").schema["tension_bound"]
    d = descriptor(p)
    assert d.floating_point_range[0].from_value == 0.0
    assert math.isinf(d.floating_point_range[0].to_value)
