"""Launch files: substitution, conditions, parameter arguments, resolution and errors."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

from ccr_bringup.launch_cli import (
    graph_name,
    resolve_launch_file,
    shipped_graph_dir,
    shipped_graphs,
)
from ccr_bringup.launch_file import (
    LaunchFileError,
    flatten_parameters,
    load_launch,
    parameter_argument,
    parse_assignments,
)

SHIPPED = ["sim", "sim_rig", "hardware", "rehearsal"]


def write(tmp_path: Path, data: dict, name: str = "graph.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_arguments_substitute_and_keep_their_type_in_parameters(tmp_path: Path) -> None:
    (tmp_path / "p.yaml").write_text("x: {ros__parameters: {a: 1}}\n")
    path = write(tmp_path, {
        "arguments": {"flag": True, "rate": 25.0, "who": "sim"},
        "nodes": [{"name": "n", "package": "ccr_sim", "executable": "ccr_sim_node",
                   "params_files": ["p.yaml"],
                   "parameters": {"publish_midpoint": "$(flag)", "marker_rate": "$(rate)",
                                  "label": "run_$(who)", "gains": {"ks": [1.0e-3]}},
                   "ros_name": "$(who)"}]})
    desc = load_launch(path, {"rate": "250"})
    (node,) = desc.nodes
    assert node.argv[0].endswith("ccr_sim_node")
    i = node.argv.index("--ros-args")
    assert node.argv[i + 1:] == (
        "--params-file", str(tmp_path / "p.yaml"),
        "-p", "publish_midpoint:=true", "-p", "marker_rate:=250", "-p", "label:=run_sim",
        "-p", "gains.ks:=[0.001]", "-r", "__node:=sim")


def test_conditions_select_nodes(tmp_path: Path) -> None:
    nodes = [{"name": "a", "command": ["true"], "condition": "$(sensing) == vicon"},
             {"name": "b", "command": ["true"], "condition": "$(sensing) != vicon"},
             {"name": "c", "command": ["true"], "condition": "not $(record)"},
             {"name": "d", "command": ["true"], "condition": "$(record)"}]
    path = write(tmp_path, {"arguments": {"sensing": "perfect", "record": "false"},
                            "nodes": nodes})
    assert [n.name for n in load_launch(path).nodes] == ["b", "c"]
    assert [n.name for n in load_launch(path, {"sensing": "vicon", "record": "1"}).nodes] == [
        "a", "d"]


def test_parameter_argument_is_yaml_rclpy_can_read() -> None:
    assert parameter_argument("dt", 3.5e-4) == "dt:=0.00035"
    assert parameter_argument("mode", "lockstep") == "mode:=lockstep"
    assert parameter_argument("s", "true") == "s:='true'"  # a string stays a string
    assert parameter_argument("v", [1.0, 2.5]) == "v:=[1.0, 2.5]"
    for value in (3.5e-4, "lockstep", "true", [1.0, 2.5], True, 7, ""):
        text = parameter_argument("k", value).partition(":=")[2]
        assert yaml.safe_load(text) == value
    assert flatten_parameters({"a": {"b": {"c": 1}}, "d": 2}) == {"a.b.c": 1, "d": 2}


@pytest.mark.parametrize(("data", "overrides", "needle"), [
    ({"nodes": []}, {}, "key 'nodes': expected a non-empty list"),
    ({"nodes": [{"name": "n", "command": ["x"], "colour": 1}]}, {}, "nodes[0].colour"),
    ({"nodes": [{"name": "n"}]}, {}, "key 'nodes.n': expected either 'command'"),
    ({"nodes": [{"name": "n", "package": "ccr_sim", "executable": "no_such_exe"}]}, {},
     "nodes.n.executable': expected an installed executable"),
    ({"nodes": [{"name": "n", "command": ["x"], "params_files": ["missing.yaml"]}]}, {},
     "nodes.n.params_files[0]': expected an existing file"),
    ({"nodes": [{"name": "n", "command": ["x"],
                 "params_files": ["package://ccr_sim/config/nope.yaml"]}]}, {},
     "nodes.n.params_files[0]': expected an existing file"),
    ({"nodes": [{"name": "n", "command": ["$(nope)"]}]}, {}, "a declared argument in $(nope)"),
    ({"arguments": {"a": 1}, "nodes": [{"name": "n", "command": ["x"]}]}, {"b": "2"},
     "arguments.b': expected a declared argument"),
    ({"nodes": [{"name": "n", "command": ["x"]}, {"name": "n", "command": ["y"]}]}, {},
     "unique node names"),
    ({"nodes": [{"name": "n", "command": ["x"], "condition": "maybe"}]}, {},
     "nodes.n.condition': expected true or false"),
    ({"nodes": [{"name": "n", "command": ["x"]}], "ready": [{"topic": "/a"}]}, {},
     "ready[0].node': expected this key (missing)"),
    ({"nodes": [{"name": "n", "command": ["x"]}], "stop": ["n"]}, {},
     "stop': expected a list of waves, each a non-empty list of node names"),
    ({"nodes": [{"name": "n", "command": ["x"]}], "stop": [["n"], ["m"]]}, {},
     "stop': expected names of declared nodes"),
    ({"nodes": [{"name": "n", "command": ["x"]}], "stop": [["n"], ["n"]]}, {},
     "stop': expected each node in one wave only"),
    ({"nodes": [{"name": "n", "command": ["x"]}, {"name": "m", "command": ["x"]}],
      "stop": [["n"]]}, {}, "stop': expected every node in a wave (missing: ['m'])"),
])
def test_bad_launch_files_name_the_key(tmp_path: Path, data: dict, overrides: dict,
                                       needle: str) -> None:
    path = write(tmp_path, data)
    with pytest.raises(LaunchFileError) as err:
        load_launch(path, overrides)
    assert str(path) in str(err.value) and needle in str(err.value), str(err.value)


def test_assignments_and_unreadable_files(tmp_path: Path) -> None:
    assert parse_assignments(["mode:=nominal", "output:="]) == {"mode": "nominal", "output": ""}
    with pytest.raises(LaunchFileError, match="expected NAME:=VALUE"):
        parse_assignments(["mode=nominal"])
    with pytest.raises(LaunchFileError, match="cannot read the launch file"):
        load_launch(tmp_path / "absent.yaml")
    (tmp_path / "bad.yaml").write_text("nodes: [\n")
    with pytest.raises(LaunchFileError, match="not valid YAML"):
        load_launch(tmp_path / "bad.yaml")


def test_shipped_graphs_resolve(tmp_path: Path) -> None:
    assert set(SHIPPED) <= set(shipped_graphs())
    assert resolve_launch_file("sim") == shipped_graph_dir() / "sim.graph.yaml"
    assert graph_name(resolve_launch_file("sim_rig")) == "sim_rig"
    # nothing in launch/ but the ROS launch file: no ROS tool takes a graph for launch YAML
    launch = shipped_graph_dir().parent / "launch"
    assert (launch / "ccr.launch.py").is_file()
    assert not [p.name for p in launch.iterdir() if p.suffix in (".yaml", ".yml", ".xml")]
    with pytest.raises(LaunchFileError, match="shipped: "):
        resolve_launch_file("no_such_graph")
    desc = load_launch(resolve_launch_file("sim"), {"mode": "nominal", "record": "false"})
    # the sim and the controller in one process (ccr_container), each with its own arguments
    assert [n.name for n in desc.nodes] == ["loop"]
    assert [m.name for m in desc.nodes[0].members] == ["sim", "controller"]
    assert ("ccr/tendon_command", "ccr_sim") in desc.ready
    assert "start_paused:=false" in desc.spec("sim").argv
    ctrl = desc.spec("controller").argv
    assert "mode:=nominal" in ctrl and "use_sim_time:=true" in ctrl
    assert Path(ctrl[0]).parent == Path(sys.executable).parent  # the venv's console script
    loop = desc.nodes[0].argv
    assert Path(loop[0]).name == "ccr_container" and loop.count("--node") == 2
    assert loop[loop.index("--node", 2) + 1:] == ("ccr_controller_node", *ctrl[1:])


@pytest.mark.parametrize("graph", SHIPPED)
def test_every_shipped_graph_resolves_with_the_recorder(graph: str) -> None:
    """Every executable and parameter file of each shipped graph exists (record on)."""
    desc = load_launch(resolve_launch_file(graph), {"record": "true", "output": "x.mcap"})
    names = [n.name for n in desc.nodes]
    assert names[0] == "recorder"  # started first, stopped last
    for node in desc.nodes:
        assert Path(node.argv[0]).is_file(), (graph, node.name, node.argv[0])
        argv = list(node.argv)
        files = [argv[i + 1] for i, a in enumerate(argv) if a == "--params-file"]
        assert files and all(Path(f).is_file() for f in files), (graph, node.name, files)
        for f in files:  # keyed so that they apply in any namespace (a bare node name would not)
            keys = list(yaml.safe_load(Path(f).read_text()))
            assert all(k == "/**" or k.startswith("/**/") for k in keys), (f, keys)
    if graph != "hardware":
        assert desc.ready, graph  # ccr-experiment can start it paused and wait for the wiring


@pytest.mark.parametrize(("scenario", "dt"), [("regulation", "0.00035"), ("tracking", "0.0004")])
def test_the_sim_graph_takes_the_scenario_time_step_from_the_gains(scenario: str, dt: str) -> None:
    """The lockstep period and the plant step are the scenario's (ccr_controller.gains), not a
    second copy in the launch file; an explicit control_period still wins."""
    desc = load_launch(resolve_launch_file("sim"), {"scenario": scenario})
    sim = desc.spec("sim")
    assert f"dt:={dt}" in sim.argv and f"control_period:={dt}" in sim.argv
    assert desc.arguments["scenario_dt"] == dt
    desc = load_launch(resolve_launch_file("sim"),
                       {"scenario": scenario, "control_period": "0.004"})
    sim = desc.spec("sim")
    assert "control_period:=0.004" in sim.argv and f"dt:={dt}" in sim.argv


def test_a_lifecycle_node_is_named_by_its_ros_name(tmp_path: Path) -> None:
    node = {"name": "drv", "command": ["true"], "ros_name": "ccr_dynamixel_driver",
            "lifecycle": "$(managed)"}
    path = write(tmp_path, {"arguments": {"managed": "true"}, "nodes": [node]})
    assert load_launch(path).nodes[0].lifecycle == "/ccr_dynamixel_driver"
    assert load_launch(path, {"managed": "false"}).nodes[0].lifecycle is None
    del node["ros_name"]
    path = write(tmp_path, {"arguments": {"managed": "true"}, "nodes": [node]})
    with pytest.raises(LaunchFileError,
                       match=r"'nodes\.drv\.ros_name': expected .*lifecycle node"):
        load_launch(path)


def test_the_hardware_graph_brings_the_driver_up_through_its_lifecycle() -> None:
    desc = load_launch(resolve_launch_file("hardware"))
    driver = next(n for n in desc.nodes if n.name == "driver")
    assert driver.lifecycle == "/ccr_dynamixel_driver" and driver.required
    assert [n.name for n in desc.nodes if n.lifecycle] == ["driver"]
    # in a namespace its services move with it
    desc = load_launch(resolve_launch_file("hardware"), {"namespace": "/rig2"})
    driver = next(n for n in desc.nodes if n.name == "driver")
    assert driver.lifecycle == "/rig2/ccr_dynamixel_driver"


@pytest.mark.parametrize("graph", SHIPPED)
@pytest.mark.parametrize("given", ["", "/rig2", "rig2", "/lab/rig_2/"])
def test_a_namespace_moves_every_ros_node_and_its_clock(graph: str, given: str) -> None:
    """namespace:=NS: every ROS node gets -r __ns:=NS and its own clock NS/clock; none does
    without (the graph as before)."""
    desc = load_launch(resolve_launch_file(graph), {"record": "true", "namespace": given})
    want = {"": "/", "/rig2": "/rig2", "rig2": "/rig2", "/lab/rig_2/": "/lab/rig_2"}[given]
    assert desc.namespace == want
    for node in desc.nodes:
        argv = list(node.argv)
        remaps = [argv[i + 1] for i, a in enumerate(argv) if a == "-r"]
        assert node.namespace == want
        if want == "/":
            assert not any(r.startswith(("__ns:=", "/clock:=")) for r in remaps), remaps
        else:
            assert f"__ns:={want}" in remaps and f"/clock:={want}/clock" in remaps, remaps
            assert node.remaps == (("/clock", f"{want}/clock"),)


def test_bare_commands_keep_no_namespace_and_bad_namespaces_are_named(tmp_path: Path) -> None:
    path = write(tmp_path, {"nodes": [{"name": "tool", "command": ["true"]}]})
    (tool,) = load_launch(path, {"namespace": "/rig2"}).nodes
    assert tool.argv == ("true",)  # not assumed to be a ROS node
    for bad in ("/2rig", "/rig-2", "/a//b x"):
        with pytest.raises(LaunchFileError, match=r"arguments.namespace'.*expected /name"):
            load_launch(path, {"namespace": bad})
    declared = write(tmp_path, {"arguments": {"namespace": "/lab"},
                                "nodes": [{"name": "n", "command": ["echo", "$(namespace)"]}]},
                     "declared.yaml")
    assert load_launch(declared).nodes[0].argv == ("echo", "/lab")  # the file's default


def test_stop_waves_keep_their_order_and_only_the_started_nodes(tmp_path: Path) -> None:
    path = write(tmp_path, {"arguments": {"record": "false"},
                            "nodes": [{"name": "rec", "command": ["x"], "condition": "$(record)"},
                                      {"name": "a", "command": ["x"]},
                                      {"name": "b", "command": ["x"]}],
                            "stop": [["b", "a"], ["rec"]]})
    assert load_launch(path).stop == (("b", "a"),)
    assert load_launch(path, {"record": "true"}).stop == (("b", "a"), ("rec",))
    del_stop = write(tmp_path, {"nodes": [{"name": "a", "command": ["x"]}]}, "plain.yaml")
    assert load_launch(del_stop).stop == ()  # the supervisor's default order
    # the simulated graphs stop all their nodes at once, the recorder after them
    rig = load_launch(resolve_launch_file("sim_rig"), {"record": "true"})
    assert rig.stop == (("controller", "bridge", "sim"), ("recorder",))
    assert load_launch(resolve_launch_file("rehearsal")).stop == ()  # driver before emulator


def _composed_graph(tmp_path: Path, **changes) -> Path:
    sim = {"name": "sim", "package": "ccr_sim", "executable": "ccr_sim_node",
           "container": "loop", "parameters": {"timing_mode": "lockstep"},
           "env": {"CCR_EXECUTOR": "events"}}
    ctrl = {"name": "controller", "package": "ccr_controller",
            "executable": "ccr_controller_node", "container": "loop", "required": True,
            "parameters": {"mode": "nominal"}, "env": {"CCR_EXECUTOR": "events"}}
    tool = {"name": "tool", "command": ["true"]}
    data = {"nodes": [tool, sim, ctrl], "stop": [["controller", "sim"], ["tool"]]}
    for key, value in changes.items():
        node, _, field = key.partition("__")
        target = {"sim": sim, "controller": ctrl, "tool": tool}.get(node)
        if target is None:
            data[key] = value
        elif value is None:
            target.pop(field)
        else:
            target[field] = value
    return write(tmp_path, data)


def test_a_container_runs_its_nodes_in_one_process(tmp_path: Path) -> None:
    desc = load_launch(_composed_graph(tmp_path), {"namespace": "/rig2"})
    assert [n.name for n in desc.nodes] == ["tool", "loop"]
    loop = desc.nodes[1]
    assert [m.name for m in loop.members] == ["sim", "controller"]
    assert loop.required and loop.env == {"CCR_EXECUTOR": "events"}  # one member required
    sim, ctrl = loop.members
    assert loop.argv == (loop.argv[0], "--node", "ccr_sim_node", *sim.argv[1:],
                         "--node", "ccr_controller_node", *ctrl.argv[1:])
    assert Path(loop.argv[0]).name == "ccr_container" and Path(loop.argv[0]).is_file()
    assert "__ns:=/rig2" in sim.argv and "mode:=nominal" in ctrl.argv
    assert "mode:=nominal" not in sim.argv  # each member keeps its own arguments
    assert desc.stop == (("loop",), ("tool",))
    assert desc.spec("controller") is ctrl and desc.spec("loop") is loop
    with pytest.raises(KeyError, match="no node 'nope'"):
        desc.spec("nope")
    # a condition leaves the container with the members that remain
    one = load_launch(_composed_graph(tmp_path, controller__condition="false"))
    assert [m.name for m in one.nodes[1].members] == ["sim"] and not one.nodes[1].required
    # lifecycle written out as false is a plain node, which a container takes
    for value in (False, "no"):
        plain = load_launch(_composed_graph(tmp_path, sim__lifecycle=value))
        assert [m.name for m in plain.nodes[1].members] == ["sim", "controller"]
        assert plain.nodes[1].members[0].lifecycle is None


@pytest.mark.parametrize(("changes", "message"), [
    ({"tool__container": "loop"}, r"nodes.tool.container'.*a ROS node"),
    ({"sim__lifecycle": True, "sim__ros_name": "ccr_sim"}, r"nodes.sim.container'.*lifecycle"),
    ({"sim__wait_for": "/tmp/x"}, r"nodes.sim.container'.*wait_for"),
    ({"sim__container": "two words"}, r"nodes.sim.container'.*an identifier"),
    ({"sim__container": "tool", "controller__container": "tool"}, r"a name no node has"),
    ({"controller__env": {"CCR_EXECUTOR": "single"}},
     r"nodes.controller.env'.*the same CCR_EXECUTOR for every node of container 'loop'"),
    ({"stop": [["controller"], ["sim"], ["tool"]]}, r"the nodes of container 'loop' in one wave"),
])
def test_a_malformed_container_is_named(tmp_path: Path, changes: dict, message: str) -> None:
    with pytest.raises(LaunchFileError, match=message):
        load_launch(_composed_graph(tmp_path, **changes))
