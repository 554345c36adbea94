"""ccr_common.scheduling: the request's variables, and apply() where the system grants or
refuses each part (the system calls replaced by ones that fail as Linux fails them)."""

from __future__ import annotations

import errno
import os

import pytest

from ccr_common.scheduling import (
    CPU_AFFINITY_ENV,
    LOCK_MEMORY_ENV,
    RT_PRIORITY_ENV,
    SchedulingRequest,
    SystemCalls,
    apply,
    apply_from_environment,
    request_from_environment,
)


class Recorder:
    """System calls that record what was asked and fail where told to."""

    def __init__(self, refuse: set[str] = frozenset(), fail_after: int = 0) -> None:
        self.refuse = refuse
        self.fail_after = fail_after  # threads moved before the priority is refused
        self.policies: dict[int, int] = {}
        self.cpus: dict[int, tuple[int, ...]] = {}
        self.locked = False

    def calls(self) -> SystemCalls:
        def setscheduler(tid: int, policy: int, _param: object) -> None:
            if ("priority" in self.refuse and policy == os.SCHED_FIFO
                    and len(self.policies) >= self.fail_after):
                raise PermissionError(errno.EPERM, os.strerror(errno.EPERM))
            self.policies[tid] = policy

        def setaffinity(tid: int, cpus) -> None:
            if "affinity" in self.refuse:
                raise OSError(errno.EINVAL, os.strerror(errno.EINVAL))
            self.cpus[tid] = tuple(cpus)

        def mlockall() -> None:
            if "memlock" in self.refuse:
                raise OSError(errno.ENOMEM, os.strerror(errno.ENOMEM))
            self.locked = True

        return SystemCalls(setscheduler=setscheduler, setaffinity=setaffinity,
                           getaffinity=lambda _pid: {0, 1, 2, 3}, mlockall=mlockall,
                           threads=lambda: [100, 101, 102])


def test_the_request_travels_in_three_variables() -> None:
    req = SchedulingRequest(priority=50, cpus=(1, 2), lock_memory=True)
    env = req.environment()
    assert env == {RT_PRIORITY_ENV: "50", CPU_AFFINITY_ENV: "1,2", LOCK_MEMORY_ENV: "1"}
    assert request_from_environment(env) == req
    assert request_from_environment({}) == SchedulingRequest() and not SchedulingRequest()
    with pytest.raises(ValueError, match=f"{RT_PRIORITY_ENV}='100': expected an integer"):
        request_from_environment({RT_PRIORITY_ENV: "100"})
    with pytest.raises(ValueError, match=f"{CPU_AFFINITY_ENV}='x': expected a list of CPU"):
        request_from_environment({CPU_AFFINITY_ENV: "x"})


def test_granted_moves_every_thread_and_says_so_once() -> None:
    rec = Recorder()
    lines = apply(SchedulingRequest(50, (1,), True), rec.calls())
    assert rec.policies == {100: os.SCHED_FIFO, 101: os.SCHED_FIFO, 102: os.SCHED_FIFO}
    assert rec.cpus == {100: (1,), 101: (1,), 102: (1,)} and rec.locked
    assert len(lines) == 1 and lines[0][0] == "INFO", lines
    assert "SCHED_FIFO priority 50" in lines[0][1] and "CPUs [1]" in lines[0][1]
    assert apply(SchedulingRequest(), rec.calls()) == []


def test_a_refused_priority_warns_how_to_allow_it_and_leaves_normal_priority() -> None:
    rec = Recorder(refuse={"priority"}, fail_after=2)  # two threads moved, the third refused
    lines = apply(SchedulingRequest(50), rec.calls())
    assert [level for level, _ in lines] == ["WARN"]
    text = lines[0][1]
    assert "refused (Operation not permitted)" in text and "normal priority" in text
    assert "limits.conf" in text and "rtprio" in text and "cap_sys_nice" in text
    # all or none: the threads moved before the refusal are back at SCHED_OTHER
    assert set(rec.policies.values()) == {os.SCHED_OTHER}


def test_each_refused_part_warns_and_the_rest_applies() -> None:
    rec = Recorder(refuse={"memlock"})
    lines = apply(SchedulingRequest(50, (2,), True), rec.calls())
    assert [level for level, _ in lines] == ["WARN"]
    assert "memory lock refused" in lines[0][1] and "memlock" in lines[0][1]
    assert set(rec.policies.values()) == {os.SCHED_FIFO} and rec.cpus[100] == (2,)
    rec = Recorder()
    lines = apply(SchedulingRequest(0, (7,)), rec.calls())
    assert lines[0][0] == "WARN" and "CPU(s) [7] not available" in lines[0][1]
    assert rec.cpus == {}


def test_a_malformed_variable_stops_the_node_with_its_name() -> None:
    said: list[str] = []
    assert not apply_from_environment("ccr_x", {RT_PRIORITY_ENV: "fast"}, said.append)
    assert said == [f"ccr_x: cannot start: {RT_PRIORITY_ENV}='fast': expected an integer "
                    "priority 1..99 (0: none), got 'fast'"]
    assert apply_from_environment("ccr_x", {}, said.append) and len(said) == 1
