"""Every node of the stack: executable, node name, schema and shipped parameter file."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from ccr_common.params import Schema

SRC = Path(__file__).resolve().parents[1] / "src"


@dataclass(frozen=True)
class NodeEntry:
    executable: str
    schema_module: str
    config: Path

    @property
    def schema(self) -> Schema:
        return importlib.import_module(self.schema_module).SCHEMA


NODES: tuple[NodeEntry, ...] = (
    NodeEntry("ccr_sim_node", "ccr_sim.simulation", SRC / "ccr_sim/config/sim.yaml"),
    NodeEntry("ccr_controller_node", "ccr_controller.params",
              SRC / "ccr_controller/config/controller.yaml"),
    NodeEntry("ccr_vicon_bridge_node", "ccr_vicon_bridge.params",
              SRC / "ccr_vicon_bridge/config/bridge.yaml"),
    NodeEntry("ccr_vicon_source_node", "ccr_vicon_bridge.source_params",
              SRC / "ccr_vicon_bridge/config/source.yaml"),
    NodeEntry("ccr_dynamixel_driver_node", "ccr_dynamixel_driver.config",
              SRC / "ccr_dynamixel_driver/config/driver.yaml"),
    NodeEntry("ccr_recorder", "ccr_bringup.recording", SRC / "ccr_bringup/config/recorder.yaml"),
    NodeEntry("ccr_player", "ccr_bringup.replay", SRC / "ccr_bringup/config/player.yaml"),
)


def entry(executable: str) -> NodeEntry:
    return next(e for e in NODES if e.executable == executable)
