"""ros2 launch entry for a full ROS 2 install: the same graphs as `ccr-launch`.

    ros2 launch ccr_bringup ccr.launch.py graph:=sim mode:=nominal record:=true

`graph` names a launch YAML shipped in this folder (sim, sim_rig, hardware) or a path; every
other argument is passed to that file's `arguments:`. The YAML is the one description of the
graph; this file only hands its resolved processes to ros2 launch.
"""

from __future__ import annotations

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration

from ccr_bringup.launch_cli import resolve_launch_file
from ccr_bringup.launch_file import load_launch


def _processes(context, *_args, **_kwargs):
    path = resolve_launch_file(LaunchConfiguration("graph").perform(context))
    declared = (yaml.safe_load(path.read_text()) or {}).get("arguments") or {}
    overrides = {k: v for k, v in context.launch_configurations.items() if k in declared}
    actions = []
    for node in load_launch(path, overrides).nodes:
        actions.append(ExecuteProcess(cmd=list(node.argv), name=node.name, output="screen",
                                      additional_env=dict(node.env),
                                      sigterm_timeout="5", sigkill_timeout="5",
                                      on_exit=Shutdown() if node.required else None))
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("graph", default_value="sim",
                              description="launch YAML of ccr_bringup (sim, sim_rig, hardware)"),
        OpaqueFunction(function=_processes),
    ])
