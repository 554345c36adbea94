"""``run_node``: the one ``main()`` of every CCR node (signals, executor, stop flag, exit codes).

``run_composed`` does the same for several nodes in one process (``ccr_container``): each node
is built with only its own ROS arguments, all spin on one executor, and what follows holds for
each of them (hooks in order, the clean-up of every node built).

SIGINT and SIGTERM only set a stop flag; the loop ends after the callback in progress. rclpy's
own handlers would shut the context down under a running callback (a publish or the wait set
then raises) and a KeyboardInterrupt raised inside a compiled model period or a scipy solve
surfaces as an unrelated error, not a clean stop.

The executor: rclpy's SingleThreadedExecutor, or its EventsExecutor where the environment
says ``CCR_EXECUTOR=events`` (a graph file sets it per node, e.g. the lockstep graph's sim and
controller, where it halves the per-period cost); a node may insist on one (``executor=``).
An unknown name is a configuration error (exit status 2).

A stop is still answered within ``STOP_GRACE`` s when the main thread is busy: while the node
is being built (numba compiling its kernels, a minute and more on a cold cache, inside which a
Python handler runs late and a flag is read only afterwards) or, for a node with nothing to
finish (no ``on_stop``/``on_close``), inside a long callback, a watcher thread ends the process
with status 0 once the grace has passed. It learns of the signal from the interpreter's
wake-up fd, written by the C-level handler at once, so it does not wait for the Python handler.
numba's cache survives this: it writes each entry to a temporary file renamed into place, and
an index entry whose data never arrived reads as a miss, so the next start compiles the rest.
A node with clean-up hooks (hardware, a bag file) is never cut short once built.

Before anything else the process takes the real-time scheduling its environment asks for
(ccr_common.scheduling: SCHED_FIFO priority, CPU affinity, locked memory, set by the launcher
from a graph file's ``rt_priority``, ``cpu_affinity`` and ``lock_memory``), so that the threads
rclpy.init and the DDS participant start inherit it; a refusal is one WARN line and the node
runs at normal priority.

Exit status: 0 after a stop or when the node's work is done; 2 for a bad configuration (a
ParameterError, or one of the node's ``config_errors`` while it is built), with one line
``<executable>: invalid parameters: parameter '<name>': ... (in <params file>)`` (or
``cannot start: ...``) on stderr; 1 when the node cannot start its hardware (``StartError``)
or fails while running (traceback printed).

A node may define these hooks (all optional), called by the runner in this order:

- ``on_start()``: after construction, before the first spin (skipped if stopped already);
- ``finished() -> bool``: true ends the loop (e.g. a replay that reached its end);
- ``run(ok) -> int``: a blocking body instead of the spin loop (``ok()`` is false once a stop
  was asked); the executor then spins in a background thread, so services still answer;
- ``on_stop(executor)``: after the loop, on a normal stop (e.g. drain, then close the file);
- ``on_close(signum)``: always last, signals ignored (e.g. torque off; ``signum`` is the
  stop signal or None).
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import rclpy
import yaml
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .params import ParameterError, flatten_parameters
from .scheduling import apply_from_environment

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_CONFIG = 2

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: environment variable naming the executor of every node run by run_node
EXECUTOR_ENV = "CCR_EXECUTOR"
#: single: rclpy's SingleThreadedExecutor; events: rclpy.experimental.EventsExecutor
EXECUTORS = ("single", "events")
DEFAULT_EXECUTOR = "single"


def executor_kind(environ: Mapping[str, str] | None = None) -> str:
    """The executor CCR_EXECUTOR names (default DEFAULT_EXECUTOR); ValueError naming the
    variable for anything else."""
    env = os.environ if environ is None else environ
    kind = env.get(EXECUTOR_ENV, "").strip() or DEFAULT_EXECUTOR
    if kind not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV}={kind!r}: expected one of {list(EXECUTORS)}")
    return kind


def make_executor(kind: str | None = None, context: Context | None = None) -> Executor:
    """A new executor of ``kind`` (default: executor_kind()) on ``context`` (default: rclpy's
    default context)."""
    kind = executor_kind() if kind is None else kind
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)

#: s a stop may take to end the loop by itself before a node that cannot finish cleanly yet
#: (being built, or in a long callback with nothing to clean up) is ended at once
STOP_GRACE = 0.5


class StartError(RuntimeError):
    """The node's hardware refused to start (no port, wrong device): exit status 1."""


class StopFlag:
    """Set by SIGINT/SIGTERM; remembers which signal came first."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum: int | None = None

    def __call__(self, signum: int, _frame: object = None) -> None:
        if self.signum is None:
            self.signum = signum
        self.event.set()

    def is_set(self) -> bool:
        return self.event.is_set()


class _StopWatch:
    """Ends the process ``grace`` s after a stop signal unless the runner reached its clean-up
    or ``may_exit`` is false (a built node with clean-up hooks)."""

    def __init__(self, executable: str, grace: float) -> None:
        self.executable = executable
        self.grace = grace
        self.may_exit = True
        self.closing = threading.Event()
        self._read, self._write = os.pipe()
        os.set_blocking(self._write, False)  # the C handler must never block on it
        self._previous_fd = signal.set_wakeup_fd(self._write, warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._watch, name="ccr_stop_watch", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        # the read end stays open until close() has taken the wakeup fd back: a signal written
        # to a pipe without a reader fails in the C handler (BrokenPipeError, printed)
        try:
            stopping = False
            while True:
                data = os.read(self._read, 64)  # blocks without the GIL
                if not data:  # close(): the write end is gone
                    return
                if stopping or not any(b in _STOP_SIGNALS for b in data):
                    continue
                stopping = True
                if self.closing.wait(self.grace) or not self.may_exit:
                    continue  # the runner's own clean-up ends the process
                # os.write, not print: the main thread may hold sys.stderr's lock
                os.write(2, f"{self.executable}: stop signal not honoured within "
                            f"{self.grace:g} s (the node is still starting or in a callback); "
                            "exiting now\n".encode())
                os._exit(EXIT_OK)
        finally:
            os.close(self._read)

    def close(self) -> None:
        signal.set_wakeup_fd(self._previous_fd)  # first: no signal is written here any more
        self.closing.set()
        os.close(self._write)
        self._thread.join(timeout=1.0)


def _say(executable: str, text: str) -> None:
    print(f"{executable}: {text}", file=sys.stderr, flush=True)


def parameter_source(args: Sequence[str], key: str) -> str:
    """" (in <file>)" or " (given with -p)" for where the node's ROS arguments set ``key``
    (the last setting wins, as in rcl); "" when none of them does (a derived check)."""
    source = ""
    it = iter(range(len(args)))
    for i in it:
        a = args[i]
        if a == "--params-file" and i + 1 < len(args):
            path = args[i + 1]
            if _file_sets(path, key):
                source = f" (in {path})"
            next(it, None)
        elif a == "-p" and i + 1 < len(args):
            if args[i + 1].partition(":=")[0] == key:
                source = " (given with -p)"
            next(it, None)
    return source


def _file_sets(path: str, key: str) -> bool:
    """Does any node section of the ROS params file at ``path`` set ``key``?"""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        return False
    if not isinstance(data, dict):
        return False
    for section in data.values():
        params = section.get("ros__parameters") if isinstance(section, dict) else None
        if isinstance(params, dict) and key in flatten_parameters(params):
            return True
    return False


@dataclass(frozen=True)
class NodeProgram:
    """How one executable builds and runs its node: its ``main()`` and ``ccr_container`` (which
    runs several nodes in one process) both start it from here.

    ``make_node`` takes rclpy's Node keyword options (the container gives each node its own
    ``cli_args``); ``config_errors`` and ``executor`` as in run_node.
    """

    executable: str
    make_node: Callable[..., Node]
    config_errors: tuple[type[BaseException], ...] = ()
    executor: str | None = None

    def main(self, argv: Sequence[str] | None = None) -> int:
        """The executable's main(): run_node with this program's settings."""
        return run_node(self.executable, self.make_node, argv,
                        config_errors=self.config_errors, executor=self.executor)


@dataclass(frozen=True)
class _Member:
    """One node of a process: who it is in messages, how it is built, its ROS arguments."""

    label: str
    make: Callable[[], Node]
    config_errors: tuple[type[BaseException], ...]
    args: Sequence[str]


def run_node(executable: str, make_node: Callable[[], Node],
             argv: Sequence[str] | None = None, *,
             config_errors: tuple[type[BaseException], ...] = (),
             spin_period: float = 0.1, executor: str | None = None) -> int:
    """Run the node ``make_node()`` builds until a stop; returns the exit status.

    ``argv``: the arguments after the program name (default: sys.argv's). ``config_errors``:
    the node's own exception types (besides ParameterError) that mean a bad configuration
    while it is built (a malformed system file, a missing bag): exit status 2. ``executor``:
    a kind of EXECUTORS this node always runs on, whatever CCR_EXECUTOR says.
    """
    args = list(sys.argv) if argv is None else [executable, *argv]
    return _run(executable, args, [_Member(executable, make_node, config_errors, args)],
                executor, spin_period)


def run_composed(executable: str, programs: Sequence[tuple[NodeProgram, Sequence[str]]],
                 *, spin_period: float = 0.1) -> int:
    """Run several nodes in this process on one executor until a stop (``ccr_container``).

    Each program's node gets only its own ROS arguments (``--ros-args ...``: params files,
    ``-p``, remaps), not the process's, so each is configured as if it ran alone; they are
    built, started and stopped in the given order and closed in the reverse one. Exit status
    as run_node's; a bad configuration of any node ends them all (status 2, the message names
    that node's executable).
    """
    fixed = sorted({p.executor for p, _ in programs if p.executor is not None})
    if len(fixed) > 1:
        _say(executable, f"cannot start: the nodes insist on different executors {fixed}")
        return EXIT_CONFIG
    members = [_Member(p.executable,
                       functools.partial(p.make_node, cli_args=list(args),
                                         use_global_arguments=False),
                       p.config_errors, [p.executable, *args])
               for p, args in programs]
    return _run(executable, [executable], members, fixed[0] if fixed else None, spin_period)


def _run(executable: str, init_args: list[str], members: Sequence[_Member],
         executor: str | None, spin_period: float) -> int:
    """The body of run_node and run_composed: ``members``' nodes on one executor."""
    # first: the threads started from here on (the stop watch, DDS's) inherit the policy
    if not apply_from_environment(executable):
        return EXIT_CONFIG
    try:
        kind = executor_kind() if executor is None else executor_kind({EXECUTOR_ENV: executor})
    except ValueError as exc:
        _say(executable, f"cannot start: {exc}")
        return EXIT_CONFIG
    stop = StopFlag()
    previous = {s: signal.signal(s, stop) for s in _STOP_SIGNALS}
    watch = _StopWatch(executable, STOP_GRACE)
    rclpy.init(args=init_args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    spinner: Executor | None = None
    code = EXIT_OK

    def ok() -> bool:
        return not stop.is_set() and rclpy.ok()

    try:
        for m in members:
            if stop.is_set():
                break
            try:
                nodes.append(m.make())
            except ParameterError as exc:
                _say(m.label, f"invalid parameters: {exc}{parameter_source(m.args, exc.key)}")
                return EXIT_CONFIG
            except m.config_errors as exc:
                _say(m.label, f"cannot start: {exc}")
                return EXIT_CONFIG
            # built: a node that holds something to release (hardware, a file) must run its
            # hooks, also while the next node of a container is still being built
            if hasattr(nodes[-1], "on_stop") or hasattr(nodes[-1], "on_close"):
                watch.may_exit = False
        bodies = [n for n in nodes if hasattr(n, "run")]
        if len(bodies) > 1:
            _say(executable, "cannot start: more than one node has a blocking run() body")
            return EXIT_CONFIG
        if not stop.is_set():
            for n in nodes:
                if hasattr(n, "on_start"):
                    n.on_start()
        spinner = make_executor(kind)
        for n in nodes:
            spinner.add_node(n)
        if bodies:
            code = _run_body(bodies[0], spinner, ok)
        else:
            finished = [f for n in nodes if (f := getattr(n, "finished", None)) is not None]
            while ok() and not any(f() for f in finished):
                spinner.spin_once(timeout_sec=spin_period)
        for n in nodes:
            if hasattr(n, "on_stop") and rclpy.ok():
                n.on_stop(spinner)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartError as exc:
        _say(executable, f"refusing to start: {exc}")
        code = EXIT_FAILURE
    except BaseException:  # noqa: BLE001 - the hooks below must run whatever happened
        traceback.print_exc()
        code = EXIT_FAILURE
    finally:
        watch.closing.set()
        for s in _STOP_SIGNALS:  # a second signal must not interrupt the clean-up
            signal.signal(s, signal.SIG_IGN)
        for n in reversed(nodes):
            if hasattr(n, "on_close"):
                try:
                    n.on_close(stop.signum)
                except Exception:  # noqa: BLE001 - still close the others and shut ROS down
                    traceback.print_exc()
                    code = code or EXIT_FAILURE
        if spinner is not None:
            with contextlib.suppress(Exception):
                spinner.shutdown(timeout_sec=1.0)
        for n in reversed(nodes):
            with contextlib.suppress(Exception):
                n.destroy_node()
        rclpy.try_shutdown()
        watch.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code


def _run_body(node: Node, executor: Executor, ok: Callable[[], bool]) -> int:
    """node.run(ok) in this thread while the executor spins in another."""
    done = threading.Event()

    def spin() -> None:
        while not done.is_set() and rclpy.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - context going away at shutdown
                if done.is_set() or not rclpy.ok():
                    return
                raise

    spinner = threading.Thread(target=spin, name="ccr_spin", daemon=True)
    spinner.start()
    try:
        return int(node.run(ok))
    finally:
        done.set()
        spinner.join(timeout=2.0)
