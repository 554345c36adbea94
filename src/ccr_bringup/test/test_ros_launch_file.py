"""launch/ccr.launch.py without launch/launch_ros (not installable here): it compiles and
loads, declares every argument, and the graph-to-node translation it calls
(launch_file.ros_launch_entities) gives launch_ros what the ccr-launch command lines hold."""

from __future__ import annotations

import ast
import importlib.util
import os
from pathlib import Path
from types import ModuleType

import pytest

from ccr_bringup.launch_cli import resolve_launch_file, shipped_graph_dir
from ccr_bringup.launch_file import (
    NON_BLOCKING_TRANSPORTS,
    TRANSPORTS_ENV,
    LaunchFileError,
    load_launch,
    ros_launch_entities,
)

LAUNCH_FILE = shipped_graph_dir().parent / "launch" / "ccr.launch.py"
DECLARED = {"graph", "host", "mode", "scenario", "record", "namespace", "port", "vicon_host",
            "mocap_type", "subjects"}
#: keywords of launch_ros.actions.Node (its own and those it hands to ExecuteProcess)
NODE_KEYWORDS = {"package", "executable", "name", "namespace", "parameters", "remappings",
                 "output", "additional_env"}


def load_module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("ccr_launch_file_under_test", LAUNCH_FILE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_launch_file_loads_without_launch_ros() -> None:
    compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), "exec")
    module = load_module()
    assert callable(module.generate_launch_description)
    tree = ast.parse(LAUNCH_FILE.read_text())
    top_imports = {a.name.split(".")[0] for n in tree.body if isinstance(n, ast.Import)
                   for a in n.names}
    top_imports |= {(n.module or "").split(".")[0] for n in tree.body
                    if isinstance(n, ast.ImportFrom)}
    assert not top_imports & {"launch", "launch_ros"}, top_imports


def test_the_launch_file_declares_every_argument() -> None:
    """graph plus each of ARGUMENTS, read from the DeclareLaunchArgument calls themselves."""
    module = load_module()
    assert set(module.ARGUMENTS) | {"graph", "host"} == DECLARED
    tree = ast.parse(LAUNCH_FILE.read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, "id", "") == "DeclareLaunchArgument"]
    literal = {c.args[0].value for c in calls if isinstance(c.args[0], ast.Constant)}
    looped = any(isinstance(c.args[0], ast.Name) for c in calls)  # one per ARGUMENTS entry
    assert literal == {"graph", "host"} and looped


def test_the_host_argument_starts_one_hosts_part_with_its_discovery() -> None:
    module = load_module()
    desc, discovery = module.launch_plan({"graph": "hardware", "host": "control,bus",
                                          "record": ""})
    assert {n.name for n in desc.nodes} == {"recorder", "bridge", "controller", "driver"}
    assert discovery["ROS_AUTOMATIC_DISCOVERY_RANGE"] in ("SUBNET", "LOCALHOST")
    desc, discovery = module.launch_plan({"graph": "hardware", "host": ""})
    assert "vicon_source" in {n.name for n in desc.nodes}
    transports = {TRANSPORTS_ENV: os.environ.get(TRANSPORTS_ENV, "").strip()
                  or NON_BLOCKING_TRANSPORTS}
    assert discovery == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "",
                         **transports}


def test_launch_configurations_reach_the_graph_by_name() -> None:
    module = load_module()
    declared = {"mode": "adaptive", "record": "false", "output": "", "seed": "0"}
    given = {"graph": "sim", "mode": "nominal", "record": "", "namespace": "/rig2",
             "port": "", "output": "b.mcap", "unrelated": "x"}
    assert module.graph_overrides(declared, given) == {
        "mode": "nominal", "namespace": "/rig2", "output": "b.mcap"}
    # an argument the graph does not take, given a value, is refused by load_launch by name
    over = module.graph_overrides(declared, {"port": "/dev/ttyUSB0"})
    with pytest.raises(LaunchFileError, match="arguments.port"):
        load_launch(resolve_launch_file("sim"), over)


@pytest.mark.parametrize("graph", ["sim", "sim_rig", "hardware", "rehearsal"])
@pytest.mark.parametrize("namespace", ["", "/rig2"])
def test_every_graph_translates_to_launch_ros_nodes(graph: str, namespace: str) -> None:
    """Each ROS node of the graph becomes a Node with its package, executable, params files
    then overrides, namespace and clock remap: the same as ccr-launch's command line."""
    desc = load_launch(resolve_launch_file(graph), {"record": "true", "namespace": namespace})
    entities = ros_launch_entities(desc)
    assert len(entities) == len(desc.nodes)
    for node, entity in zip(desc.nodes, entities, strict=True):
        if node.members:  # a container (the sim graph's loop): its own command line
            assert entity["kind"] == "process" and entity["cmd"] == list(node.argv)
            assert entity["name"] == node.name and entity["required"] == node.required
            continue
        want = "lifecycle_node" if node.lifecycle else "node"  # the driver: configured, activated
        assert entity["kind"] == want and entity["required"] == node.required
        kwargs = {k: v for k, v in entity.items() if k not in ("kind", "required")}
        assert set(kwargs) <= NODE_KEYWORDS, set(kwargs) - NODE_KEYWORDS
        assert Path(node.argv[0]).name == entity["executable"]
        files = [a for i, a in enumerate(node.argv) if node.argv[i - 1] == "--params-file"]
        assert entity["parameters"][:len(files)] == files
        overrides = entity["parameters"][len(files):]
        assert overrides == ([dict(node.parameters)] if node.parameters else [])
        for pname, value in node.parameters.items():
            assert f"{pname}:=" in " ".join(node.argv)
            assert isinstance(value, (bool, int, float, str, list)), (pname, value)
        if namespace:
            assert entity["namespace"] == "/rig2"
            assert entity["remappings"] == [("/clock", "/rig2/clock")]
        else:
            assert entity["namespace"] is None and entity["remappings"] == []
    names = [e.get("package") for e in entities]
    assert names[0] == "ccr_bringup"  # the recorder first, as ccr-launch starts it
    if graph in ("hardware", "rehearsal"):
        assert [e["kind"] for e in entities].count("lifecycle_node") == 1
    if graph == "hardware":
        desc = load_launch(resolve_launch_file(graph), {"port": "/dev/ttyACM3",
                                                        "vicon_host": "10.0.0.2:801"})
        by_exe = {e["executable"]: e for e in ros_launch_entities(desc)}
        assert by_exe["ccr_dynamixel_driver_node"]["parameters"][-1]["port"] == "/dev/ttyACM3"
        assert by_exe["ccr_vicon_source_node"]["parameters"][-1]["host"] == "10.0.0.2:801"


def test_bare_commands_become_processes(tmp_path: Path) -> None:
    path = tmp_path / "g.graph.yaml"
    path.write_text("nodes:\n  - {name: tool, command: [echo, hi], required: true}\n")
    (entity,) = ros_launch_entities(load_launch(path, {"namespace": "/rig2"}))
    assert entity == {"kind": "process", "cmd": ["echo", "hi"], "name": "tool",
                      "output": "screen", "additional_env": {}, "required": True}
