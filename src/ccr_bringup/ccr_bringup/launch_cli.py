"""`ccr-launch`: start a CCR graph from a graph file and supervise it until it ends.

    ccr-launch sim [mode:=nominal ...] [namespace:=/rig2] [--duration 30] [--dry-run]
    ccr-launch path/to/my_graph.graph.yaml
    ccr-launch hardware --host control,bus     # this computer's part of a split graph

A bare name is one of the graph files shipped in ccr_bringup's graphs/ folder
(graphs/<name>.graph.yaml; `ccr-launch --list` shows them). Exit code: 0 when every process
ended well, 1 when one failed, 2 for a bad graph file or argument.

A graph split across hosts (its nodes name a `host:`) is started one part per computer:
`--host NAME[,NAME]` (default: the CCR_HOST environment variable; neither: the whole graph
here). The part's processes discover the others on the subnet (or only ROS_STATIC_PEERS where
that is set), the whole graph keeps discovery to this host; the launcher then waits for the
peers on the other hosts (their ready subscriptions and lifecycle nodes) before it activates
its own lifecycle nodes (the driver's torque goes on once a controller is there).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping
from pathlib import Path

from ccr_bringup.launch_file import (
    DISCOVERY_RANGES,
    LaunchFileError,
    discovery_environment,
    load_launch,
    parse_assignments,
)
from ccr_bringup.supervisor import Supervisor, command_line
from ccr_model.paths import package_share_file

#: how a graph file's name ends (the rest is the graph's name)
GRAPH_SUFFIX = ".graph.yaml"
#: the hosts of a split graph this computer runs when no --host is given (e.g. "control,bus")
HOST_ENV = "CCR_HOST"


def chosen_hosts(given: list[str] | None = None,
                 environ: Mapping[str, str] | None = None) -> list[str]:
    """The hosts of --host (each may be a comma list), else of CCR_HOST; [] = the whole graph."""
    env = os.environ if environ is None else environ
    items = given if given else [env.get(HOST_ENV, "")]
    return [h.strip() for item in items for h in item.split(",") if h.strip()]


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
    p.add_argument("--host", action="append", default=None, metavar="NAME[,NAME]",
                   help=f"start only these hosts' nodes of a graph split across hosts "
                        f"(default: ${HOST_ENV}; neither: the whole graph)")
    p.add_argument("--discovery", choices=DISCOVERY_RANGES, default=None,
                   help="ROS_AUTOMATIC_DISCOVERY_RANGE of the processes instead of the "
                        "launcher's choice (LOCALHOST for a whole graph, SUBNET or the static "
                        "peers for a part of a split one)")
    p.add_argument("--peers-timeout", type=float, default=None, metavar="S",
                   help="fail when the peers on other hosts are not all seen within S s "
                        "(default: wait as long as the launch runs)")
    p.add_argument("--dry-run", action="store_true",
                   help="print the resolved command lines and exit")
    p.add_argument("--list", action="store_true", help="list the shipped graphs")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_intermixed_args(argv)  # GRAPH --host control port:=...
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
    if args.peers_timeout is not None and not args.peers_timeout > 0:
        print("ccr-launch: --peers-timeout: expected a positive number of seconds",
              file=sys.stderr)
        return 2
    try:
        desc = load_launch(resolve_launch_file(args.launch_file),
                           parse_assignments(args.assignments), hosts=chosen_hosts(args.host))
        discovery = discovery_environment(desc, os.environ, args.discovery)
    except LaunchFileError as exc:
        print(f"ccr-launch: {exc}", file=sys.stderr)
        return 2
    where = (f"hosts {', '.join(desc.selected)} of {', '.join(desc.hosts)}" if desc.selected
             else "the whole graph on this host")
    peers = discovery["ROS_STATIC_PEERS"]
    about = (f"[launch] {where}; discovery {discovery['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
             + (f" with static peers {peers}" if peers else "")
             + f", ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}")
    if args.dry_run:  # the command lines on stdout, the rest beside them on stderr
        print(about, file=sys.stderr)
        for node in desc.nodes:
            notes = (" (required)" if node.required else "") + (
                f" (lifecycle: {node.lifecycle}, configured and activated)"
                if node.lifecycle else "") + (
                f" ({node.scheduling.describe()})" if node.scheduling else "")
            print(f"{node.name}{notes}: {command_line(node.argv)}")
        for topic, node_name, host in desc.peer_subscriptions:
            print(f"[launch] peer on host {host}: {node_name} subscribed to {topic}",
                  file=sys.stderr)
        for name, host in desc.peer_lifecycle:
            print(f"[launch] peer on host {host}: lifecycle node {name} active",
                  file=sys.stderr)
        return 0
    # the launcher's own participant (lifecycle, peers) and every child discover alike
    os.environ.update(discovery)
    sup = Supervisor(desc.nodes, grace=args.grace, stop_waves=desc.stop,
                     peer_subscriptions=desc.peer_subscriptions,
                     peer_lifecycle=desc.peer_lifecycle, namespace=desc.namespace,
                     peers_timeout=args.peers_timeout)
    print(about, flush=True)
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
