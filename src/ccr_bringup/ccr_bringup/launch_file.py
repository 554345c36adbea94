"""Graph files of the CCR stack: which processes run, with which parameters (no ROS here).

The PyPI ROS 2 wheels have no `launch`/`launch_ros` (docs/development.md), so each graph is
described once in a YAML graph file (graphs/<name>.graph.yaml: not a ROS launch file, so no
ROS tool takes it for one) and started by `ccr-launch` here, or by `launch/ccr.launch.py` on a
full ROS 2 install, which turns the same description into launch_ros Node actions
(`ros_launch_entities`). The form:

    arguments:                  # defaults, overridden by NAME:=VALUE on the command line
      mode: adaptive
      record: "true"
    nodes:                      # started in this order, stopped in the reverse order
      - name: ccr_sim           # label for logs (and the ROS node name if `ros_name` is set)
        package: ccr_sim
        executable: ccr_sim_node
        params_files: [package://ccr_sim/config/sim.yaml]   # or paths relative to this file
        parameters: {timing_mode: lockstep}                 # -p overrides, nested keys flatten
        required: true          # its exit ends the launch
        lifecycle: true         # a lifecycle node (needs ros_name): configured and activated
                                # through its lifecycle services once started
        condition: $(record)    # started only if true/1/yes; also `$(a) == x`, `not $(b)`
        wait_for: /tmp/ttyDXL   # started once this path exists (e.g. a port another node makes)
        container: loop         # run in one process with the other nodes of container `loop`
        rt_priority: 50         # SCHED_FIFO priority 1..99 of its process (0: none)
        cpu_affinity: [1]       # the CPUs its process runs on
        lock_memory: false      # mlockall: none of its pages is ever swapped out
        host: control           # the host it runs on, in a graph split across hosts
      - name: tool
        command: [python3, -c, "print(1)"]   # any command instead of package/executable

    ready:                      # optional: subscriptions that mean "the graph is wired";
      - {topic: ccr/midpoint, node: ccr_controller}   # ccr-experiment waits for them
    stop:                       # optional: the stop order in waves; each wave's processes
      - [tool]                  # are signalled together, the next wave once they have all
      - [ccr_sim]               # exited (default: one at a time, in reverse start order)

Nodes with the same `container: NAME` run in one process named NAME (`ccr_container`, started
where its first node is; each node keeps its own parameters, remaps and ROS name): for nodes
that exchange a message every step, where the hop between processes costs more than the
step. A container's nodes must be ROS nodes (package + executable) whose module can be
composed (ccr_bringup.container), not lifecycle nodes and without `wait_for`; they share one
environment and, in `stop`, one wave; the process is required when one of them is.

`rt_priority`, `cpu_affinity` and `lock_memory` are handed to the node's process in the
environment (ccr_common.scheduling, which the process applies before rclpy.init; where the
system refuses, it warns and runs at normal priority). A container's nodes share one process,
so they must ask for the same.

`host` names the computer a node runs on when the graph is split across several (the rig's:
`capture`, `control`, `bus`). In a graph that names hosts every node names one, and every
`ready` entry names a node by the `ros_name` of one of the graph's nodes (so its host is
known). load_launch(..., hosts=[...]) keeps only those hosts' nodes (`ccr-launch GRAPH --host
control`); the description then knows the `peers`: the ready subscriptions and the lifecycle
nodes that live on the other hosts, which the launcher waits for. Discovery follows the
choice (`discovery_environment`): the whole graph on one host keeps DDS to LOCALHOST; a part
of a split graph discovers its peers on the SUBNET, or only the hosts named in
ROS_STATIC_PEERS where that is set. Either way Fast DDS sends over UDP without blocking (a
host whose link is down would otherwise stall every node that publishes to another host).

`$(NAME)` in any string is replaced by the argument's value, also in another argument's
default. A file with a `scenario` argument also has `$(scenario_dt)`: that scenario's time step
from ccr_controller.gains (the one place it is written), so no launch file repeats it.

Every graph also takes `namespace` (default none): each ROS node (package + executable) is
started with `-r __ns:=NS`, so the graph's relative topics (ccr_common.topics) move with it,
and with `-r /clock:=NS/clock`, so that two simulated graphs in one DDS domain each run on
their own sim time (rclpy's time source follows the remap). /diagnostics stays global; the
statuses carry each node's fully qualified name.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ccr_common import topics
from ccr_common.params import flatten_parameters
from ccr_common.scheduling import (
    SCHEDULING_ENV,
    SchedulingRequest,
    parse_cpus,
    parse_flag,
    parse_priority,
)
from ccr_controller.gains import default_gains
from ccr_model.paths import package_share_file
from ccr_model.yaml_keys import KeyReader

_SUBSTITUTION = re.compile(r"\$\((\w+)\)")
#: node, ROS and container names
_IDENTIFIER = re.compile(r"[A-Za-z_]\w*")
_NODE_KEYS = {"name", "package", "executable", "command", "params_files", "parameters",
              "required", "condition", "ros_name", "env", "lifecycle", "wait_for", "container",
              "rt_priority", "cpu_affinity", "lock_memory", "host"}
#: the executable that runs a `container`'s nodes in one process (ccr_bringup.container)
CONTAINER_PACKAGE, CONTAINER_EXECUTABLE = "ccr_bringup", "ccr_container"
#: the argument every graph takes, declared or not: the ROS namespace of all its nodes
NAMESPACE_ARGUMENT = "namespace"
_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off", ""}


class LaunchFileError(ValueError):
    """A launch file (or an argument given for it) is malformed; the message names the key."""


@dataclass(frozen=True)
class NodeSpec:
    """One process of the launch: its command line, resolved, and how its exit counts. A ROS
    node (package + executable) also keeps the parts of its command line, which
    `ros_launch_entities` hands to launch_ros."""

    name: str
    argv: tuple[str, ...]
    required: bool = False
    env: Mapping[str, str] = field(default_factory=dict)
    #: the fully qualified name of a lifecycle node (its services are <lifecycle>/change_state)
    lifecycle: str | None = None
    package: str | None = None
    executable: str | None = None
    params_files: tuple[str, ...] = ()
    #: -p overrides, flattened (dotted names), YAML-typed
    parameters: Mapping[str, Any] = field(default_factory=dict)
    ros_name: str | None = None
    namespace: str = "/"
    #: (from, to) topic remaps
    remaps: tuple[tuple[str, str], ...] = ()
    #: a path that must exist before the process starts ("" = none)
    wait_for: str = ""
    #: a member: the container process it runs in ("" = its own process)
    container: str = ""
    #: a container process: its nodes, in start order (each as if it ran alone)
    members: tuple[NodeSpec, ...] = ()
    #: the real-time scheduling its process asks for (also in env, as the process reads it)
    scheduling: SchedulingRequest = field(default_factory=SchedulingRequest)
    #: the host it runs on in a graph split across hosts ("" = a graph that names none)
    host: str = ""


@dataclass(frozen=True)
class LaunchDescription:
    source: str
    arguments: Mapping[str, str]
    nodes: tuple[NodeSpec, ...]
    #: (topic, ROS node name) subscriptions that must exist before a run counts as started
    ready: tuple[tuple[str, str], ...] = ()
    #: the ROS namespace of every node ("/" = none)
    namespace: str = "/"
    #: the stop order: waves of process names, each stopped together once the wave before has
    #: exited (started processes only); () = one at a time in reverse start order
    stop: tuple[tuple[str, ...], ...] = ()
    #: every host the graph names (() = a graph for one host)
    hosts: tuple[str, ...] = ()
    #: the hosts whose nodes this description starts (() = all of them: the whole graph)
    selected: tuple[str, ...] = ()
    #: what lives on the other hosts: (topic, ROS node, host) ready subscriptions
    peer_subscriptions: tuple[tuple[str, str, str], ...] = ()
    #: (fully qualified name, host) of the lifecycle nodes on the other hosts
    peer_lifecycle: tuple[tuple[str, str], ...] = ()

    @property
    def split(self) -> bool:
        """True when only part of a graph split across hosts runs here."""
        return bool(self.selected) and set(self.selected) != set(self.hosts)

    def spec(self, name: str) -> NodeSpec:
        """The node or process called ``name``, also a container's member; KeyError if none."""
        for n in self.nodes:
            for candidate in (n, *n.members):
                if candidate.name == name:
                    return candidate
        raise KeyError(f"{self.source}: no node {name!r}")


def parse_assignments(items: list[str], source: str = "command line") -> dict[str, str]:
    """NAME:=VALUE pairs (as ros2 launch takes them) into a dict."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition(":=")
        if not sep or not re.fullmatch(r"\w+", name):
            raise LaunchFileError(f"{source}: argument {item!r}: expected NAME:=VALUE")
        out[name] = value
    return out


def _substitute(value: Any, args: Mapping[str, str], reader: KeyReader, key: str,
                typed: bool = False) -> Any:
    """Replace $(NAME) in strings. typed: a value that is exactly one $(NAME) takes the YAML
    type of the argument's text (so `publish_midpoint: $(perfect)` stays a bool parameter)."""
    if isinstance(value, str):
        def one(m: re.Match[str]) -> str:
            if m.group(1) not in args:
                raise reader.fail(key, f"a declared argument in $({m.group(1)}) "
                                       f"(declared: {sorted(args)})")
            return args[m.group(1)]
        whole = _SUBSTITUTION.fullmatch(value)
        text = _SUBSTITUTION.sub(one, value)
        if typed and whole:
            try:
                return yaml.safe_load(text) if text else ""
            except yaml.YAMLError:
                return text
        return text
    if isinstance(value, list):
        return [_substitute(v, args, reader, f"{key}[{i}]", typed) for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {k: _substitute(v, args, reader, f"{key}.{k}",
                               typed or (k == "parameters" and key.startswith("nodes[")))
                for k, v in value.items()}
    return value


def _truth(value: Any, reader: KeyReader, key: str) -> bool:
    """true/false, 1/0, yes/no, on/off; or `A == B`, `A != B`, `not X` (after substitution)."""
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    for op, want in (("==", True), ("!=", False)):
        left, found, right = text.partition(op)
        if found:
            return (left.strip() == right.strip()) == want
    if text.startswith("not "):
        return not _truth(text[4:], reader, key)
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise reader.fail(key, "true or false (or 1/0, yes/no)", value)


def parameter_argument(name: str, value: Any) -> str:
    """`name:=value` for `--ros-args -p`; rclpy reads the value as YAML, so dump it so."""
    text = yaml.safe_dump(value, default_flow_style=True, width=10**6).strip()
    if text.endswith("\n..."):
        text = text[: -len("\n...")]
    text = text.removesuffix("...").strip()
    return f"{name}:={text}"


def package_file(uri: str, reader: KeyReader, key: str) -> Path:
    """package://<pkg>/<path> -> the file, in the source tree or the package's install share."""
    pkg, _, rel = uri.removeprefix("package://").partition("/")
    if not pkg or not rel:
        raise reader.fail(key, "package://<package>/<path in the package>", uri)
    spec = importlib.util.find_spec(pkg)
    if spec is None or spec.origin is None:
        raise reader.fail(key, f"an installed package (no Python package {pkg!r})", uri)
    try:
        return package_share_file(spec.origin, pkg, rel)
    except FileNotFoundError as exc:
        raise reader.fail(key, f"an existing file ({exc})", uri) from None


def find_executable(package: str, executable: str) -> str | None:
    """The venv's console script, else <prefix>/lib/<pkg>/<exe> (ros2 run's rule), else PATH."""
    candidates = [Path(sys.executable).parent / executable]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "lib" / package / executable)
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    return shutil.which(executable)


def namespace_remaps(namespace: str) -> tuple[tuple[str, str], ...]:
    """The remaps a node of a graph in `namespace` gets besides its namespace: its own clock."""
    if namespace == "/":
        return ()
    return ((topics.CLOCK, topics.resolve(topics.CLOCK.lstrip("/"), namespace)),)


def _node(raw: Any, index: int, args: Mapping[str, str], base: Path,
          reader: KeyReader, namespace: str = "/") -> NodeSpec | None:
    key = f"nodes[{index}]"
    raw = reader.mapping(raw, key, _NODE_KEYS, {"name"})
    raw = _substitute(raw, args, reader, key)
    name = raw["name"]
    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name):
        raise reader.fail(f"{key}.name", "an identifier", name)
    key = f"nodes.{name}"
    if "condition" in raw and not _truth(raw["condition"], reader, f"{key}.condition"):
        return None
    if ("command" in raw) == ("executable" in raw):
        raise reader.fail(key, "either 'command' or 'package' + 'executable'")
    pkg = exe = None
    if "command" in raw:
        cmd = raw["command"]
        if not isinstance(cmd, list) or not cmd or not all(isinstance(c, str) for c in cmd):
            raise reader.fail(f"{key}.command", "a non-empty list of strings", cmd)
        argv = list(cmd)
    else:
        pkg, exe = raw.get("package"), raw["executable"]
        if not isinstance(pkg, str) or not isinstance(exe, str):
            raise reader.fail(f"{key}.package", "package and executable names (strings)")
        path = find_executable(pkg, exe)
        if path is None:
            raise reader.fail(f"{key}.executable", f"an installed executable: {exe!r} of {pkg!r} "
                                                   "is not in the venv, lib/<pkg>/ or PATH "
                                                   "(make setup, or colcon build and source)")
        argv = [path]
    ros: list[str] = []
    resolved_files: list[str] = []
    files = raw.get("params_files", [])
    if not isinstance(files, list):
        raise reader.fail(f"{key}.params_files", "a list of files", files)
    for i, f in enumerate(files):
        fkey = f"{key}.params_files[{i}]"
        if not isinstance(f, str):
            raise reader.fail(fkey, "a file name", f)
        path = package_file(f, reader, fkey) if f.startswith("package://") else base / f
        if not path.is_file():
            raise reader.fail(fkey, "an existing file", str(path))
        ros += ["--params-file", str(path)]
        resolved_files.append(str(path))
    params = raw.get("parameters", {})
    if not isinstance(params, dict):
        raise reader.fail(f"{key}.parameters", "a mapping of parameter names to values", params)
    flat = flatten_parameters(params)
    for pname, value in flat.items():
        ros += ["-p", parameter_argument(pname, value)]
    ros_name = raw.get("ros_name")
    if ros_name is not None:
        if not isinstance(ros_name, str) or not _IDENTIFIER.fullmatch(ros_name):
            raise reader.fail(f"{key}.ros_name", "a ROS node name (letters, digits, _)",
                              ros_name)
        ros += ["-r", f"__node:={ros_name}"]
    # a ROS node moves with the graph's namespace; a bare command is not assumed to be one
    node_ns = namespace if exe is not None else "/"
    remaps = namespace_remaps(node_ns)
    if node_ns != "/":
        ros += ["-r", f"__ns:={node_ns}"]
    for old, new in remaps:
        ros += ["-r", f"{old}:={new}"]
    if ros:
        argv += ["--ros-args", *ros]
    env = raw.get("env", {})
    if not isinstance(env, dict):
        raise reader.fail(f"{key}.env", "a mapping of variable names to strings", env)
    env = {str(k): str(v) for k, v in env.items()}
    scheduling = _scheduling(raw, key, reader)
    for var in SCHEDULING_ENV:
        if var in env:
            raise reader.fail(f"{key}.env.{var}", "no scheduling variable (ask with "
                                                  "rt_priority, cpu_affinity, lock_memory)")
    env.update(scheduling.environment())
    host = raw.get("host", "")
    if host != "" and (not isinstance(host, str) or not _IDENTIFIER.fullmatch(host)):
        raise reader.fail(f"{key}.host", "a host name (an identifier, e.g. control)", host)
    wait_for = raw.get("wait_for", "")
    if not isinstance(wait_for, str):
        raise reader.fail(f"{key}.wait_for", "a path (string)", wait_for)
    is_lifecycle = _truth(raw.get("lifecycle", False), reader, f"{key}.lifecycle")
    container = raw.get("container", "")
    if container:
        if not isinstance(container, str) or not _IDENTIFIER.fullmatch(container):
            raise reader.fail(f"{key}.container", "a container name (an identifier)", container)
        if exe is None or is_lifecycle or wait_for:
            raise reader.fail(f"{key}.container", "a ROS node (package + executable), neither "
                                                  "a lifecycle node nor one with wait_for")
    lifecycle = None
    if is_lifecycle:
        if not isinstance(ros_name, str) or not ros_name:
            raise reader.fail(f"{key}.ros_name", "the node's ROS name, which a lifecycle node "
                                                 "needs (its services are named after it)")
        lifecycle = f"{node_ns.rstrip('/')}/{ros_name}"
    return NodeSpec(name, tuple(argv), _truth(raw.get("required", False), reader,
                                              f"{key}.required"),
                    env, lifecycle,
                    package=pkg, executable=exe, params_files=tuple(resolved_files),
                    parameters=flat, ros_name=ros_name, namespace=node_ns, remaps=remaps,
                    wait_for=wait_for, container=container, scheduling=scheduling, host=host)


def _scheduling(raw: Mapping[str, Any], key: str, reader: KeyReader) -> SchedulingRequest:
    """A node's rt_priority, cpu_affinity and lock_memory (after substitution: an argument's
    text, or the file's YAML value)."""
    parsed: list[Any] = []
    for name, parse, default in (("rt_priority", parse_priority, 0),
                                 ("cpu_affinity", parse_cpus, None),
                                 ("lock_memory", parse_flag, False)):
        try:
            parsed.append(parse(raw.get(name, default)))
        except ValueError as exc:
            text = str(exc).rsplit(", got ", 1)[0]
            raise reader.fail(f"{key}.{name}", text, raw[name]) from None
    return SchedulingRequest(*parsed)


def scenario_dt(scenario: str) -> float:
    """The time step of a scenario (a user trajectory takes regulation's)."""
    return default_gains("tracking" if scenario == "tracking" else "regulation").dt


def load_launch(path: str | Path, overrides: Mapping[str, str] | None = None,
                hosts: Sequence[str] | None = None) -> LaunchDescription:
    """Read a launch file; overrides (from NAME:=VALUE) must name declared arguments. hosts:
    start only the nodes of these hosts of a graph split across hosts (None or empty: all)."""
    path = Path(path)
    reader = KeyReader(str(path), LaunchFileError)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise LaunchFileError(f"{path}: cannot read the launch file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise LaunchFileError(f"{path}: not valid YAML ({exc})") from None
    data = reader.mapping(data, "launch file", {"arguments", "nodes", "ready", "stop"},
                          {"nodes"})
    declared = data.get("arguments") or {}
    if not isinstance(declared, dict):
        raise reader.fail("arguments", "a mapping of argument names to default values", declared)
    args = {str(k): "" if v is None else str(v).lower() if isinstance(v, bool) else str(v)
            for k, v in declared.items()}
    args.setdefault(NAMESPACE_ARGUMENT, "")
    for name, value in (overrides or {}).items():
        if name not in args:
            raise reader.fail(f"arguments.{name}",
                              f"a declared argument (declared: {sorted(args)})")
        args[name] = value
    if "scenario" in args and "scenario_dt" not in args:
        args["scenario_dt"] = repr(scenario_dt(args["scenario"]))
    for name in list(args):
        args[name] = _substitute(args[name], args, reader, f"arguments.{name}")
    try:
        namespace = topics.normalize_namespace(args[NAMESPACE_ARGUMENT])
    except ValueError as exc:
        raise reader.fail(f"arguments.{NAMESPACE_ARGUMENT}", str(exc)) from None
    args[NAMESPACE_ARGUMENT] = "" if namespace == "/" else namespace
    raw_nodes = data["nodes"]
    if not isinstance(raw_nodes, list) or not raw_nodes:
        raise reader.fail("nodes", "a non-empty list of nodes", raw_nodes)
    nodes = [n for i, r in enumerate(raw_nodes)
             if (n := _node(r, i, args, path.parent, reader, namespace)) is not None]
    names = [n.name for n in nodes]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise reader.fail(f"nodes.{dup[0]}", "unique node names")
    graph_hosts = tuple(dict.fromkeys(n.host for n in nodes if n.host))
    if graph_hosts:
        for n in nodes:
            if not n.host:
                raise reader.fail(f"nodes.{n.name}.host", "the host it runs on (the graph "
                                  f"names hosts for its other nodes: {list(graph_hosts)})")
    ready: list[tuple[str, str]] = []
    raw_ready = data.get("ready") or []
    if not isinstance(raw_ready, list):
        raise reader.fail("ready", "a list of {topic, node} entries", raw_ready)
    for i, item in enumerate(raw_ready):
        item = reader.mapping(item, f"ready[{i}]", {"topic", "node"}, {"topic", "node"})
        if not all(isinstance(item[k], str) and item[k] for k in ("topic", "node")):
            raise reader.fail(f"ready[{i}]", "topic and node names (strings)", item)
        ready.append((item["topic"], item["node"]))
    host_of = {n.ros_name: n.host for n in nodes if n.ros_name}
    if graph_hosts:
        for i, (_, node) in enumerate(ready):
            if node not in host_of:
                raise reader.fail(f"ready[{i}].node", "the ros_name of one of the graph's "
                                  "nodes (a graph split across hosts must know the host of "
                                  f"each ready subscription; ros_names: {sorted(host_of)})",
                                  node)
    selected = _select_hosts(hosts, graph_hosts, reader)
    if selected:
        here = set(selected)
        peer_subs = tuple((t, n, host_of[n]) for t, n in ready if host_of[n] not in here)
        peer_lifecycle = tuple((n.lifecycle, n.host) for n in nodes
                               if n.lifecycle and n.host not in here)
        nodes = [n for n in nodes if n.host in here]
    else:
        peer_subs, peer_lifecycle = (), ()
    declared_names = [r.get("name") for r in raw_nodes if isinstance(r, dict)]
    stop = _stop_waves(data.get("stop"), declared_names, [n.name for n in nodes], reader)
    nodes, stop = _compose(nodes, stop, declared_names, reader)
    return LaunchDescription(str(path), args, tuple(nodes), tuple(ready), namespace, stop,
                             graph_hosts, selected, peer_subs, peer_lifecycle)


def _select_hosts(hosts: Sequence[str] | None, graph_hosts: tuple[str, ...],
                  reader: KeyReader) -> tuple[str, ...]:
    """The chosen hosts, checked against the graph's ((): the whole graph)."""
    chosen = tuple(dict.fromkeys(h for h in (hosts or ()) if h))
    if not chosen:
        return ()
    if not graph_hosts:
        raise LaunchFileError(f"{reader.source}: host {chosen[0]!r}: this graph names no "
                              "hosts (its nodes have no `host:`), it runs whole on one host")
    for h in chosen:
        if h not in graph_hosts:
            raise LaunchFileError(f"{reader.source}: host {h!r}: not a host of this graph "
                                  f"(its hosts: {', '.join(graph_hosts)})")
    return chosen


#: the discovery range of a graph that runs whole on one host, and of a part of a split one
WHOLE_GRAPH_DISCOVERY = "LOCALHOST"
SPLIT_GRAPH_DISCOVERY = "SUBNET"
DISCOVERY_RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
STATIC_PEERS_ENV = "ROS_STATIC_PEERS"
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF")
#: Fast DDS's transports (the rmw's own: shared memory and UDPv4) with non-blocking UDP sends.
#: When a host's link goes down its kernel drops the neighbours' addresses, and each datagram
#: to another host waits in the neighbour queue, charged to the sending socket; once the
#: socket's buffer is taken a blocking send waits for the link (or for the address lookup to
#: fail, 3 s), and the node's thread with it, also its local publishing and timers (a driver's
#: torque-off timeout). Non-blocking, such a datagram is dropped and the reliable protocol
#: sends it again once the link is back.
TRANSPORTS_ENV = "FASTDDS_BUILTIN_TRANSPORTS"
NON_BLOCKING_TRANSPORTS = "DEFAULT?non_blocking=true"


def discovery_environment(desc: LaunchDescription, environ: Mapping[str, str],
                          override: str | None = None) -> dict[str, str]:
    """The ROS discovery variables of the launch's processes (and of the launcher), and
    their Fast DDS transports.

    The whole graph on one host: LOCALHOST and no static peers, so no other computer in the
    domain (a laptop with a second controller) can join the rig's graph. A part of a split
    graph: LOCALHOST plus ROS_STATIC_PEERS where the environment names the peer hosts (only
    they are discovered), else SUBNET (multicast on the lab network). ``override``: a range
    that replaces the choice (the static peers are kept). The transports: non-blocking UDP
    sends (NON_BLOCKING_TRANSPORTS), unless the environment chooses its own.
    """
    peers = environ.get(STATIC_PEERS_ENV, "").strip()
    transports = {TRANSPORTS_ENV: environ.get(TRANSPORTS_ENV, "").strip()
                  or NON_BLOCKING_TRANSPORTS}
    if override:
        if override not in DISCOVERY_RANGES:
            raise LaunchFileError(f"discovery range {override!r}: expected one of "
                                  f"{list(DISCOVERY_RANGES)}")
        return {DISCOVERY_RANGE_ENV: override, STATIC_PEERS_ENV: peers, **transports}
    if not desc.split:
        return {DISCOVERY_RANGE_ENV: WHOLE_GRAPH_DISCOVERY, STATIC_PEERS_ENV: "", **transports}
    if peers:
        return {DISCOVERY_RANGE_ENV: WHOLE_GRAPH_DISCOVERY, STATIC_PEERS_ENV: peers,
                **transports}
    return {DISCOVERY_RANGE_ENV: SPLIT_GRAPH_DISCOVERY, STATIC_PEERS_ENV: "", **transports}


def _compose(nodes: list[NodeSpec], stop: tuple[tuple[str, ...], ...], declared: list[Any],
             reader: KeyReader) -> tuple[list[NodeSpec], tuple[tuple[str, ...], ...]]:
    """Each container's members replaced by one process (at its first member's place), and
    the stop waves by that process's name."""
    groups: dict[str, list[NodeSpec]] = {}
    for n in nodes:
        if n.container:
            groups.setdefault(n.container, []).append(n)
    if not groups:
        return nodes, stop
    path = find_executable(CONTAINER_PACKAGE, CONTAINER_EXECUTABLE)
    if path is None:
        raise reader.fail("nodes", f"an installed {CONTAINER_EXECUTABLE} of {CONTAINER_PACKAGE} "
                                   "for the graph's containers (make setup, or colcon build)")
    processes: dict[str, NodeSpec] = {}
    for name, members in groups.items():
        key = f"nodes.{members[0].name}.container"
        if name in declared:
            raise reader.fail(key, f"a name no node has ({name!r} is a node's)", name)
        env: dict[str, str] = {}
        argv = [path]
        for m in members:
            lead = members[0]
            for what, mine, first in (
                    ("host", m.host, lead.host),
                    ("rt_priority", m.scheduling.priority, lead.scheduling.priority),
                    ("cpu_affinity", m.scheduling.cpus, lead.scheduling.cpus),
                    ("lock_memory", m.scheduling.lock_memory, lead.scheduling.lock_memory)):
                if mine != first:
                    raise reader.fail(f"nodes.{m.name}.{what}", f"the same {what} as "
                                      f"{lead.name}, for every node of container {name!r} "
                                      "(they are one process)", mine)
            for var, value in m.env.items():
                if env.setdefault(var, value) != value:
                    raise reader.fail(f"nodes.{m.name}.env", f"the same {var} for every node "
                                                             f"of container {name!r}", value)
            argv += ["--node", str(m.executable), *m.argv[1:]]
        waves = {i for i, w in enumerate(stop) for m in members if m.name in w}
        if len(waves) > 1:
            raise reader.fail("stop", f"the nodes of container {name!r} in one wave "
                                      f"({[m.name for m in members]})")
        processes[name] = NodeSpec(name, tuple(argv), any(m.required for m in members), env,
                                   package=CONTAINER_PACKAGE, executable=CONTAINER_EXECUTABLE,
                                   namespace=members[0].namespace, remaps=members[0].remaps,
                                   members=tuple(members), scheduling=members[0].scheduling,
                                   host=members[0].host)
    out: list[NodeSpec] = []
    for n in nodes:
        if not n.container:
            out.append(n)
        elif n is groups[n.container][0]:  # the container starts where its first node is
            out.append(processes[n.container])
    member_of = {m.name: m.container for m in nodes if m.container}
    composed = tuple(tuple(dict.fromkeys(member_of.get(n, n) for n in wave)) for wave in stop)
    return out, composed


def _stop_waves(raw: Any, declared: list[Any], started: list[str],
                reader: KeyReader) -> tuple[tuple[str, ...], ...]:
    """The `stop` waves, checked against every node the file declares (each exactly once,
    whatever its condition), then cut down to the started ones."""
    if raw is None:
        return ()
    if not isinstance(raw, list) or not all(isinstance(w, list) and w and
                                            all(isinstance(n, str) for n in w) for w in raw):
        raise reader.fail("stop", "a list of waves, each a non-empty list of node names", raw)
    listed = [n for wave in raw for n in wave]
    for name in listed:
        if name not in declared:
            raise reader.fail("stop", f"names of declared nodes (declared: {declared})", name)
        if listed.count(name) > 1:
            raise reader.fail("stop", f"each node in one wave only ({name!r} is in several)")
    missing = [n for n in declared if n not in listed]
    if missing:
        raise reader.fail("stop", f"every node in a wave (missing: {missing})")
    waves = (tuple(n for n in wave if n in started) for wave in raw)
    return tuple(w for w in waves if w)


def ros_launch_entities(desc: LaunchDescription) -> list[dict[str, Any]]:
    """The launch's processes as keyword arguments of launch_ros.actions.Node (a ROS node:
    package, executable, name, namespace, parameters = its params files then its overrides,
    remappings) or of launch.actions.ExecuteProcess (a bare command or a container: cmd), each
    with `kind` ("node", "lifecycle_node" for a node the launch configures and activates, or
    "process"),
    `required` and `additional_env`. Pure data, so that it is tested without launch_ros;
    launch/ccr.launch.py builds the actions from it."""
    out: list[dict[str, Any]] = []
    for node in desc.nodes:
        process = node.package is None or bool(node.members)  # a command or a container
        common = {"name": node.name if process else node.ros_name,
                  "output": "screen", "additional_env": dict(node.env),
                  "required": node.required}
        if process:
            out.append({"kind": "process", "cmd": list(node.argv), **common})
            continue
        parameters: list[Any] = list(node.params_files)
        if node.parameters:
            parameters.append(dict(node.parameters))
        # no namespace: None, so that an including launch file's PushRosNamespace applies
        kind = "lifecycle_node" if node.lifecycle else "node"
        out.append({"kind": kind, "package": node.package, "executable": node.executable,
                    "namespace": None if node.namespace == "/" else node.namespace,
                    "parameters": parameters,
                    "remappings": list(node.remaps), **common})
    return out
