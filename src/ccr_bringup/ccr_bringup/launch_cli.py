"""`ccr-launch`: start a CCR graph from a graph file and supervise it until it ends.

    ccr-launch sim [mode:=nominal ...] [namespace:=/rig2] [--duration 30] [--dry-run]
    ccr-launch path/to/my_graph.graph.yaml

A bare name is one of the graph files shipped in ccr_bringup's graphs/ folder
(graphs/<name>.graph.yaml; `ccr-launch --list` shows them). Exit code: 0 when every process
ended well, 1 when one failed, 2 for a bad graph file or argument.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ccr_bringup.launch_file import LaunchFileError, load_launch, parse_assignments
from ccr_bringup.supervisor import Supervisor, command_line
from ccr_model.paths import package_share_file

#: how a graph file's name ends (the rest is the graph's name)
GRAPH_SUFFIX = ".graph.yaml"


def shipped_graph_dir() -> Path:
    """ccr_bringup's graphs/ folder (source tree or install share)."""
    return package_share_file(__file__, "ccr_bringup", "graphs")


def shipped_graphs() -> dict[str, Path]:
    """name -> graph file, for every graph shipped in graphs/."""
    return {p.name.removesuffix(GRAPH_SUFFIX): p
            for p in sorted(shipped_graph_dir().glob(f"*{GRAPH_SUFFIX}"))}


def graph_name(path: Path) -> str:
    """graphs/sim.graph.yaml -> sim; my.yaml -> my."""
    return path.name.removesuffix(GRAPH_SUFFIX) if path.name.endswith(GRAPH_SUFFIX) else path.stem


def resolve_launch_file(name: str) -> Path:
    """A path as given, or the shipped graphs/<name>.graph.yaml."""
    path = Path(name)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return path
    shipped = shipped_graphs()
    if name not in shipped:
        raise LaunchFileError(f"graph {name!r}: not a file and not a shipped graph "
                              f"(shipped: {', '.join(shipped)})")
    return shipped[name]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ccr-launch", description=__doc__.split("\n\n")[0])
    p.add_argument("launch_file", nargs="?", help="a shipped graph name or a graph file path")
    p.add_argument("assignments", nargs="*", metavar="NAME:=VALUE",
                   help="launch arguments (see the file's `arguments:`; every graph also "
                        "takes namespace:=/NS)")
    p.add_argument("--duration", type=float, default=None,
                   help="stop everything after this many wall-clock seconds")
    p.add_argument("--grace", type=float, default=5.0,
                   help="seconds each process gets after SIGINT (then SIGTERM, then SIGKILL)")
    p.add_argument("--dry-run", action="store_true",
                   help="print the resolved command lines and exit")
    p.add_argument("--list", action="store_true", help="list the shipped graphs")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.list:
        for name in shipped_graphs():
            print(name)
        return 0
    if args.launch_file is None:
        build_parser().print_usage(sys.stderr)
        return 2
    if args.duration is not None and not args.duration > 0:
        print("ccr-launch: --duration: expected a positive number of seconds", file=sys.stderr)
        return 2
    try:
        desc = load_launch(resolve_launch_file(args.launch_file),
                           parse_assignments(args.assignments))
    except LaunchFileError as exc:
        print(f"ccr-launch: {exc}", file=sys.stderr)
        return 2
    if args.dry_run:
        for node in desc.nodes:
            notes = (" (required)" if node.required else "") + (
                f" (lifecycle: {node.lifecycle}, configured and activated)"
                if node.lifecycle else "")
            print(f"{node.name}{notes}: {command_line(node.argv)}")
        return 0
    sup = Supervisor(desc.nodes, grace=args.grace, stop_waves=desc.stop)
    sup.install_signal_handlers()
    sup.start()
    outcome = sup.wait(duration=args.duration)
    codes = ", ".join(f"{n}={rc}" for n, rc in outcome.returncodes.items())
    sup.log("launch", f"ended ({outcome.reason}); exit codes: {codes}")
    if not outcome.ok:
        sup.log("launch", f"failed: {', '.join(outcome.failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
