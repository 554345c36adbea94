"""The shipped viewer layouts (Foxglove .json, RViz .rviz) name topics the graph publishes and
message fields that exist, and show the shapes, midpoint against reference, ||e|| and tensions."""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from ccr_common import topics
from ccr_msgs.msg import ControllerState, TendonCommand

CONFIG = Path(__file__).resolve().parents[1] / "config"


def _absolute(name: str) -> str:
    return "/" + name.lstrip("/")


TYPES = {_absolute(topics.CONTROLLER_STATE): ControllerState,
         _absolute(topics.TENDON_COMMAND): TendonCommand}


KNOWN = {_absolute(v) for k, v in vars(topics).items() if k.isupper() and isinstance(v, str)}


def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def _resolve(msg, path: str) -> None:
    """Follow a Foxglove message path (a.b[0].c) on a message instance; AttributeError if not."""
    for part in path.split("."):
        m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
        assert m, path
        value = getattr(msg, m.group(1))
        if m.group(2) is not None:
            assert isinstance(value, (list, tuple)) or hasattr(value, "__len__"), path
            value = 0.0  # an array element: a number
        msg = value


def test_the_foxglove_layout_plots_existing_fields_of_graph_topics() -> None:
    layout = json.loads((CONFIG / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    assert sorted(_panels(layout["layout"])) == sorted(panels)
    plotted: list[str] = []
    shown: list[str] = []
    for pid, cfg in panels.items():
        if pid.startswith("Plot!"):
            for p in cfg["paths"]:
                topic, _, field = p["value"].partition(".")
                assert topic in KNOWN and topic in TYPES, p["value"]
                _resolve(TYPES[topic](), field)
                plotted.append(p["value"])
        elif pid.startswith("3D!"):
            assert cfg["followTf"] == "world"
            shown += list(cfg["topics"])
    assert set(shown) <= KNOWN, set(shown) - KNOWN
    assert {_absolute(topics.SHAPE), _absolute(topics.SHAPE_ESTIMATE)} <= set(shown)
    cs, tc = _absolute(topics.CONTROLLER_STATE), _absolute(topics.TENDON_COMMAND)
    for want in (f"{cs}.x.y", f"{cs}.x_desired.y", f"{cs}.error_norm", f"{tc}.tension[0]",
                 f"{tc}.tension[2]"):
        assert want in plotted, want


def test_the_rviz_config_shows_the_shapes_midpoint_and_reference_in_the_world_frame() -> None:
    cfg = yaml.safe_load((CONFIG / "ccr.rviz").read_text())
    manager = cfg["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "world"
    by_topic = {d["Topic"]["Value"]: d["Class"] for d in manager["Displays"] if "Topic" in d}
    assert set(by_topic) <= KNOWN, set(by_topic) - KNOWN
    assert by_topic[_absolute(topics.SHAPE)] == "rviz_default_plugins/MarkerArray"
    assert by_topic[_absolute(topics.SHAPE_ESTIMATE)] == "rviz_default_plugins/MarkerArray"
    assert by_topic[_absolute(topics.MIDPOINT)] == "rviz_default_plugins/PointStamped"
    assert by_topic[_absolute(topics.REFERENCE)] == "rviz_default_plugins/PointStamped"
    # the midpoint's subscribers are best effort (qos.sensor_subscriber): they hear the sim's
    # and the bridge's publishers alike
    reliability = {d["Topic"]["Value"]: d["Topic"]["Reliability Policy"]
                   for d in manager["Displays"] if "Topic" in d}
    assert reliability[_absolute(topics.MIDPOINT)] == "Best Effort"
