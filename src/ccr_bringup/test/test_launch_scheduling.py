"""Real-time scheduling from a graph file to a running node: ccr-launch hands rt_priority and
cpu_affinity to the process, which applies them before rclpy.init (so every thread, DDS's
too, runs at that priority on those CPUs); where the system refuses, one WARN line and the
node runs at normal priority.

The granted case needs CAP_SYS_NICE (root here and in CI); the refused case takes it away
from the launched processes with setpriv (capability bounding set), as on a lab PC whose
user has no rtprio limit.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest
import yaml

from ros_helpers import console_script

PRIORITY = 50


def graph(tmp_path: Path) -> Path:
    path = tmp_path / "rt.graph.yaml"
    path.write_text(yaml.safe_dump({"nodes": [{
        "name": "recorder", "package": "ccr_bringup", "executable": "ccr_recorder",
        "parameters": {"output": str(tmp_path / "rt.mcap")},
        "rt_priority": PRIORITY, "cpu_affinity": [0], "required": True}]}))
    return path


def threads(pid: int) -> dict[int, tuple[int, set[int]]]:
    """Each thread of pid: (scheduling policy, CPUs)."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out[int(tid)] = (os.sched_getscheduler(int(tid)), os.sched_getaffinity(int(tid)))
        except ProcessLookupError:
            pass
    return out


def can_be_real_time() -> bool:
    try:
        param = os.sched_getparam(0)
        policy = os.sched_getscheduler(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, policy, param)
        return True
    except OSError:
        return False


def started_pid(launch, name: str) -> int:
    m = launch.wait_for_output(rf"started {name} \(pid (\d+)\)", timeout=30)
    return int(m.group(1))


@pytest.mark.skipif(not can_be_real_time(), reason="SCHED_FIFO not permitted here "
                                                   "(no CAP_SYS_NICE, rtprio limit 0)")
def test_the_node_runs_every_thread_at_its_priority_and_cpus(spawn, tmp_path: Path) -> None:
    launch = spawn([console_script("ccr-launch"), str(graph(tmp_path)), "--duration", "60"],
                   name="ccr-launch")
    pid = started_pid(launch, "recorder")
    launch.wait_for_output(r"\[recorder\].*ccr_recorder\]: ready", timeout=60)
    out = launch.output()
    assert re.search(rf"ccr_recorder: \[INFO\] real-time scheduling: CPUs \[0\], SCHED_FIFO "
                     rf"priority {PRIORITY}", out), out
    assert "[WARN]" not in out
    found = threads(pid)
    # rclpy's and the DDS participant's threads were started after the call: they inherit it
    assert len(found) >= 5, found
    assert all(policy == os.SCHED_FIFO for policy, _ in found.values()), found
    assert all(cpus == {0} for _, cpus in found.values()), found
    assert os.sched_getparam(pid).sched_priority == PRIORITY


@pytest.mark.skipif(shutil.which("setpriv") is None, reason="setpriv (util-linux) missing")
def test_a_refused_priority_warns_once_and_the_node_runs(spawn, tmp_path: Path) -> None:
    # no CAP_SYS_NICE for the launcher and its children, and the rtprio limit is 0: refused
    import resource

    if resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= PRIORITY:
        pytest.skip("this user's rtprio limit allows the priority without CAP_SYS_NICE")
    launch = spawn(["setpriv", "--inh-caps=-sys_nice", "--bounding-set=-sys_nice",
                    str(console_script("ccr-launch")), str(graph(tmp_path)),
                    "--duration", "60"], name="ccr-launch-refused")
    pid = started_pid(launch, "recorder")
    launch.wait_for_output(r"\[recorder\].*ccr_recorder\]: ready", timeout=60)
    out = launch.output()
    warns = re.findall(r"ccr_recorder: \[WARN\] (.*)", out)
    assert len(warns) == 1, out
    assert (f"real-time priority {PRIORITY} (SCHED_FIFO) refused" in warns[0]
            and "running at normal priority" in warns[0]
            and "limits.conf" in warns[0] and "rtprio" in warns[0]
            and "cap_sys_nice" in warns[0]), warns[0]
    assert "[INFO] real-time scheduling" not in out
    found = threads(pid)
    assert all(policy == os.SCHED_OTHER for policy, _ in found.values()), found
    # the affinity was no refusal: the node keeps to CPU 0 and runs on
    assert all(cpus == {0} for _, cpus in found.values()), found
    assert launch.returncode is None
