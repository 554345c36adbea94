"""``ccr_container``: several CCR nodes in one process, on one executor.

    ccr_container --node ccr_sim_node --ros-args -p timing_mode:=lockstep \\
                  --node ccr_controller_node --ros-args --params-file controller.yaml

Each ``--node EXECUTABLE`` starts a segment: the node that executable runs, with the ROS
arguments that follow it (and only those: params files, ``-p``, remaps), as if it ran alone.
The nodes stay separate ROS nodes that exchange topics; what composition saves is the hop
between processes. Two nodes that take turns every step (the lockstep `sim` graph's sim and
controller) pay one process wake-up and one inter-process delivery per message otherwise;
in one process the middleware hands a message to the other node's subscription directly and
the executor runs its callback next (docs/lockstep.md gives the figures).

An executable can be composed when its console script's module defines ``PROGRAM``, a
ccr_common.runner.NodeProgram (its own main() runs the same one). Graph files compose nodes
with ``container:`` (ccr_bringup.launch_file). Exit status as every node's (ccr_common.runner):
2 for an unknown executable or a bad configuration of any node.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points

from ccr_common.runner import EXIT_CONFIG, NodeProgram, run_composed

EXECUTABLE = "ccr_container"
#: the argument that starts each node's segment
NODE_FLAG = "--node"


class ContainerArgumentError(ValueError):
    """The command line does not name composable nodes; the message says what was expected."""


def split_segments(argv: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``--node EXE args... --node EXE args...`` as [(EXE, args), ...]."""
    if not argv or argv[0] != NODE_FLAG:
        raise ContainerArgumentError(f"expected '{NODE_FLAG} EXECUTABLE [--ros-args ...]' "
                                     f"for each node, got {list(argv)[:3]}")
    segments: list[tuple[str, list[str]]] = []
    i = 0
    while i < len(argv):
        if argv[i] != NODE_FLAG:
            segments[-1][1].append(argv[i])
            i += 1
            continue
        if i + 1 >= len(argv) or argv[i + 1].startswith("-"):
            raise ContainerArgumentError(f"'{NODE_FLAG}' at argument {i + 1} is not followed "
                                         "by an executable name")
        segments.append((argv[i + 1], []))
        i += 2
    for exe, args in segments:
        if args and args[0] != "--ros-args":
            raise ContainerArgumentError(f"{exe}: expected '--ros-args ...' after the "
                                         f"executable, got {args[0]!r}")
    names = [exe for exe, _ in segments]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ContainerArgumentError(f"each executable once per container ({twice} given "
                                     "twice: its nodes would have the same name)")
    return segments


def node_program(executable: str) -> NodeProgram:
    """The NodeProgram of the installed console script ``executable``."""
    found = [ep for ep in entry_points(group="console_scripts") if ep.name == executable]
    if not found:
        raise ContainerArgumentError(f"{executable!r} is not an installed console script "
                                     "(make setup, or colcon build and source the workspace)")
    module_name = found[0].value.partition(":")[0].strip()
    program = getattr(importlib.import_module(module_name), "PROGRAM", None)
    if not isinstance(program, NodeProgram):
        raise ContainerArgumentError(f"{executable!r} cannot be composed: its module "
                                     f"{module_name} defines no PROGRAM (a NodeProgram)")
    return program


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        programs = [(node_program(exe), seg) for exe, seg in split_segments(args)]
    except ContainerArgumentError as exc:
        print(f"{EXECUTABLE}: cannot start: {exc}", file=sys.stderr, flush=True)
        return EXIT_CONFIG
    return run_composed(EXECUTABLE, programs)


if __name__ == "__main__":
    sys.exit(main())
