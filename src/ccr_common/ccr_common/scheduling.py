"""Real-time scheduling of a node's process: SCHED_FIFO priority, CPU affinity, locked memory.

A graph file asks for them per node (``rt_priority: 50``, ``cpu_affinity: [1]``,
``lock_memory: true``); the launcher hands them to the process in three environment variables
(RT_PRIORITY_ENV, CPU_AFFINITY_ENV, LOCK_MEMORY_ENV), which reach a process the same way
whether ccr-launch, launch_ros or a container engine starts it. ``apply_from_environment`` runs
first thing in the node's process (ccr_common.runner, before rclpy.init), so the threads that
the DDS participant creates later inherit the policy and the affinity; the threads that exist
already (OpenBLAS's pool, started by numpy's import) are moved too, as ``chrt -a`` would.

Where the system refuses (no CAP_SYS_NICE and an rtprio limit of 0, a memlock limit too small,
a CPU the machine does not have), the node says so in one WARN line with what would allow it,
and runs on with what it had: normal priority, every CPU, memory unlocked. Where everything
was allowed, one INFO line says what the process got.

Priority 50 is the one ros2_control's controller manager asks for. SCHED_FIFO never yields a
core to a process of lower priority while it has work: a real-time process must block (with a
timeout) or sleep, never spin; Linux's RT throttling (kernel.sched_rt_runtime_us, 95 % by
default) is the last guard, and some kernels run without it (runtime = period).
"""

from __future__ import annotations

import ctypes
import errno
import os
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

#: SCHED_FIFO priority of the process (1..99); unset or 0: not asked
RT_PRIORITY_ENV = "CCR_RT_PRIORITY"
#: comma-separated CPU numbers the process is kept on (e.g. "1" or "2,3"); unset: not asked
CPU_AFFINITY_ENV = "CCR_CPU_AFFINITY"
#: 1: mlockall(MCL_CURRENT | MCL_FUTURE), so no page of the process is ever swapped out
LOCK_MEMORY_ENV = "CCR_LOCK_MEMORY"
SCHEDULING_ENV = (RT_PRIORITY_ENV, CPU_AFFINITY_ENV, LOCK_MEMORY_ENV)

#: SCHED_FIFO's priorities on Linux (os.sched_get_priority_min/max(SCHED_FIFO))
PRIORITY_RANGE = (1, 99)
_MCL_CURRENT, _MCL_FUTURE = 1, 2
_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off", ""}

#: how a lab allows what was refused (docs/hardware.md, "Preparing a lab PC")
HOW_TO_ALLOW_PRIORITY = ("allow it with an rtprio limit for the user's group in "
                         "/etc/security/limits.conf (e.g. '@realtime - rtprio 99', then log in "
                         "again) or with 'setcap cap_sys_nice+ep' on the Python interpreter")
HOW_TO_ALLOW_MEMLOCK = ("allow it with a memlock limit in /etc/security/limits.conf "
                        "(e.g. '@realtime - memlock unlimited', then log in again)")


def parse_priority(value: Any) -> int:
    """A SCHED_FIFO priority: an integer 1..99, or 0 (none asked); from YAML or text."""
    if isinstance(value, bool):
        raise ValueError(f"an integer priority {PRIORITY_RANGE[0]}..{PRIORITY_RANGE[1]} "
                         f"(0: none), got {value!r}")
    if isinstance(value, str):
        text = value.strip()
        if text == "":
            return 0
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f"an integer priority {PRIORITY_RANGE[0]}..{PRIORITY_RANGE[1]} "
                             f"(0: none), got {value!r}") from None
    if not isinstance(value, int) or not (value == 0 or
                                          PRIORITY_RANGE[0] <= value <= PRIORITY_RANGE[1]):
        raise ValueError(f"an integer priority {PRIORITY_RANGE[0]}..{PRIORITY_RANGE[1]} "
                         f"(0: none), got {value!r}")
    return value


def parse_cpus(value: Any) -> tuple[int, ...]:
    """CPU numbers: a list of non-negative integers, one integer, or their text ("[1, 2]",
    "1,2", "1"); None, "" or [] is none asked."""
    if value is None:
        return ()
    if isinstance(value, str):
        text = value.strip().strip("[]")
        try:
            value = [int(p) for p in text.split(",") if p.strip()]
        except ValueError:
            raise ValueError(f"a list of CPU numbers (e.g. [1] or [2, 3]), got {value!r}") \
                from None
    elif isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple)) or not all(
            isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in value):
        raise ValueError(f"a list of CPU numbers (e.g. [1] or [2, 3]), got {value!r}")
    if len(set(value)) != len(value):
        raise ValueError(f"a list of distinct CPU numbers, got {value!r}")
    return tuple(sorted(value))


def parse_flag(value: Any) -> bool:
    """true/false (also 1/0, yes/no, on/off)."""
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise ValueError(f"true or false, got {value!r}")


@dataclass(frozen=True)
class SchedulingRequest:
    """What a process asks for: a SCHED_FIFO priority (0: none), CPUs (empty: any), mlockall."""

    priority: int = 0
    cpus: tuple[int, ...] = ()
    lock_memory: bool = False

    def __bool__(self) -> bool:
        return bool(self.priority or self.cpus or self.lock_memory)

    def environment(self) -> dict[str, str]:
        """The variables that carry this request to a process (only those asked for)."""
        out: dict[str, str] = {}
        if self.priority:
            out[RT_PRIORITY_ENV] = str(self.priority)
        if self.cpus:
            out[CPU_AFFINITY_ENV] = ",".join(str(c) for c in self.cpus)
        if self.lock_memory:
            out[LOCK_MEMORY_ENV] = "1"
        return out

    def describe(self) -> str:
        """e.g. 'SCHED_FIFO 50, CPUs [1], memory locked' ('' when nothing is asked)."""
        parts = ([f"SCHED_FIFO {self.priority}"] if self.priority else []) + (
            [f"CPUs {list(self.cpus)}"] if self.cpus else []) + (
            ["memory locked"] if self.lock_memory else [])
        return ", ".join(parts)


def request_from_environment(environ: Mapping[str, str] | None = None) -> SchedulingRequest:
    """The request the launcher put in the environment; ValueError naming the variable."""
    env = os.environ if environ is None else environ
    parsed: list[Any] = []
    for name, parse in ((RT_PRIORITY_ENV, parse_priority), (CPU_AFFINITY_ENV, parse_cpus),
                        (LOCK_MEMORY_ENV, parse_flag)):
        try:
            parsed.append(parse(env.get(name, "")))
        except ValueError as exc:
            raise ValueError(f"{name}={env.get(name)!r}: expected {exc}") from None
    return SchedulingRequest(*parsed)


def _threads() -> list[int]:
    """The ids of this process's threads (the calling one first)."""
    me = threading.get_native_id()
    try:
        others = sorted(int(t) for t in os.listdir("/proc/self/task") if int(t) != me)
    except OSError:
        others = []
    return [me, *others]


def _mlockall() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err))


@dataclass
class SystemCalls:
    """The calls that apply a request (replaced in a unit test of the refusals)."""

    setscheduler: Callable[[int, int, Any], None] = os.sched_setscheduler
    setaffinity: Callable[[int, Sequence[int]], None] = os.sched_setaffinity
    getaffinity: Callable[[int], set[int]] = os.sched_getaffinity
    mlockall: Callable[[], None] = _mlockall
    threads: Callable[[], list[int]] = _threads


def apply(request: SchedulingRequest, calls: SystemCalls | None = None) -> list[tuple[str, str]]:
    """Apply ``request`` to every thread of this process as far as the system allows; the
    lines to print, as (level, text): one INFO when all was granted, else one WARN per refused
    part (each saying how to allow it). Nothing is raised: a refusal leaves that part as it was.
    """
    sys_calls = calls or SystemCalls()
    if not request:
        return []
    granted: list[str] = []
    warnings: list[str] = []
    tids = sys_calls.threads()
    if request.cpus:
        available = set(sys_calls.getaffinity(0))
        missing = [c for c in request.cpus if c not in available]
        if missing:
            warnings.append(f"CPU affinity {list(request.cpus)} refused: CPU(s) {missing} not "
                            f"available to this process (it may use {sorted(available)}); "
                            "running on every CPU it had")
        else:
            try:
                for tid in tids:
                    _ignore_gone(sys_calls.setaffinity, tid, request.cpus)
                granted.append(f"CPUs {list(request.cpus)}")
            except OSError as exc:
                warnings.append(f"CPU affinity {list(request.cpus)} refused ({exc.strerror}); "
                                "running on every CPU it had")
    if request.priority:
        param = os.sched_param(request.priority)
        try:
            for tid in tids:
                _ignore_gone(sys_calls.setscheduler, tid, os.SCHED_FIFO, param)
            granted.append(f"SCHED_FIFO priority {request.priority}")
        except OSError as exc:
            _restore_normal(sys_calls, tids)
            warnings.append(f"real-time priority {request.priority} (SCHED_FIFO) refused "
                            f"({exc.strerror}): running at normal priority; "
                            + HOW_TO_ALLOW_PRIORITY)
    if request.lock_memory:
        try:
            sys_calls.mlockall()
            granted.append("memory locked (mlockall)")
        except OSError as exc:
            warnings.append(f"memory lock refused ({exc.strerror}): its pages may be swapped "
                            "out; " + HOW_TO_ALLOW_MEMLOCK)
    if warnings:
        return [("WARN", w) for w in warnings]
    return [("INFO", "real-time scheduling: " + ", ".join(granted) + f" ({len(tids)} "
                     "thread(s) so far; those it starts inherit it)")]


def _ignore_gone(call: Callable[..., None], tid: int, *args: Any) -> None:
    """call(tid, ...), where a thread that ended meanwhile (ESRCH) is no refusal."""
    try:
        call(tid, *args)
    except OSError as exc:
        if exc.errno != errno.ESRCH:
            raise


def _restore_normal(calls: SystemCalls, tids: Sequence[int]) -> None:
    """Threads moved before the refusal go back to SCHED_OTHER: all or none run real-time."""
    for tid in tids:
        try:
            calls.setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


def apply_from_environment(executable: str, environ: Mapping[str, str] | None = None,
                           say: Callable[[str], None] | None = None) -> bool:
    """The node process's first step: apply what the environment asks; one line per outcome
    on stderr (``<executable>: [WARN] ...``). False when a variable is malformed (said too)."""
    def out(text: str) -> None:
        if say is not None:
            say(text)
        else:
            print(text, file=sys.stderr, flush=True)

    try:
        request = request_from_environment(environ)
    except ValueError as exc:
        out(f"{executable}: cannot start: {exc}")
        return False
    for level, text in apply(request):
        out(f"{executable}: [{level}] {text}")
    return True
