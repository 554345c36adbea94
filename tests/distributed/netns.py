"""Hosts on one machine: Linux network namespaces joined by veth links to a switch.

Each host is a network namespace with its own loopback, its own address on 10.200.<k>.0/24
and one veth link (`eth0`) to a port of a Linux bridge in a further namespace (the switch).
Nothing of it touches the machine's own network namespace, so the DDS multicast that SUBNET
discovery sends stays among these hosts. A link cut is its switch port set down (`ip link set
DEV down`: the cable pulled; the host's own interface and routes stay as they were).

    with Network("ccrd", ["capture", "control", "bus"]) as net:
        proc = net.start("control", [...])        # a process on that host
        with net.inside("control"):               # this thread on that host (a RosPeer)
            ...
        net.cut("capture"); net.restore("capture")

Everything is removed at the end, also on failure: the processes each test started (their
process groups), any process still inside a namespace, then the namespaces (which takes their
links with them). Where namespaces cannot be made (no CAP_NET_ADMIN), `unavailable()` says why
in one line, for a skip.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from ros_helpers import NodeProcess, start_process

CLONE_NEWNET = 0x40000000
NETNS_DIR = Path("/var/run/netns")
#: the hosts' subnet (inside the namespaces only)
SUBNET = "10.200.{k}.0/24"
COMMAND_TIMEOUT = 10.0


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check,
                          timeout=COMMAND_TIMEOUT)


def unavailable() -> str | None:
    """Why network namespaces cannot be made here (None: they can), in one line."""
    if shutil.which("ip") is None:
        return "network namespaces: the ip command (iproute2) is not installed"
    probe = f"ccr_probe_{os.getpid()}"
    try:
        res = _ip("netns", "add", probe, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"network namespaces cannot be made here: {exc}"
    if res.returncode != 0:
        return ("network namespaces cannot be made here (needs CAP_NET_ADMIN): "
                + (res.stderr.strip().splitlines() or ["ip netns add failed"])[-1])
    _ip("netns", "del", probe, check=False)
    return None


class Network:
    """Hosts (network namespaces) on one switch; see the module docstring."""

    def __init__(self, prefix: str, hosts: Sequence[str], subnet: int = 0) -> None:
        self.prefix = f"{prefix}{os.getpid() % 100000}"
        self.hosts = list(hosts)
        self.switch = f"{self.prefix}_lan"
        self.subnet = subnet
        self.procs: list[NodeProcess] = []
        self._made: list[str] = []
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ set-up
    def namespace(self, host: str) -> str:
        return f"{self.prefix}_{host}"

    def address(self, host: str) -> str:
        return f"10.200.{self.subnet}.{self.hosts.index(host) + 1}"

    def port(self, host: str) -> str:
        """The switch's port of host's link (its name in the switch namespace)."""
        return f"p_{host}"[:15]

    def __enter__(self) -> Network:
        try:
            self._make()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _make(self) -> None:
        for ns in (self.switch, *map(self.namespace, self.hosts)):
            _ip("netns", "add", ns)
            self._made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.switch, "link", "set", "br0", "up")
        for host in self.hosts:
            ns, port = self.namespace(host), self.port(host)
            _ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port,
                "netns", self.switch)
            _ip("-n", self.switch, "link", "set", port, "master", "br0")
            _ip("-n", self.switch, "link", "set", port, "up")
            _ip("-n", ns, "addr", "add", f"{self.address(host)}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")

    # ------------------------------------------------------------------ use
    def argv(self, host: str, cmd: Sequence[str | os.PathLike[str]]) -> list[str]:
        return ["ip", "netns", "exec", self.namespace(host), *map(os.fspath, cmd)]

    def start(self, host: str, cmd: Sequence[str | os.PathLike[str]], name: str,
              **kwargs) -> NodeProcess:
        """A process on host (own process group, output in a file), removed at the end."""
        proc = start_process(self.argv(host, cmd), name=name, **kwargs)
        with self._lock:
            self.procs.append(proc)
        return proc

    @contextlib.contextmanager
    def inside(self, host: str) -> Iterator[None]:
        """The calling thread in host's namespace (the threads it starts meanwhile, DDS's,
        stay there), then back."""
        libc = ctypes.CDLL(None, use_errno=True)
        home = os.open(f"/proc/self/task/{threading.get_native_id()}/ns/net", os.O_RDONLY)
        target = os.open(NETNS_DIR / self.namespace(host), os.O_RDONLY)
        try:
            if libc.setns(target, CLONE_NEWNET) != 0:
                raise OSError(ctypes.get_errno(), f"setns into {self.namespace(host)}")
            try:
                yield
            finally:
                if libc.setns(home, CLONE_NEWNET) != 0:
                    raise OSError(ctypes.get_errno(), "setns back to the test's namespace")
        finally:
            os.close(target)
            os.close(home)

    def cut(self, host: str) -> float:
        """host's link down at the switch; the monotonic time it was done."""
        _ip("-n", self.switch, "link", "set", self.port(host), "down")
        return time.monotonic()

    def restore(self, host: str) -> float:
        _ip("-n", self.switch, "link", "set", self.port(host), "up")
        return time.monotonic()

    # ------------------------------------------------------------------ the end
    def close(self) -> None:
        for proc in reversed(self.procs):
            proc.kill(grace=5.0)
        for ns in self._made:
            res = _ip("netns", "pids", ns, check=False)
            for pid in (int(p) for p in res.stdout.split()):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        for ns in reversed(self._made):
            _ip("netns", "del", ns, check=False)
        self._made.clear()

    def leftovers(self) -> list[str]:
        """Namespaces of this network still there (none after close)."""
        res = _ip("netns", "list", check=False)
        return [line.split()[0] for line in res.stdout.splitlines()
                if line.startswith(self.prefix + "_")]
