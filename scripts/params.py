"""Writes every shipped node parameter file and docs/parameters.md from the nodes' schemas.

A parameter's default and description live in its ``Param`` (``ccr_common.params``); the files
under ``src/<pkg>/config/`` and the tables of docs/parameters.md are written from them here
(``ccr_common.param_files`` renders them). After adding or changing a parameter:

    make params                          # rewrites the files (.venv/bin/python scripts/params.py)
    .venv/bin/python scripts/params.py --check   # lists the files that differ; exit 1 if any

``tests/test_param_files.py`` fails while a shipped file or the page differs from what this
writes. FILES says which schema goes to which file, with each file's header and each node's
notes in the page: a new node (or a schema that moves to another module) is one entry there.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass
from pathlib import Path

from ccr_common.param_files import LINE_LENGTH, Extra, markdown_table, params_file, wrap
from ccr_common.params import Schema

ROOT = Path(__file__).resolve().parent.parent
DOC = Path("docs/parameters.md")


@dataclass(frozen=True)
class ParamFile:
    """One node's shipped params file: the schema it is written from and the prose around it."""

    executable: str
    schema_module: str  # the module whose SCHEMA it is
    path: Path  # relative to the repository root
    header: str  # the file's leading comment (without "# ")
    notes: str = ""  # markdown under the node's heading in docs/parameters.md
    extras: tuple[Extra, ...] = ()

    @property
    def schema(self) -> Schema:
        return importlib.import_module(self.schema_module).SCHEMA

    def generated(self) -> str:
        source = f"{self.schema_module.replace('.', '/')}.py"
        header = (f"{self.executable} parameters (--ros-args --params-file {self.path.name}), "
                  f"written by `make params` from SCHEMA in {source}: change the schema, not "
                  f"this file. {self.header}")
        return params_file(self.schema, header, self.extras)


FILES: tuple[ParamFile, ...] = (
    ParamFile(
        "ccr_controller_node", "ccr_controller.params",
        Path("src/ccr_controller/config/controller.yaml"),
        "SI units. A gain left unset takes the default of the scenario and state source "
        "(ccr_controller/gains.py, docs/gains.md; the same for every mode).",
        "A gain left unset takes the default of the scenario and state source "
        "([gains.md](gains.md)); `gains.lambda`, `gains.ks` and `gains.gamma` set them for every "
        "run (1, diagonal or full-matrix entries). The adaptation law's parameters are explained "
        "in [adaptive_control.md](adaptive_control.md)."),
    ParamFile(
        "ccr_sim_node", "ccr_sim.params", Path("src/ccr_sim/config/sim.yaml"),
        "SI units unless a name says otherwise; ccr_sim/actuation.py documents the tendon model, "
        "ccr_sim/markers.py the simulated Vicon."),
    ParamFile(
        "ccr_vicon_bridge_node", "ccr_vicon_bridge.params",
        Path("src/ccr_vicon_bridge/config/bridge.yaml"), "SI units.",
        "The estimators: [the midpoint estimator](../src/ccr_vicon_bridge/README.md"
        "#the-midpoint-estimator)."),
    ParamFile(
        "ccr_vicon_source_node", "ccr_vicon_bridge.source_params",
        Path("src/ccr_vicon_bridge/config/source.yaml"),
        "The capture-system source of the hardware graph (markers or rigid-body poses)."),
    ParamFile(
        "ccr_dynamixel_driver_node", "ccr_dynamixel_driver.config",
        Path("src/ccr_dynamixel_driver/config/driver.yaml"),
        "One AX-12A per actuated tendon pair; every list is parallel to `ids`.",
        "Every list is parallel to `ids`; `shaft_diameter` and the tick limits are placeholders "
        "until measured on the rig."),
    ParamFile(
        "ccr_dynamixel_emulator_node", "ccr_dynamixel_driver.emulator_node",
        Path("src/ccr_dynamixel_driver/config/emulator.yaml"),
        "The emulated AX-12A bus of the rehearsal graph.",
        "The emulated AX-12A bus of the rehearsal graph."),
    ParamFile(
        "ccr_recorder", "ccr_bringup.recording", Path("src/ccr_bringup/config/recorder.yaml"),
        'Topic patterns are shell-style globs over the whole name ("*" also matches "/"); a '
        'list or one comma-separated string ("" = none: a params file cannot hold an empty '
        "list). Relative patterns are in the recorder's namespace (ccr/* under /rig2 is "
        "/rig2/ccr/*); names without wildcards follow the node's remaps (/clock remapped to "
        "/rig2/clock).",
        "What the recorder does with them: [bags.md](bags.md). Topic patterns are shell-style "
        "globs over the whole name (`*` also matches `/`); relative ones are in the recorder's "
        "namespace.",
        (Extra("use_sim_time", False,
               "rclpy's own: true: log time = /clock time (the sim's), else system time"),)),
    ParamFile(
        "ccr_player", "ccr_bringup.replay", Path("src/ccr_bringup/config/player.yaml"),
        "Replays a bag onto the topics it recorded."),
)

DOC_INTRO = """\
# Node parameters

Each node reads its parameters from a YAML file in the `--ros-args --params-file` format; the
shipped files are `src/<pkg>/config/*.yaml` (`colcon build` installs them to
`share/<pkg>/config/`; in the venv they are read from `src/<pkg>/config/` directly). Besides the
node parameters, `ccr_model/config/` holds the system description (`ccr_two_arm.yaml`,
[model.md](model.md)) and the marker set (`ccr_two_arm_markers.yaml`,
[hardware.md](hardware.md)), and `ccr_bringup/graphs/` the graphs. Parameters are checked at
start: a bad one (unknown name, wrong type, out of range) makes the node exit with status 2 and a
one-line message that names it. SI units unless a name says otherwise.

Each node's schema (`SCHEMA`, a `ccr_common.params.Schema`) is the one place of its defaults and
descriptions: this page and the shipped files are written from the schemas by `make params`
(`scripts/params.py`), and a test fails while either differs from what it writes. A default
"unset" means the node derives the value (the parameter's description says from what); every
parameter is fixed at start unless it says it may change while running.
"""


def doc_text() -> str:
    parts = [DOC_INTRO]
    for f in FILES:
        notes = (f"`{f.path.as_posix()}`, from `{f.schema_module}` (node name "
                 f"`{f.schema.node_name}`)." + (f" {f.notes}" if f.notes else ""))
        section = [f"## {f.executable}", "", *wrap(notes, LINE_LENGTH, LINE_LENGTH), "",
                   markdown_table(f.schema, f.extras).rstrip("\n")]
        parts.append("\n".join(section) + "\n")
    return "\n".join(parts)


def outputs() -> dict[Path, str]:
    """Every generated file (relative to the repository root) and the text it must hold."""
    out = {f.path: f.generated() for f in FILES}
    out[DOC] = doc_text()
    return out


def stale(root: Path = ROOT) -> list[Path]:
    """The generated files whose text differs from what this writes."""
    return [path for path, text in outputs().items()
            if not (root / path).exists() or (root / path).read_text() != text]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; list the files that differ, exit 1 if any")
    args = parser.parse_args(argv)
    if args.check:
        bad = stale()
        for path in bad:
            print(f"{path}: differs from its schema's text (run `make params`)", file=sys.stderr)
        return 1 if bad else 0
    for path, text in outputs().items():
        target = ROOT / path
        if not target.exists() or target.read_text() != text:
            target.write_text(text)
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
