"""Two rigs in one DDS domain: the rig's graph (sim_rig) twice, in /rig_a and /rig_b, each
run by its own ccr-experiment. Neither hears the other (topic names, the nodes behind each
topic, the controller mode in each bag, each graph on its own clock) and both converge."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ccr_bringup.bag_reader import BagReader
from ccr_bringup.launch_cli import main as launch_main
from ccr_common.stamps import to_seconds
from ros_helpers import RosPeer, node_command

RIGS = {"/rig_a": "adaptive", "/rig_b": "nominal"}


def experiment(out: Path, namespace: str, mode: str) -> list[str]:
    cmd = node_command("ccr-experiment", "ccr_bringup.experiment_cli")
    return [*cmd, "--namespace", namespace, "--controller", mode, "--duration", "4",
            "--out", str(out), "--quiet", "--timeout", "300"]


def graph_of(peer: RosPeer) -> dict[str, list[tuple[str, str]]]:
    """topic -> the (namespace, node) of each publisher and subscriber of it."""
    node = peer.node
    out = {}
    for topic, _types in node.get_topic_names_and_types():
        infos = [*node.get_publishers_info_by_topic(topic),
                 *node.get_subscriptions_info_by_topic(topic)]
        out[topic] = [(i.node_namespace, i.node_name) for i in infos]
    return out


def test_two_namespaced_rigs_share_a_domain_without_hearing_each_other(
        spawn, ros_domain_id, tmp_path: Path) -> None:
    peer = RosPeer("ccr_namespace_test_peer")
    try:
        procs = {ns: spawn(experiment(tmp_path / ns.strip("/"), ns, mode),
                           name=f"ccr-experiment{ns.replace('/', '-')}")
                 for ns, mode in RIGS.items()}
        # while both run: every graph topic is under its rig, and only that rig's nodes are on it
        want = [f"{ns}/ccr/controller_state" for ns in RIGS]
        deadline = time.monotonic() + 240
        seen: dict[str, list[tuple[str, str]]] = {}
        while time.monotonic() < deadline and not all(
                sum(n == "ccr_controller" for _, n in seen.get(t, [])) for t in want):
            assert all(p.returncode is None for p in procs.values()), [
                p.output()[-2000:] for p in procs.values()]
            time.sleep(0.5)
            seen = graph_of(peer)
        assert all(t in seen for t in want), sorted(seen)
        time.sleep(2.0)  # every node of both graphs discovered
        seen = graph_of(peer)
        for topic, ends in seen.items():
            if topic in ("/diagnostics", "/rosout", "/parameter_events"):
                continue  # global by ROS convention
            assert not topic.startswith(("/ccr/", "/clock")), (topic, ends)
            rig = "/" + topic.split("/")[1]
            if rig in RIGS:
                assert all(ns == rig for ns, _ in ends), (topic, ends)
        for rig in RIGS:
            assert {n for ns, n in seen[f"{rig}/clock"] if ns == rig} >= {
                "ccr_sim", "ccr_controller", "ccr_vicon_bridge", "ccr_recorder"}
        results = {}
        for ns, proc in procs.items():
            rc = proc.wait(timeout=600)
            assert rc == 0, proc.output()[-3000:]
            results[ns] = proc.output()
    finally:
        peer.close()

    for ns, mode in RIGS.items():
        out = tmp_path / ns.strip("/")
        summary = json.loads((out / "regulation.json").read_text())
        assert list(summary) == [mode, "_study"]
        assert summary[mode]["final_error_mm"] < 10.0, (ns, summary[mode])  # from ~18 mm
        path = out / f"regulation_{mode}.mcap"
        bag = BagReader(path)
        topics = bag.summary().topics
        # the recorder took its own rig's topics, its clock among them, and the global
        # /diagnostics, where the status names tell the rigs apart
        assert {t for t in topics if t != "/diagnostics"} >= {
            f"{ns}/clock", f"{ns}/ccr/controller_state", f"{ns}/ccr/tendon_command",
            f"{ns}/ccr/vicon/markers", f"{ns}/ccr/midpoint", f"{ns}/ccr/plant_state"}
        assert all(t.startswith(ns + "/") or t == "/diagnostics" for t in topics), topics
        modes = {m.message.mode for m in bag.messages([f"{ns}/ccr/controller_state"])}
        assert modes == {mode}, (ns, modes)  # no state of the other rig's controller
        clock = [to_seconds(m.message.clock)
                 for m in bag.messages([f"{ns}/clock"], file_order=True)]
        assert clock == sorted(clock) and clock[-1] - clock[0] > 4.0  # one sim's time
        names = {st.name for m in bag.messages(["/diagnostics"]) for st in m.message.status}
        assert f"{ns}/ccr_sim: simulation" in names and f"{ns}/ccr_controller: control" in names
    assert "/rig_a/ccr_recorder: recording" in names  # rig_b's bag heard rig_a's statuses


def test_ccr_launch_puts_every_node_of_a_graph_in_the_namespace(capsys) -> None:
    assert launch_main(["sim_rig", "namespace:=/rig2", "record:=true", "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4
    for line in lines:
        assert "-r __ns:=/rig2" in line and "-r /clock:=/rig2/clock" in line, line
    assert launch_main(["sim_rig", "namespace:=/2rig", "--dry-run"]) == 2
    assert "arguments.namespace" in capsys.readouterr().err


@pytest.mark.parametrize("remapped", [False, True])
def test_rclpy_time_source_follows_a_clock_remap(ros_domain_id, remapped: bool) -> None:
    """The ground for the per-namespace clock: a use_sim_time node remapped to /rig2/clock
    takes its time from there and ignores /clock."""
    code = (
        "import rclpy, time\n"
        "from rclpy.parameter import Parameter\n"
        "rclpy.init(args=['--ros-args'" + (", '-r', '/clock:=/rig2/clock'" if remapped else "")
        + "])\n"
        "n = rclpy.create_node('listener', parameter_overrides=["
        "Parameter('use_sim_time', value=True)])\n"
        "end = time.monotonic() + 20\n"
        "while time.monotonic() < end and n.get_clock().now().nanoseconds == 0:\n"
        "    rclpy.spin_once(n, timeout_sec=0.05)\n"
        "print(n.get_clock().now().nanoseconds)\n")
    peer = RosPeer("ccr_clock_publisher")
    try:
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        pubs = {"/clock": peer.publisher(Clock, "/clock"),
                "/rig2/clock": peer.publisher(Clock, "/rig2/clock")}
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                                text=True, start_new_session=True)
        try:
            while proc.poll() is None:
                pubs["/clock"].publish(Clock(clock=Time(sec=100)))
                pubs["/rig2/clock"].publish(Clock(clock=Time(sec=200)))
                time.sleep(0.05)
            out = proc.stdout.read() if proc.stdout else ""
        finally:
            if proc.poll() is None:
                proc.kill()
    finally:
        peer.close()
    assert int(out.split()[-1]) == (200 if remapped else 100) * 10**9, out
