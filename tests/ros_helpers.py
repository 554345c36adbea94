"""Helpers for tests that run ROS 2 nodes as separate processes.

Rules they implement (docs/development.md): every test run gets its own ROS_DOMAIN_ID and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so parallel runs and leftovers never
cross-talk; every node runs in its own process group (start_new_session=True); every
wait is bounded; teardown kills the whole group.

Use from any test folder (tests/ is on pytest's path):

    from ros_helpers import NodeProcess, RosPeer, console_script, start_process, wait_until

or through the ``spawn`` fixture of the root conftest.py, which also cleans up. ``RosPeer``
is the in-process side of a node test (recording subscriptions, publishers, service calls).
"""

from __future__ import annotations

import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]

# FastDDS maps a domain to UDP ports 7400 + 250 * id + offsets, so ids above 232 do not fit
# in 16 bits. Ids 102..214 put those ports inside Linux's ephemeral range
# (32768..60999), where they can collide with any client socket; stay outside it.
# 0 (everyone's default) is left out too.
DOMAIN_ID_RANGES: tuple[range, ...] = (range(1, 102), range(215, 233))


def pick_domain_id(rng: random.Random | None = None) -> int:
    """A random ROS domain id from the ranges that are safe for FastDDS on Linux."""
    ids = [i for r in DOMAIN_ID_RANGES for i in r]
    return (rng or random.SystemRandom()).choice(ids)


def venv_bin() -> Path:
    """The bin/ folder of the interpreter running the tests (the project's .venv)."""
    return Path(sys.executable).parent


def console_script(name: str) -> Path:
    """Path of an installed console script; fails the test clearly when it is missing."""
    path = venv_bin() / name
    if not path.exists():
        raise FileNotFoundError(f"console script {name!r} not installed at {path} (make setup)")
    return path


def node_command(name: str, module: str) -> list[str]:
    """The command of an executable: its console script (this venv's, else one on PATH, as
    on a colcon install), else ``python -m module`` (a package not installed yet)."""
    path = venv_bin() / name
    if path.exists():
        return [str(path)]
    found = shutil.which(name)
    return [found] if found else [sys.executable, "-m", module]


def params_file(path: Path, params: Mapping[str, Any], node: str = "/**") -> Path:
    """A ROS 2 params file at path setting ``params`` for ``node`` (``/**``: any node, in any
    namespace, as a launch file passes them); the path."""
    import yaml

    path.write_text(yaml.safe_dump({node: {"ros__parameters": dict(params)}}))
    return path


def ros_env(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for a child node: this run's domain, localhost discovery, unbuffered."""
    env = dict(os.environ)
    if "ROS_DOMAIN_ID" not in env:
        raise RuntimeError("ROS_DOMAIN_ID not set: the root conftest.py sets it per run")
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    if extra:
        env.update(extra)
    return env


def wait_until(
    predicate: Callable[[], bool], timeout: float, interval: float = 0.05, what: str = ""
) -> None:
    """Poll ``predicate`` until it is true; raise TimeoutError after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return
        if time.monotonic() >= deadline:
            raise TimeoutError(f"timed out after {timeout:.1f} s waiting for {what or predicate}")
        time.sleep(interval)


def group_alive(pgid: int) -> bool:
    """True while any process of process group ``pgid`` exists (zombies included)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class NodeProcess:
    """A child process in its own session/process group, with its output in a file.

    Output goes to a file rather than a pipe so a chatty node can never block on a full
    pipe while the test is waiting for something else.
    """

    def __init__(
        self,
        cmd: Sequence[str | os.PathLike[str]],
        *,
        env: Mapping[str, str] | None = None,
        cwd: str | os.PathLike[str] | None = None,
        name: str | None = None,
    ) -> None:
        self.cmd = [os.fspath(c) for c in cmd]
        self.name = name or Path(self.cmd[0]).name
        self._log = tempfile.NamedTemporaryFile(  # closed in kill()
            prefix=f"ccr-{self.name}-", suffix=".log", delete=False
        )
        self.log_path = Path(self._log.name)
        self.popen = subprocess.Popen(
            self.cmd,
            env=dict(env) if env is not None else ros_env(),
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.pgid = self.popen.pid  # leader of its new session and group

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def output(self) -> str:
        """Everything the process has written so far (stdout and stderr)."""
        return self.log_path.read_text(errors="replace")

    def wait_for_output(self, pattern: str, timeout: float) -> re.Match[str]:
        """Wait until ``pattern`` (a regex) appears in the output; fail if the process dies."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while True:
            m = rx.search(self.output())
            if m:
                return m
            if self.popen.poll() is not None:
                m = rx.search(self.output())
                if m:
                    return m
                raise RuntimeError(
                    f"{self.name} exited ({self.popen.returncode}) before printing "
                    f"{pattern!r}; output:\n{self.output()[-4000:]}"
                )
            if time.monotonic() >= deadline:
                raise TimeoutError(
                    f"{self.name}: {pattern!r} not seen within {timeout:.1f} s; "
                    f"output:\n{self.output()[-4000:]}"
                )
            time.sleep(0.05)

    def wait(self, timeout: float) -> int:
        """Wait for the process to exit by itself; TimeoutError (process left running)."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired as exc:
            raise TimeoutError(
                f"{self.name} still running after {timeout:.1f} s; output:\n"
                f"{self.output()[-4000:]}"
            ) from exc

    def send_signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.pgid, sig)
        except ProcessLookupError:
            pass

    def kill(self, grace: float = 3.0) -> int | None:
        """Stop the whole group: SIGINT (ROS shutdown), then SIGTERM, then SIGKILL.

        Returns the leader's exit code. Bounded: at most about 2 * grace + 2 seconds.
        """
        for sig, wait_s in ((signal.SIGINT, grace), (signal.SIGTERM, grace), (signal.SIGKILL, 2.0)):
            if not group_alive(self.pgid) and self.popen.poll() is not None:
                break
            self.send_signal_group(sig)
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline:
                if self.popen.poll() is not None and not group_alive(self.pgid):
                    break
                time.sleep(0.02)
        try:
            self.popen.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            pass
        self._log.close()
        return self.popen.returncode

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.kill()


def start_process(
    cmd: Sequence[str | os.PathLike[str]],
    *,
    env: Mapping[str, str] | None = None,
    extra_env: Mapping[str, str] | None = None,
    cwd: str | os.PathLike[str] | None = None,
    name: str | None = None,
) -> NodeProcess:
    """Start ``cmd`` in its own process group with this run's ROS environment."""
    if env is None:
        env = ros_env(extra_env)
    elif extra_env:
        env = {**env, **extra_env}
    return NodeProcess(cmd, env=env, cwd=cwd, name=name)


def python_script(path: str | os.PathLike[str], *args: str) -> list[str]:
    """Command line that runs a Python file with the test interpreter (the venv's)."""
    return [sys.executable, os.fspath(path), *args]


class RosPeer:
    """An rclpy participant in the test process, talking to nodes that run as subprocesses.

    It has its own context, spun by a background thread, so the test body stays free to
    wait; it records subscriptions under a lock (by key), makes publishers and calls
    services. Every wait is bounded. rclpy is imported lazily so that importing this
    module costs nothing for tests that never touch ROS.

    ``record_depth`` / ``publisher_depth`` are the default history depths, ``spin_period``
    the executor's wait per turn. With ``receive_times`` each recorded entry is a
    ``(time.monotonic(), msg)`` tuple instead of the bare message.
    """

    def __init__(self, name: str = "ccr_test_peer", *, record_depth: int = 100,
                 publisher_depth: int = 10, spin_period: float = 0.05,
                 receive_times: bool = False) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self._rclpy = rclpy
        self.record_depth = record_depth
        self.publisher_depth = publisher_depth
        self.spin_period = spin_period
        self.receive_times = receive_times
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.messages: dict[str, list[Any]] = {}
        self._subs: dict[str, list[Any]] = {}
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=self.spin_period)
            except Exception:  # noqa: BLE001 - context shut down under us at teardown
                if self._stop:
                    return
                raise

    @staticmethod
    def qos(reliable: bool = True, depth: int = 10) -> Any:
        """A keep-last profile, reliable or best effort."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        return QoSProfile(depth=depth, reliability=(ReliabilityPolicy.RELIABLE if reliable
                                                    else ReliabilityPolicy.BEST_EFFORT))

    def record(self, msg_type: Any, topic: str, key: str | None = None,
               callback: Callable[[Any], None] | None = None, depth: int | None = None,
               reliable: bool = True) -> str:
        """Subscribe to ``topic`` and keep what arrives under ``key`` (default: the topic).

        ``callback`` (if any) also gets each message, outside the lock. Returns the key.
        """
        key = key or topic
        self.messages.setdefault(key, [])

        def on_msg(msg: Any) -> None:
            with self.lock:
                self.messages[key].append((time.monotonic(), msg) if self.receive_times
                                          else msg)
            if callback is not None:
                callback(msg)

        sub = self.node.create_subscription(
            msg_type, topic, on_msg,
            self.qos(reliable, self.record_depth if depth is None else depth))
        self._subs.setdefault(key, []).append(sub)
        return key

    def forget(self, key: str) -> None:
        """Stop recording ``key`` (its subscriptions go away, its messages stay)."""
        for sub in self._subs.pop(key, []):
            self.node.destroy_subscription(sub)

    def got(self, key: str) -> list[Any]:
        """A copy of what ``key`` recorded so far."""
        with self.lock:
            return list(self.messages.get(key, []))

    def newest_status(self, prefix: str, key: str = "/diagnostics") -> dict[str, str]:
        """Key-values of the newest DiagnosticStatus whose name starts with ``prefix`` among
        the DiagnosticArrays ``key`` recorded ({} before the first)."""
        for _, msg in reversed(self.got(key)):
            for st in msg.status:
                if st.name.startswith(prefix):
                    return {kv.key: kv.value for kv in st.values}
        return {}

    def clear(self, key: str) -> None:
        with self.lock:
            self.messages[key] = []

    def publisher(self, msg_type: Any, topic: str, depth: int | None = None,
                  reliable: bool = True) -> Any:
        return self.node.create_publisher(
            msg_type, topic,
            self.qos(reliable, self.publisher_depth if depth is None else depth))

    @staticmethod
    def wait_for(predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Poll ``predicate`` until true; TimeoutError after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
            time.sleep(0.02)

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 20.0) -> Any:
        """Call service ``name`` and return its response (each step bounded by ``timeout``)."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"service {name} not available within {timeout} s")
            future = client.call_async(request)
            deadline = time.monotonic() + timeout
            while not future.done():
                if time.monotonic() > deadline:
                    raise TimeoutError(f"service {name} did not answer within {timeout} s")
                time.sleep(0.01)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
