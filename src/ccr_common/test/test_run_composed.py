"""run_composed: several nodes in one process, each with its own ROS arguments.

Each case runs in a child process (this run's ROS domain): rclpy's default context is
process-wide. The nodes are small stand-ins with the hooks the runner calls.
"""

from __future__ import annotations

import signal
import sys
import textwrap
import time

from ccr_common.runner import STOP_GRACE

#: s from SIGINT to the exit of the composed process, asserted: the grace plus the slack of a
#: loaded machine (idle it exits about 0.3 s after the signal)
STOP_BOUND = STOP_GRACE + 2.5

_CHILD = textwrap.dedent("""
    import sys, time
    from rclpy.node import Node
    from ccr_common.params import ParameterError
    from ccr_common.runner import NodeProgram, run_composed

    case = sys.argv[1]

    class Named(Node):
        def __init__(self, name, **options):
            super().__init__(name, **options)
            self.declare_parameter("rate", 0.0)
            rate = self.get_parameter("rate").value
            if rate < 0.0:
                raise ParameterError("rate", f"a rate >= 0, got {rate}")
            print(f"{self.get_fully_qualified_name()} rate={rate}", flush=True)
            self.ticks = 0
            self.create_timer(0.01, self.tick)

        def tick(self):
            self.ticks += 1

        def on_start(self):
            print(f"start {self.get_name()}", flush=True)

        def on_stop(self, executor):
            print(f"stop {self.get_name()}", flush=True)

        def on_close(self, signum):
            print(f"close {self.get_name()} {signum}", flush=True)

    class Done(Named):
        def finished(self):
            return self.ticks >= 5

    def building(**o):  # a long compile while node_a, which has clean-up hooks, is built
        print("building node_b", flush=True)
        time.sleep(60)
        return Named("node_b", **o)

    a = NodeProgram("exe_a", lambda **o: Named("node_a", **o))
    b = NodeProgram("exe_b", lambda **o: (Done if case == "finish" else Named)("node_b", **o))
    args_a = ["--ros-args", "-p", "rate:=2.5", "-r", "__ns:=/rig"]
    args_b = ["--ros-args", "-p", "rate:=-1.0" if case == "bad" else "rate:=7.0"]
    if case == "building":
        b = NodeProgram("exe_b", building)
    if case == "executors":
        b = NodeProgram("exe_b", b.make_node, executor="single")
        a = NodeProgram("exe_a", a.make_node, executor="events")
    sys.exit(run_composed("ccr_test_container", [(a, args_a), (b, args_b)]))
""")


def _start(spawn, case: str):
    return spawn([sys.executable, "-c", _CHILD, case], name=f"composed-{case}")


def test_each_node_gets_only_its_own_arguments_and_the_hooks_run_in_order(spawn) -> None:
    proc = _start(spawn, "finish")
    assert proc.wait(timeout=60.0) == 0, proc.output()
    out = proc.output()
    # a's namespace remap and parameter stay a's; b has its own parameter and no namespace
    assert "/rig/node_a rate=2.5" in out and "/node_b rate=7.0" in out, out
    order = [line for line in out.splitlines()
             if line.split(" ")[0] in ("start", "stop", "close")]
    assert order == ["start node_a", "start node_b", "stop node_a", "stop node_b",
                     "close node_b None", "close node_a None"], out


def test_a_stop_signal_stops_every_node(spawn) -> None:
    proc = _start(spawn, "run")
    proc.wait_for_output("start node_b", timeout=60.0)
    time.sleep(0.3)
    t0 = time.monotonic()
    proc.popen.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10.0) == 0, proc.output()
    assert time.monotonic() - t0 < STOP_BOUND
    out = proc.output()
    assert f"close node_a {int(signal.SIGINT)}" in out and "close node_b" in out, out


def test_a_bad_parameter_of_one_node_names_that_node_and_ends_all(spawn) -> None:
    proc = _start(spawn, "bad")
    assert proc.wait(timeout=60.0) == 2, proc.output()
    out = proc.output()
    assert "exe_b: invalid parameters: parameter 'rate'" in out and "(given with -p)" in out
    assert "close node_a" in out and "start node_a" not in out, out  # a was built: closed


def test_nodes_that_insist_on_different_executors_are_refused(spawn) -> None:
    proc = _start(spawn, "executors")
    assert proc.wait(timeout=60.0) == 2, proc.output()
    assert "different executors ['events', 'single']" in proc.output()


def test_a_built_node_with_hooks_is_not_cut_short_while_the_next_one_builds(spawn) -> None:
    """The stop watch ends a process that is still being built, but not once a node with
    clean-up hooks (torque off, a bag) exists: it waits for the build, then closes it."""
    proc = _start(spawn, "building")
    proc.wait_for_output("building node_b", timeout=60.0)
    time.sleep(0.3)
    proc.popen.send_signal(signal.SIGINT)
    time.sleep(STOP_GRACE + 1.0)
    assert proc.returncode is None and "exiting now" not in proc.output(), proc.output()
    proc.kill()
