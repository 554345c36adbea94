"""ros2 launch entry for a full ROS 2 install: the graphs of `ccr-launch` as launch_ros nodes.

    ros2 launch ccr_bringup ccr.launch.py graph:=sim mode:=nominal record:=true
    ros2 launch ccr_bringup ccr.launch.py graph:=sim_rig namespace:=/rig2
    ros2 launch ccr_bringup ccr.launch.py graph:=hardware host:=control,bus
    ros2 launch ccr_bringup ccr.launch.py --show-args

`graph` names a graph shipped in ccr_bringup's graphs/ (sim, sim_rig, hardware) or a graph
file's path. The graph file is the one description of the nodes, their packages,
executables, params files, parameters and conditions; launch_file.ros_launch_entities turns
it into the actions below. The declared arguments are handed to the graph's `arguments:`
where it declares them; one left empty keeps the graph's default. launch and launch_ros are
imported only inside the functions, so the file also loads (and is tested) where they are
not installed.

`host` starts one computer's part of a graph split across hosts, as `ccr-launch --host` does
(default: the CCR_HOST environment variable; neither: the whole graph), with the same
discovery range (launch_file.discovery_environment: LOCALHOST for the whole graph, SUBNET or
the static peers for a part). Waiting for the peers on the other hosts before the driver is
activated is ccr-launch's; here the driver is activated once it is configured.
"""

from __future__ import annotations

from typing import Any

#: name -> description; "" (the default) = the graph file's own default
ARGUMENTS: dict[str, str] = {
    "mode": "controller: adaptive | nominal | baseline | oracle",
    "scenario": "regulation | tracking",
    "record": "true: record the graph's topics to MCAP (ccr_recorder)",
    "namespace": "ROS namespace of every node, e.g. /rig2 (topics and the sim's clock move)",
    "port": "hardware graph: the servos' serial adapter, e.g. /dev/ttyUSB0",
    "vicon_host": "hardware graph: the motion-capture server's host",
    "mocap_type": "hardware graph: vicon | optitrack | qualisys | vrpn | nokov (motioncapture)",
    "subjects": "hardware graph: the capture subjects, base plate then each tip",
}
GRAPH_DEFAULT = "sim"
HOST_HELP = ("the hosts of a graph split across hosts to start here, e.g. control,bus "
             "(default: $CCR_HOST; neither: the whole graph)")


def launch_plan(configurations: dict[str, str]) -> tuple[Any, dict[str, str]]:
    """The graph's description for these launch configurations, and the discovery variables
    of its processes."""
    import os

    import yaml

    from ccr_bringup.launch_cli import chosen_hosts, resolve_launch_file
    from ccr_bringup.launch_file import discovery_environment, load_launch

    path = resolve_launch_file(configurations.get("graph", GRAPH_DEFAULT))
    declared = (yaml.safe_load(path.read_text()) or {}).get("arguments") or {}
    overrides = graph_overrides(declared, configurations)
    host = configurations.get("host", "")
    desc = load_launch(path, overrides, hosts=chosen_hosts([host] if host else None))
    return desc, discovery_environment(desc, os.environ)


def graph_overrides(declared: dict[str, Any], given: dict[str, str]) -> dict[str, str]:
    """What the graph gets of the launch configurations: each of ARGUMENTS given a value (one
    the graph does not declare is then refused by name, e.g. port:= for the sim), and any
    other configuration the graph declares (output:=..., seed:=...)."""
    out = {}
    for name, value in given.items():
        if name in ARGUMENTS:
            if value != "":
                out[name] = value
        elif name in declared:
            out[name] = value
    return out


def _actions(context: Any, *_args: Any, **_kwargs: Any) -> list[Any]:
    from launch.actions import ExecuteProcess, SetEnvironmentVariable, Shutdown
    from launch_ros.actions import Node

    from ccr_bringup.launch_file import ros_launch_entities

    desc, discovery = launch_plan(dict(context.launch_configurations))
    actions: list[Any] = [SetEnvironmentVariable(k, v) for k, v in discovery.items()]
    for entity in ros_launch_entities(desc):
        kind = entity.pop("kind")
        if entity.pop("required"):
            entity["on_exit"] = Shutdown()
        if kind == "node":
            actions.append(Node(**entity))
        elif kind == "lifecycle_node":
            actions += _lifecycle_actions(entity)
        else:
            actions.append(ExecuteProcess(**entity))
    return actions


def _lifecycle_actions(entity: dict[str, Any]) -> list[Any]:
    """A lifecycle node (the driver) brought up as ccr-launch does it: configure at start, then
    activate once it is inactive (torque on only after the servos were checked)."""
    from launch.actions import EmitEvent, RegisterEventHandler
    from launch.events import matches_action
    from launch_ros.actions import LifecycleNode
    from launch_ros.event_handlers import OnStateTransition
    from launch_ros.events.lifecycle import ChangeState
    from lifecycle_msgs.msg import Transition

    if entity.get("namespace") is None:
        entity["namespace"] = ""  # LifecycleNode needs one; "" = the enclosing namespace
    node = LifecycleNode(**entity)

    def change(transition: int) -> Any:
        return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                           transition_id=transition))
    activate = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=node, goal_state="inactive",
        entities=[change(Transition.TRANSITION_ACTIVATE)]))
    return [activate, node, change(Transition.TRANSITION_CONFIGURE)]


def generate_launch_description() -> Any:
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    return LaunchDescription([
        DeclareLaunchArgument("graph", default_value=GRAPH_DEFAULT,
                              description="graph of ccr_bringup (sim, sim_rig, hardware) or a "
                                          "graph file's path"),
        DeclareLaunchArgument("host", default_value="", description=HOST_HELP),
        *(DeclareLaunchArgument(name, default_value="", description=text)
          for name, text in ARGUMENTS.items()),
        OpaqueFunction(function=_actions),
    ])
