"""run_node answers a stop signal within about STOP_GRACE s when the main thread is busy.

Each case runs a small node in a child process (this run's ROS domain). A busy main thread is
modelled by a blocking call that a flag-setting handler does not end: ``time.sleep`` resumes
after the handler returns, as a numba compile or a long solve goes on. The bound asserted from
the signal to the exit is the grace plus 2.5 s: idle the exit comes about 0.05 s after the
grace, so a loaded machine has that much slack, while a node that waited for its blocking call
(60 s here) or for a kill would still fail.
"""

from __future__ import annotations

import signal
import sys
import textwrap
import time

import pytest

from ccr_common.runner import STOP_GRACE

#: s from SIGINT to the exit of the child, asserted
EXIT_BOUND = STOP_GRACE + 2.5

_NODE = textwrap.dedent("""
    import sys, time
    from rclpy.node import Node
    from ccr_common.runner import run_node

    case = sys.argv[1]

    class Busy(Node):
        def __init__(self):
            super().__init__("ccr_test_busy")
            if case == "building":
                print("building", flush=True)
                time.sleep(60)  # a compile: the stop flag is read only afterwards
            self.create_timer(0.01, self.tick)

        def tick(self):
            print("in callback", flush=True)
            time.sleep(60)  # a long solve inside a callback

    class Holding(Busy):
        def on_close(self, signum):
            print(f"on_close {signum}", flush=True)

    class SlowStop(Node):  # a clean-up longer than the grace (a recorder draining DDS)
        def __init__(self):
            super().__init__("ccr_test_slow_stop")
            print("built", flush=True)

        def on_stop(self, executor):
            print("stopping", flush=True)
            time.sleep(1.5)

        def on_close(self, signum):
            print(f"on_close {signum}", flush=True)

    node = {"hooks": Holding, "slow_stop": SlowStop}.get(case, Busy)
    sys.exit(run_node("busy", node, []))
""")


def _start(spawn, case: str):
    return spawn([sys.executable, "-c", _NODE, case], name=f"busy-{case}")


def _stop_after(proc, marker: str) -> tuple[int, float]:
    proc.wait_for_output(marker, timeout=60.0)
    time.sleep(0.3)  # well inside the blocking call
    t0 = time.monotonic()
    proc.popen.send_signal(signal.SIGINT)
    rc = proc.wait(timeout=10.0)
    return rc, time.monotonic() - t0


@pytest.mark.parametrize("case,marker", [("building", "building"),
                                         ("callback", "in callback")])
def test_a_busy_node_ends_within_the_bound(spawn, case: str, marker: str) -> None:
    proc = _start(spawn, case)
    rc, took = _stop_after(proc, marker)
    assert rc == 0, proc.output()
    assert took < EXIT_BOUND, f"{case}: exit {took:.2f} s after SIGINT"
    assert "exiting now" in proc.output()


def test_a_node_with_clean_up_hooks_is_not_cut_short(spawn) -> None:
    """Once built, a node with on_close (torque off, a bag to close) finishes its callback."""
    proc = _start(spawn, "hooks")
    proc.wait_for_output("in callback", timeout=60.0)
    proc.popen.send_signal(signal.SIGINT)
    time.sleep(STOP_GRACE + 1.0)
    assert proc.returncode is None, proc.output()
    proc.kill()


def test_a_second_signal_during_a_long_clean_up_is_quietly_taken(spawn) -> None:
    """A stop signal that comes while the clean-up runs past the grace (the launcher's second
    SIGINT, a SIGTERM) finds the watch's pipe still open: no BrokenPipeError printed."""
    proc = _start(spawn, "slow_stop")
    proc.wait_for_output("built", timeout=60.0)
    time.sleep(0.3)
    proc.popen.send_signal(signal.SIGINT)
    proc.wait_for_output("stopping", timeout=10.0)
    time.sleep(STOP_GRACE + 0.4)  # past the grace, inside on_stop
    proc.popen.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10.0) == 0, proc.output()
    out = proc.output()
    assert "on_close" in out and "exiting now" not in out, out
    assert "Traceback" not in out and "BrokenPipeError" not in out, out
