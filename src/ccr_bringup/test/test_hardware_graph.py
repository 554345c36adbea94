"""The hardware graph takes the capture through the motioncapture source (rigid-body subjects)
into the bridge's subject-pose input."""

from __future__ import annotations

import yaml

from ccr_bringup.launch_cli import resolve_launch_file
from ccr_bringup.launch_file import load_launch
from ccr_vicon_bridge.params import BridgeParams
from ccr_vicon_bridge.source_params import validate


def _overrides(argv) -> dict:
    """The -p NAME:=VALUE overrides of a command line, read as ROS reads them (YAML)."""
    out = {}
    for a in argv:
        key, sep, value = a.partition(":=")
        if sep and not key.startswith("-"):
            out[key] = yaml.safe_load(value)
    return out


def test_the_hardware_graph_runs_the_motioncapture_source_into_the_bridge() -> None:
    desc = load_launch(resolve_launch_file("hardware"), {"vicon_host": "192.168.10.1"})
    nodes = {n.name: n.argv for n in desc.nodes}
    src = _overrides(nodes["vicon_source"])
    p = validate({k: v for k, v in src.items() if k != "__node"})
    assert (p["backend"], p["mocap_type"], p["host"]) == ("motioncapture", "vicon",
                                                          "192.168.10.1")
    assert p["subjects"] == ["base_plate", "arm1_tip", "arm2_tip"]
    bridge = _overrides(nodes["bridge"])
    assert BridgeParams.from_mapping({k: v for k, v in bridge.items()
                                      if k != "__node"}).input == "subject_poses"
    optitrack = load_launch(resolve_launch_file("hardware"), {"mocap_type": "optitrack"})
    src = _overrides(next(n.argv for n in optitrack.nodes if n.name == "vicon_source"))
    assert src["mocap_type"] == "optitrack"
