"""Graph files: real-time scheduling keys (rt_priority, cpu_affinity, lock_memory) and hosts
(a node's `host:`, `--host`, the peers on the other hosts, the discovery range)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ccr_bringup.launch_cli import chosen_hosts, resolve_launch_file
from ccr_bringup.launch_cli import main as launch_main
from ccr_bringup.launch_file import (
    LaunchFileError,
    discovery_environment,
    load_launch,
    ros_launch_entities,
)
from ccr_common.scheduling import CPU_AFFINITY_ENV, LOCK_MEMORY_ENV, RT_PRIORITY_ENV

NODE = {"name": "n", "package": "ccr_sim", "executable": "ccr_sim_node"}


def write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "graph.graph.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# ---------------------------------------------------------------------------- scheduling
def test_scheduling_keys_reach_the_process_environment(tmp_path: Path) -> None:
    path = write(tmp_path, {
        "arguments": {"prio": "50", "cpus": "[1]"},
        "nodes": [{**NODE, "rt_priority": "$(prio)", "cpu_affinity": "$(cpus)",
                   "lock_memory": True},
                  {**NODE, "name": "m", "rt_priority": 20, "cpu_affinity": [3, 2]},
                  {**NODE, "name": "plain"}]})
    n, m, plain = load_launch(path).nodes
    assert n.env == {RT_PRIORITY_ENV: "50", CPU_AFFINITY_ENV: "1", LOCK_MEMORY_ENV: "1"}
    assert m.env == {RT_PRIORITY_ENV: "20", CPU_AFFINITY_ENV: "2,3"}
    assert plain.env == {} and not plain.scheduling
    # the argument switches it off: 0 and "" ask for nothing
    n, _, _ = load_launch(path, {"prio": "0", "cpus": ""}).nodes
    assert n.env == {LOCK_MEMORY_ENV: "1"}
    # launch_ros gets the same variables (additional_env), so a full install applies them too
    entity = ros_launch_entities(load_launch(path))[0]
    assert entity["additional_env"][RT_PRIORITY_ENV] == "50"


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("rt_priority", 150, "an integer priority 1..99"),
    ("rt_priority", "high", "an integer priority 1..99"),
    ("rt_priority", True, "an integer priority 1..99"),
    ("rt_priority", -5, "an integer priority 1..99"),
    ("cpu_affinity", [-1], "a list of CPU numbers"),
    ("cpu_affinity", "one", "a list of CPU numbers"),
    ("cpu_affinity", [1, 1], "distinct CPU numbers"),
    ("cpu_affinity", {"cpu": 1}, "a list of CPU numbers"),
    ("lock_memory", "maybe", "true or false"),
])
def test_bad_scheduling_values_are_named_by_key_and_file(tmp_path: Path, key: str,
                                                          value: object, expected: str) -> None:
    path = write(tmp_path, {"nodes": [{**NODE, key: value}]})
    with pytest.raises(LaunchFileError) as err:
        load_launch(path)
    text = str(err.value)
    assert str(path) in text and f"key 'nodes.n.{key}'" in text and expected in text, text


def test_scheduling_variables_are_not_set_through_env(tmp_path: Path) -> None:
    path = write(tmp_path, {"nodes": [{**NODE, "env": {RT_PRIORITY_ENV: "50"}}]})
    with pytest.raises(LaunchFileError, match=f"nodes.n.env.{RT_PRIORITY_ENV}.*rt_priority"):
        load_launch(path)


def test_a_containers_nodes_ask_for_the_same_scheduling(tmp_path: Path) -> None:
    nodes = [{**NODE, "container": "loop", "rt_priority": 50},
             {"name": "c", "package": "ccr_controller", "executable": "ccr_controller_node",
              "container": "loop", "rt_priority": 40}]
    with pytest.raises(LaunchFileError, match=r"nodes.c.rt_priority.*the same rt_priority as n"):
        load_launch(write(tmp_path, {"nodes": nodes}))
    nodes[1]["rt_priority"] = 50
    (loop,) = load_launch(write(tmp_path, {"nodes": nodes})).nodes
    assert loop.env[RT_PRIORITY_ENV] == "50" and loop.scheduling.priority == 50


@pytest.mark.parametrize("graph", ["hardware", "rehearsal"])
def test_the_rig_graphs_run_the_bridge_controller_and_driver_at_fifo_50(graph: str) -> None:
    desc = load_launch(resolve_launch_file(graph))
    prio = {n.name: n.scheduling.priority for n in desc.nodes}
    assert prio["bridge"] == 50 and prio["controller"] == 50
    # the driver's is an argument of its own (its port handler sleeps on the port)
    assert prio["driver"] == 50
    assert load_launch(resolve_launch_file(graph), {"driver_rt_priority": "0"}).spec(
        "driver").scheduling.priority == 0
    assert all(p == 0 for n, p in prio.items() if n not in ("bridge", "controller", "driver"))


# ---------------------------------------------------------------------------- hosts
def split_graph(tmp_path: Path) -> Path:
    return write(tmp_path, {
        "ready": [{"topic": "ccr/midpoint", "node": "ctl"},
                  {"topic": "ccr/tendon_command", "node": "drv"},
                  {"topic": "ccr/vicon/markers", "node": "cap"}],
        "nodes": [{"name": "capture_node", "command": ["true"], "host": "capture"},
                  {**NODE, "name": "sim", "ros_name": "cap", "host": "capture"},
                  {**NODE, "name": "controller", "ros_name": "ctl", "host": "control"},
                  {**NODE, "name": "driver", "ros_name": "drv", "host": "bus",
                   "lifecycle": True}],
        "stop": [["controller"], ["driver", "sim"], ["capture_node"]]})


def test_host_selects_its_nodes_and_knows_its_peers(tmp_path: Path) -> None:
    path = split_graph(tmp_path)
    whole = load_launch(path)
    assert whole.hosts == ("capture", "control", "bus") and not whole.split
    assert [n.name for n in whole.nodes] == ["capture_node", "sim", "controller", "driver"]
    assert whole.peer_subscriptions == () and whole.peer_lifecycle == ()
    control = load_launch(path, hosts=["control"])
    assert control.split and control.selected == ("control",)
    assert [n.name for n in control.nodes] == ["controller"]
    assert control.stop == (("controller",),)
    assert control.peer_subscriptions == (("ccr/tendon_command", "drv", "bus"),
                                          ("ccr/vicon/markers", "cap", "capture"))
    assert control.peer_lifecycle == (("/drv", "bus"),)
    two = load_launch(path, hosts=["control", "bus"])
    assert [n.name for n in two.nodes] == ["controller", "driver"]
    assert two.peer_lifecycle == () and two.stop == (("controller",), ("driver",))
    # every host named: the whole graph, as without --host
    assert not load_launch(path, hosts=["bus", "capture", "control"]).split


def test_bad_hosts_are_named(tmp_path: Path) -> None:
    path = split_graph(tmp_path)
    with pytest.raises(LaunchFileError, match=r"host 'laptop': not a host of this graph "
                                              r"\(its hosts: capture, control, bus\)"):
        load_launch(path, hosts=["laptop"])
    data = yaml.safe_load(path.read_text())
    del data["nodes"][0]["host"]
    with pytest.raises(LaunchFileError, match=r"key 'nodes.capture_node.host': expected the "
                                              r"host it runs on"):
        load_launch(write(tmp_path, data))
    data = yaml.safe_load(split_graph(tmp_path).read_text())
    data["ready"].append({"topic": "ccr/x", "node": "nobody"})
    with pytest.raises(LaunchFileError, match=r"key 'ready\[3\].node': expected the ros_name"):
        load_launch(write(tmp_path, data))
    data = yaml.safe_load(split_graph(tmp_path).read_text())
    data["nodes"][0]["host"] = "two words"
    with pytest.raises(LaunchFileError, match=r"nodes.capture_node.host': expected a host"):
        load_launch(write(tmp_path, data))
    one_host = write(tmp_path, {"nodes": [NODE]})
    with pytest.raises(LaunchFileError, match="this graph names no hosts"):
        load_launch(one_host, hosts=["control"])


def test_discovery_follows_the_host_choice(tmp_path: Path) -> None:
    path = split_graph(tmp_path)
    whole, part = load_launch(path), load_launch(path, hosts=["control"])
    peers = {"ROS_STATIC_PEERS": "10.0.0.2;10.0.0.3"}
    # UDP sends that never wait for a link that is down, in every case
    sends = {"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT?non_blocking=true"}
    # the whole graph: this host only, whatever static peers the shell has
    assert discovery_environment(whole, peers) == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                                                   "ROS_STATIC_PEERS": "", **sends}
    assert discovery_environment(part, {}) == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                                               "ROS_STATIC_PEERS": "", **sends}
    # static peers: only those hosts (LOCALHOST drops multicast, the peers are unicast)
    assert discovery_environment(part, peers) == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                                                  **peers, **sends}
    # a lab's own choice of transports is kept
    own = {"FASTDDS_BUILTIN_TRANSPORTS": "LARGE_DATA"}
    assert discovery_environment(part, own)["FASTDDS_BUILTIN_TRANSPORTS"] == "LARGE_DATA"
    assert discovery_environment(whole, {}, "SUBNET")["ROS_AUTOMATIC_DISCOVERY_RANGE"] == \
        "SUBNET"
    with pytest.raises(LaunchFileError, match="discovery range 'WIDE'"):
        discovery_environment(whole, {}, "WIDE")


def test_chosen_hosts_come_from_the_option_or_ccr_host() -> None:
    assert chosen_hosts(["control,bus"], {}) == ["control", "bus"]
    assert chosen_hosts(["control", "bus"], {"CCR_HOST": "capture"}) == ["control", "bus"]
    assert chosen_hosts(None, {"CCR_HOST": " capture "}) == ["capture"]
    assert chosen_hosts(None, {}) == []


@pytest.mark.parametrize("graph", ["hardware", "rehearsal"])
def test_the_rig_graphs_split_as_a_lab_does(graph: str, capsys) -> None:
    path = resolve_launch_file(graph)
    hosts = {n.name: n.host for n in load_launch(path).nodes}
    source = "vicon_source" if graph == "hardware" else "sim"
    assert hosts[source] == "capture"
    assert hosts["bridge"] == hosts["controller"] == hosts["recorder"] == "control"
    assert hosts["driver"] == "bus" and hosts.get("emulator", "bus") == "bus"
    # each host's launcher waits for the other hosts' ready subscriptions
    bus = load_launch(path, hosts=["bus"])
    assert {(n, h) for _, n, h in bus.peer_subscriptions} >= {("ccr_controller", "control")}
    assert load_launch(path, hosts=["control"]).peer_lifecycle == (("/ccr_dynamixel_driver",
                                                                    "bus"),)
    assert launch_main([graph, "--host", "control", "--dry-run"]) == 0
    out = capsys.readouterr()
    assert "hosts control of" in out.err and "discovery SUBNET" in out.err
    assert "peer on host bus: lifecycle node /ccr_dynamixel_driver active" in out.err
    assert launch_main([graph, "--dry-run"]) == 0
    assert "the whole graph on this host; discovery LOCALHOST" in capsys.readouterr().err
    assert launch_main([graph, "--host", "laptop", "--dry-run"]) == 2
    assert "not a host of this graph" in capsys.readouterr().err
