"""The driver node at real-time priority (SCHED_FIFO) on a busy machine, the emulator beside it
at normal priority on the same core.

A SCHED_FIFO thread that spins keeps every normal-priority thread off its core (this kernel
does not throttle real-time threads: sched_rt_runtime_us = sched_rt_period_us), so a driver
that busy-waits for a status packet starves the emulator that would send it, and never gets
through its handshake. The driver must sleep while it waits.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("ccr_msgs.msg")

from ccr_dynamixel_driver import protocol as p  # noqa: E402
from ccr_dynamixel_driver.emulator_process import EmulatorProcess  # noqa: E402

PRIORITY = 50  # what ros2_control's controller manager asks for

BUSY_LOOP = "import os, sys\nos.sched_setaffinity(0, {int(sys.argv[1])})\nwhile True: pass\n"


def _fifo_refused() -> str | None:
    """Why this machine refuses SCHED_FIFO to a child process, None when it allows it."""
    probe = subprocess.run(
        [sys.executable, "-c", f"import os; os.sched_setscheduler(0, os.SCHED_FIFO, "
         f"os.sched_param({PRIORITY}))"], capture_output=True, text=True, timeout=60)
    if probe.returncode == 0:
        return None
    lines = probe.stderr.strip().splitlines()
    return lines[-1] if lines else f"exit {probe.returncode}"


def _pin(pid: int, cpu: int) -> None:
    """Every thread of process pid onto one CPU (a process's affinity call moves one thread)."""
    for task in Path(f"/proc/{pid}/task").iterdir():
        os.sched_setaffinity(int(task.name), {cpu})


def test_driver_at_sched_fifo_beside_the_emulator_on_a_busy_core(
        ros: Any, start_node: Callable[..., Any], spawn: Callable[..., Any]) -> None:
    refused = _fifo_refused()
    if refused is not None:
        pytest.skip(f"SCHED_FIFO refused here ({refused}): allow it with an rtprio limit")
    cpus = sorted(os.sched_getaffinity(0))
    cpu = cpus[0]
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        assert emu.pid is not None
        _pin(emu.pid, cpu)
        for k in cpus:  # one busy loop per core, normal priority
            spawn([sys.executable, "-c", BUSY_LOOP, str(k)], name=f"busy-{k}")
        # the driver on the emulator's core, real-time from its first instruction on: every
        # thread it starts (rclpy's, the middleware's) inherits both
        node = start_node(emu.port, prelude=(
            f"import os\nos.sched_setaffinity(0, {{{cpu}}})\n"
            f"os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({PRIORITY}))"))
        node.wait_for_output(r"ready \(u1=id 1, u2=id 2, u3=id 3\)", ros.START_TIMEOUT)
        assert os.sched_getscheduler(node.pid) == os.SCHED_FIFO
        assert [emu.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]
        # it cycles: motor states flow, and a command reaches the servos and comes back
        displacement = [0.001, -0.002, 0.0]
        expected = [round(s / ros.RADIUS / p.RAD_PER_TICK) * p.RAD_PER_TICK
                    for s in displacement]
        ros.wait_angles(expected, displacement)
        seen = len(ros.states)
        ros.spin_until(lambda: len(ros.states) >= seen + 25, 10.0, "25 more motor states")
        assert [emu.register(i, "goal_position") for i in (1, 2, 3)] == [512 + 39, 512 - 78,
                                                                         512]
