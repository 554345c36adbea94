"""Runs the processes of a launch: start in order, prefix their output, stop them all cleanly.

Each process gets its own process group, so a signal to it reaches its children too and never
the launcher's terminal. Stopping goes in the reverse start order (the recorder, started first,
ends last and so loses nothing), or in the launch's stop waves (the processes of a wave at once,
each wave once the one before has exited: most of a process's stop is its interpreter's
teardown, which need not wait for another's): SIGINT, then SIGTERM after `grace`, then
SIGKILL. The launch ends when a required process exits, when the duration is over, or on
SIGINT/SIGTERM.

Lifecycle nodes (NodeSpec.lifecycle) are configured, then activated, through their lifecycle
services once every process is started (ccr_common.lifecycle_client, in a thread beside the
supervision); one that does not come up counts as failed and ends the launch.

A part of a graph split across hosts has peers: ready subscriptions and lifecycle nodes on the
other hosts (LaunchDescription.peer_subscriptions, peer_lifecycle). The same thread waits for
them between the configure and the activate of the local lifecycle nodes (so the driver turns
torque on only once the controller's host is there), saying what it still waits for;
`lifecycle_ready` is set once the local lifecycle nodes are active and every peer was seen.

Children start with SIGINT ignored and the stop signal is repeated until they exit, so a node
still importing when the launch ends (another one failed at start) stops cleanly once its
handler is in place rather than in a KeyboardInterrupt traceback.
"""

from __future__ import annotations

import contextlib
import math
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TextIO

from ccr_bringup.launch_file import NodeSpec
from ccr_common import topics

#: s a node with `wait_for` waits for its path before it is started regardless
WAIT_FOR_TIMEOUT = 30.0
#: s between repeats of a stop signal (a node still starting takes it once it can)
SIGNAL_REPEAT = 0.25
#: s between two looks for the peers on other hosts, and at most between two lines about them
PEER_POLL = 0.5
PEER_REPORT = 15.0


@dataclass
class Outcome:
    """How each process ended (return codes; negative: killed by that signal) and why."""

    returncodes: dict[str, int | None]
    reason: str
    failed: tuple[str, ...]  # processes that exited with an error before the stop was asked

    @property
    def ok(self) -> bool:
        return not self.failed


def command_line(argv: Sequence[str]) -> str:
    """One shell-quoted line (inline scripts keep their newlines as \\n)."""
    return shlex.join(argv).replace("\n", "\\n")


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Children start with SIGINT ignored (an ignored disposition survives exec): a stop that
    comes while a node is still importing is held off instead of ending it in a
    KeyboardInterrupt traceback. A node takes SIGINT once it installs its handler (ccr_common's
    run_node does, before anything is built), and stop_all repeats SIGINT until then."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _signal_until_exit(proc: subprocess.Popen[str], sig: signal.Signals,
                       wait: float | None) -> bool:
    """Send sig to proc's group and wait up to `wait` s (None: until it exits); True when
    proc is still running after that. SIGINT is repeated every SIGNAL_REPEAT s (a child
    ignores it until its handler is in place, and again once it is done with it); other
    signals are sent once (a process exiting with its default disposition back would die of
    a repeat)."""
    deadline = None if wait is None else time.monotonic() + wait
    sent = False
    while True:
        if not sent or sig == signal.SIGINT:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                return False
            sent = True
        step = SIGNAL_REPEAT if deadline is None else min(SIGNAL_REPEAT,
                                                          deadline - time.monotonic())
        try:
            proc.wait(timeout=None if deadline is None else max(step, 0.0))
            return False
        except subprocess.TimeoutExpired:
            if deadline is not None and time.monotonic() >= deadline:
                return True


#: s the lifecycle client's spinner is given to leave spin_once before its node is destroyed
SPINNER_STOP_TIMEOUT = 30.0


class Supervisor:
    """Starts NodeSpecs as child processes and supervises them until the launch ends."""

    def __init__(self, nodes: Sequence[NodeSpec], out: TextIO = sys.stdout,
                 env: Mapping[str, str] | None = None, grace: float = 5.0,
                 stop_waves: Sequence[Sequence[str]] = (),
                 peer_subscriptions: Sequence[tuple[str, str, str]] = (),
                 peer_lifecycle: Sequence[tuple[str, str]] = (), namespace: str = "/",
                 peers_timeout: float | None = None) -> None:
        self.nodes = list(nodes)
        names = [n.name for n in self.nodes]
        listed = [n for wave in stop_waves for n in wave]
        if stop_waves and sorted(listed) != sorted(names):
            raise ValueError(f"stop waves {[list(w) for w in stop_waves]} do not hold each "
                             f"process {names} once")
        #: the stop order: waves of names (default: one at a time, reverse start order)
        self.stop_waves = ([list(w) for w in stop_waves] if stop_waves
                           else [[n] for n in reversed(names)])
        self.out = out
        self.env = dict(os.environ if env is None else env)
        self.grace = grace
        self.procs: dict[str, subprocess.Popen[str]] = {}
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._reason = ""
        self.lifecycle_timeout = 30.0  # s per transition (the node's start-up included)
        #: set once every lifecycle node is active and every peer seen (at once: none)
        self.lifecycle_ready = threading.Event()
        self._lifecycle_failed: list[str] = []
        #: (topic, ROS node, host) subscriptions and (lifecycle node, host) on other hosts
        self.peer_subscriptions = tuple(peer_subscriptions)
        self.peer_lifecycle = tuple(peer_lifecycle)
        self.namespace = namespace
        self.peers_timeout = peers_timeout

    def log(self, name: str, line: str) -> None:
        with self._lock:
            self.out.write(f"[{name}] {line.rstrip()}\n")
            self.out.flush()

    def _pump(self, name: str, stream: TextIO) -> None:
        for line in stream:
            self.log(name, line)

    def start(self) -> None:
        width = max(len(n.name) for n in self.nodes)
        for spec in self.nodes:
            if spec.wait_for and not self._wait_for_path(spec):
                return
            env = {**self.env, "PYTHONUNBUFFERED": "1", **spec.env}
            with _sigint_ignored():
                proc = subprocess.Popen(spec.argv, env=env, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True, bufsize=1,
                                        start_new_session=True)
            self.procs[spec.name] = proc
            t = threading.Thread(target=self._pump, args=(spec.name.ljust(width), proc.stdout),
                                 daemon=True)
            t.start()
            self._threads.append(t)
            self.log("launch", f"started {spec.name} (pid {proc.pid}): {command_line(spec.argv)}")
        managed = [n for n in self.nodes if n.lifecycle]
        if not managed and not self.peer_subscriptions and not self.peer_lifecycle:
            self.lifecycle_ready.set()
            return
        t = threading.Thread(target=self._bring_up, args=(managed,), name="ccr_lifecycle",
                             daemon=True)
        t.start()
        self._threads.append(t)

    def _bring_up(self, managed: Sequence[NodeSpec]) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from ccr_common.lifecycle_client import BRING_UP, LifecycleClient, LifecycleError

        domain = self.env.get("ROS_DOMAIN_ID")
        context = rclpy.Context()
        # args: not the launcher's command line (its NAME:=VALUE would read as remaps)
        rclpy.init(args=["ccr-launch"], context=context,
                   **({"domain_id": int(domain)} if domain else {}))
        node = rclpy.create_node("ccr_launch_lifecycle", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        done = threading.Event()

        def spin() -> None:
            while not done.is_set() and context.ok():
                try:
                    executor.spin_once(timeout_sec=0.05)
                except Exception:  # noqa: BLE001 - the context went away
                    return

        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        client = LifecycleClient(node, cancelled=self._stop.is_set)
        try:
            for transition in BRING_UP:
                if transition == "activate" and not self._wait_for_peers(node, client):
                    return
                for spec in managed:
                    assert spec.lifecycle is not None
                    if transition == "configure":
                        self.log("launch", f"{spec.name}: configure, then activate "
                                           f"({spec.lifecycle}/change_state)")
                    try:
                        self._transition(client, spec.lifecycle, transition)
                    except LifecycleError as exc:
                        if self._stop.is_set():
                            return
                        self._lifecycle_failed.append(spec.name)
                        self.log("launch", str(exc))
                        self.request_stop(f"lifecycle node {spec.name} did not come up")
                        return
                    if transition == "activate":
                        self.log("launch", f"{spec.name}: active")
            self.lifecycle_ready.set()
        finally:
            client.close()
            done.set()
            # the node is destroyed only once the spinner is out of spin_once: destroying it
            # under a wait in progress can hang the process (a busy machine can keep the
            # spinner from its next check for seconds)
            spinner.join(timeout=SPINNER_STOP_TIMEOUT)
            if spinner.is_alive():
                self.log("launch", f"the lifecycle client's spinner did not stop within "
                                   f"{SPINNER_STOP_TIMEOUT:g} s; its node is left to exit")
            else:
                executor.shutdown(timeout_sec=1.0)
                node.destroy_node()
                rclpy.try_shutdown(context=context)

    def _transition(self, client: Any, name: str, transition: str) -> None:
        """One bring-up step of a lifecycle node (done already: nothing); LifecycleError."""
        from ccr_common.lifecycle_client import TRANSITIONS, LifecycleError

        state = client.state(name, self.lifecycle_timeout)
        sources, goal = TRANSITIONS[transition]
        if state == goal or (transition == "configure" and state == "active"):
            return
        if state not in sources:
            raise LifecycleError(f"{name} is {state!r}: cannot {transition} it")
        ok = client.change(name, transition, self.lifecycle_timeout)
        state = client.state(name, self.lifecycle_timeout)
        if not ok or state != goal:
            raise LifecycleError(f"{name}: {transition} failed (now {state!r}; the node's "
                                 "log says why)")

    def peers_missing(self, node: Any, client: Any) -> list[str]:
        """The peers on other hosts not seen yet, each as a phrase naming its host."""
        from ccr_common.lifecycle_client import LifecycleError

        out = []
        for topic, ros_node, host in self.peer_subscriptions:
            name = topics.resolve(topic, self.namespace)
            if not any(i.node_name == ros_node and i.node_namespace == self.namespace
                       for i in node.get_subscriptions_info_by_topic(name)):
                out.append(f"{ros_node} on {name} (host {host})")
        for lifecycle, host in self.peer_lifecycle:
            try:
                state = client.state(lifecycle, PEER_POLL)
            except LifecycleError:
                state = "not seen"
            if state != "active":
                out.append(f"{lifecycle} active (host {host}; {state})")
        return out

    def _wait_for_peers(self, node: Any, client: Any) -> bool:
        """Wait until every peer on another host is seen (bounded by peers_timeout, if any);
        False when the launch ends instead."""
        if not self.peer_subscriptions and not self.peer_lifecycle:
            return True
        from ccr_common.lifecycle_client import LifecycleError

        t0 = time.monotonic()
        said: tuple[list[str], float] = ([], -math.inf)
        while not self._stop.is_set():
            try:
                missing = self.peers_missing(node, client)
            except LifecycleError:  # cancelled: the launch is ending
                return False
            if not missing:
                self.log("launch", f"peers on other hosts seen after "
                                   f"{time.monotonic() - t0:.1f} s: "
                                   f"{len(self.peer_subscriptions)} subscription(s), "
                                   f"{len(self.peer_lifecycle)} lifecycle node(s)")
                return True
            now = time.monotonic()
            if missing != said[0] or now - said[1] >= PEER_REPORT:
                self.log("launch", f"waiting for peers on other hosts: {', '.join(missing)}")
                said = (missing, now)
            if self.peers_timeout is not None and now - t0 >= self.peers_timeout:
                self._lifecycle_failed.append("peers")
                self.request_stop(f"peers on other hosts not seen within "
                                  f"{self.peers_timeout:g} s: {', '.join(missing)}")
                return False
            self._stop.wait(PEER_POLL)
        return False

    def _wait_for_path(self, spec: NodeSpec) -> bool:
        """Wait until spec.wait_for exists (bounded); False when the launch must end instead
        (a stop was asked, or a required process already exited)."""
        deadline = time.monotonic() + WAIT_FOR_TIMEOUT
        required = {n.name for n in self.nodes if n.required}
        while not os.path.exists(spec.wait_for):
            dead = [n for n, p in self.procs.items() if n in required and p.poll() is not None]
            if dead or self._stop.is_set():
                self.log("launch", f"not starting {spec.name}: "
                         + (f"required process {dead[0]} exited" if dead else self._reason))
                return False
            if time.monotonic() >= deadline:
                self.log("launch", f"{spec.wait_for} still missing after {WAIT_FOR_TIMEOUT:g} "
                         f"s; starting {spec.name} anyway")
                return True
            time.sleep(0.05)
        return True

    def request_stop(self, reason: str) -> None:
        if not self._stop.is_set():
            self._reason = reason
            self._stop.set()

    def install_signal_handlers(self) -> None:
        def handler(signum: int, _frame: object) -> None:
            self.request_stop(f"{signal.Signals(signum).name} received")
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)

    def wait(self, duration: float | None = None,
             until: Callable[[], bool] | None = None, poll: float = 0.05) -> Outcome:
        """Supervise until a required process exits, `duration` s pass, `until()` is true or a
        stop is requested; then stop everything and report."""
        required = {n.name for n in self.nodes if n.required}
        failed: list[str] = []
        reported: set[str] = set()
        end = None if duration is None else time.monotonic() + duration
        while not self._stop.is_set():
            for name, proc in self.procs.items():
                rc = proc.poll()
                if rc is None or name in reported:
                    continue
                reported.add(name)
                self.log("launch", f"{name} exited with code {rc}")
                if rc != 0:
                    failed.append(name)
                if name in required:
                    self.request_stop(f"required process {name} exited ({rc})")
            if len(reported) == len(self.procs):
                self.request_stop("every process exited")
            if end is not None and time.monotonic() >= end:
                self.request_stop(f"duration {duration:g} s over")
            if until is not None and until():
                self.request_stop("done")
            self._stop.wait(poll)
        self.log("launch", f"stopping: {self._reason}")
        self.stop_all()
        return Outcome({n: p.returncode for n, p in self.procs.items()}, self._reason,
                       tuple(failed + [n for n in self._lifecycle_failed if n not in failed]))

    def stop_all(self) -> None:
        for wave in self.stop_waves:
            running = [n for n in wave
                       if (p := self.procs.get(n)) is not None and p.poll() is None]
            if len(running) == 1:
                self._stop_one(running[0])
                continue
            stoppers = [threading.Thread(target=self._stop_one, args=(n,), daemon=True)
                        for n in running]
            for t in stoppers:
                t.start()
            for t in stoppers:
                t.join()
        for t in self._threads:
            t.join(timeout=2.0)

    def _stop_one(self, name: str) -> None:
        """SIGINT, SIGTERM after `grace`, SIGKILL after another, until the process exits."""
        proc = self.procs[name]
        t0 = time.monotonic()
        for sig, wait in ((signal.SIGINT, self.grace), (signal.SIGTERM, self.grace),
                          (signal.SIGKILL, None)):
            if not _signal_until_exit(proc, sig, wait):
                break  # exited (or already gone)
            self.log("launch", f"{name} still running after {sig.name}")
        self.log("launch", f"{name} stopped in {time.monotonic() - t0:.2f} s "
                 f"(code {proc.returncode})")
