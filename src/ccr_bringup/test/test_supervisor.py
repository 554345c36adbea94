"""The launcher's process supervision, with small Python processes standing in for nodes,
and once with the real simulated graph."""

from __future__ import annotations

import io
import re
import signal
import sys
import time
from pathlib import Path

import pytest

from ccr_bringup.launch_file import NodeSpec
from ccr_bringup.supervisor import Supervisor
from ros_helpers import node_command

PY = sys.executable

# a stand-in node: says it is up, logs SIGINT and exits 0 on it (as the rclpy nodes do)
POLITE = """
import signal, sys, time
def stop(*_):
    print('{name} got SIGINT', flush=True); sys.exit(0)
signal.signal(signal.SIGINT, stop)
print('{name} up', flush=True)
while True: time.sleep(0.01)
"""
STUBBORN = """
import signal, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
print('stubborn up', flush=True)
while True: time.sleep(0.01)
"""


def polite(name: str, required: bool = False) -> NodeSpec:
    return NodeSpec(name, (PY, "-c", POLITE.format(name=name)), required)


def wait_for(text: str, out: io.StringIO, timeout: float = 20.0) -> None:
    # (match the process's own line, "[name] ...": the launcher's "started" line quotes the
    # command, which contains the stand-in's text too)
    end = time.monotonic() + timeout
    while text not in out.getvalue():
        assert time.monotonic() < end, f"no {text!r} in:\n{out.getvalue()}"
        time.sleep(0.02)


def test_required_exit_stops_the_rest_in_reverse_order() -> None:
    out = io.StringIO()
    short = NodeSpec("short", (PY, "-c", "import time; time.sleep(1.0); print('bye')"), True)
    sup = Supervisor([polite("first"), polite("second"), short], out=out, grace=5.0)
    sup.start()
    wait_for("] first up", out)
    wait_for("] second up", out)
    outcome = sup.wait(duration=30.0)
    text = out.getvalue()
    assert outcome.reason == "required process short exited (0)"
    assert outcome.ok and outcome.returncodes == {"first": 0, "second": 0, "short": 0}
    # reverse start order: the first started (the recorder's place) is stopped last
    assert text.index("[second] second got SIGINT") < text.index("[first ] first got SIGINT")
    assert "[short ] bye" in text  # output prefixed with the aligned name


# a stand-in whose stop takes a while (an interpreter's teardown); as run_node, it ignores the
# supervisor's repeats of SIGINT once it is stopping
SLOW_STOP = """
import signal, sys, time
def stop(*_):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    print('{name} got SIGINT at %.3f' % time.monotonic(), flush=True)
    time.sleep({stop_s})
    print('{name} exits at %.3f' % time.monotonic(), flush=True)
    sys.exit(0)
signal.signal(signal.SIGINT, stop)
print('{name} up', flush=True)
while True: time.sleep(0.01)
"""


#: s a SLOW_STOP stand-in takes to exit after SIGINT: the margin by which a signal of the same
#: wave may be late
STOP_S = 2.0


def stamp(text: str, what: str) -> float:
    """The time in the process's own line "<what> <t>" (not in the quoted command)."""
    match = re.search(rf"{what} (\d+\.\d+)", text)
    assert match, (what, text)
    return float(match.group(1))


def test_stop_waves_signal_a_wave_together_and_the_next_once_it_has_exited() -> None:
    out = io.StringIO()
    nodes = [NodeSpec(n, (PY, "-c", SLOW_STOP.format(name=n, stop_s=STOP_S)))
             for n in ("rec", "a", "b")]
    sup = Supervisor(nodes, out=out, grace=5.0, stop_waves=[["b", "a"], ["rec"]])
    sup.start()
    for n in ("rec", "a", "b"):
        wait_for(f"] {n} up", out)
    sup.request_stop("test")
    outcome = sup.wait()
    text = out.getvalue()
    assert outcome.ok and outcome.returncodes == {"rec": 0, "a": 0, "b": 0}, text
    # a and b were signalled together: each had its SIGINT before either had exited (one after
    # the other, the second would have its signal only STOP_S after the first); rec only once
    # both had exited. Order, not durations: a loaded machine delays each step, not its order.
    got = {n: stamp(text, f"{n} got SIGINT at") for n in ("rec", "a", "b")}
    exits = {n: stamp(text, f"{n} exits at") for n in ("rec", "a", "b")}
    assert max(got["a"], got["b"]) < min(exits["a"], exits["b"]), text
    assert got["rec"] >= max(exits["a"], exits["b"]), text


def test_stop_waves_must_hold_each_process_once() -> None:
    with pytest.raises(ValueError, match="do not hold each process"):
        Supervisor([polite("a"), polite("b")], stop_waves=[["a"]])
    with pytest.raises(ValueError, match="do not hold each process"):
        Supervisor([polite("a")], stop_waves=[["a"], ["a"]])


def test_a_process_ignoring_sigint_and_sigterm_is_killed_after_the_grace() -> None:
    out = io.StringIO()
    sup = Supervisor([NodeSpec("stubborn", (PY, "-c", STUBBORN))], out=out, grace=0.3)
    sup.start()
    wait_for("] stubborn up", out)
    t0 = time.monotonic()
    outcome = sup.wait(duration=0.1)
    assert outcome.returncodes["stubborn"] == -signal.SIGKILL
    assert "still running after SIGINT" in out.getvalue()
    assert "still running after SIGTERM" in out.getvalue()
    assert time.monotonic() - t0 < 10.0


def test_a_failing_process_is_reported() -> None:
    out = io.StringIO()
    bad = NodeSpec("bad", (PY, "-c", "raise SystemExit(3)"))
    sup = Supervisor([polite("keeper"), bad], out=out, grace=5.0)
    sup.start()
    outcome = sup.wait(duration=3.0)
    assert outcome.failed == ("bad",) and not outcome.ok
    assert outcome.returncodes["bad"] == 3 and outcome.returncodes["keeper"] == 0
    assert "bad exited with code 3" in out.getvalue()


def test_ccr_launch_runs_the_simulated_graph_and_stops_it_cleanly(spawn) -> None:
    """`ccr-launch sim`: the sim and the controller (one process, the graph's container
    `loop`) come up, run, and end with code 0 on SIGINT (the launcher forwards it to each
    process group)."""
    cmd = node_command("ccr-launch", "ccr_bringup.launch_cli")
    proc = spawn([*cmd, "sim", "--grace", "10"], name="ccr-launch")
    proc.wait_for_output(r"\[loop *\] .*ccr_controller_node ready", timeout=180)
    proc.wait_for_output(r"\[loop *\] .*ready: timing_mode=lockstep", timeout=30)
    time.sleep(2.0)  # let a few hundred lockstep periods run
    proc.send_signal_group(signal.SIGINT)
    rc = proc.wait(timeout=60)
    text = proc.output()
    assert rc == 0, text[-3000:]
    assert "exit codes: loop=0" in text, text[-3000:]
    assert "Traceback" not in text, text[-3000:]


DRIVER_GRAPH = """
arguments: {port: ""}
nodes:
  - name: driver
    package: ccr_dynamixel_driver
    executable: ccr_dynamixel_driver_node
    params_files: [package://ccr_dynamixel_driver/config/driver.yaml]
    parameters: {port: $(port)}
    ros_name: ccr_dynamixel_driver
    lifecycle: true
    required: true
"""


def _ccr_launch() -> list[str]:
    return node_command("ccr-launch", "ccr_bringup.launch_cli")


def test_ccr_launch_configures_and_activates_a_lifecycle_driver(spawn, tmp_path: Path) -> None:
    """The launcher drives the driver through configure and activate (torque on in every
    emulated servo); its SIGINT stops the driver with torque off."""
    from ccr_dynamixel_driver.emulator_process import EmulatorProcess

    graph = tmp_path / "driver_graph.yaml"
    graph.write_text(DRIVER_GRAPH)
    with EmulatorProcess(ids=(1, 2, 3)) as emu:
        proc = spawn([*_ccr_launch(), str(graph), f"port:={emu.port}"], name="ccr-launch")
        proc.wait_for_output(r"\[launch\] driver: active", timeout=60)
        assert [emu.register(i, "torque_enable") for i in (1, 2, 3)] == [1, 1, 1]
        proc.send_signal_group(signal.SIGINT)
        rc = proc.wait(timeout=30)
        text = proc.output()
        assert rc == 0, text[-3000:]
        assert [emu.register(i, "torque_enable") for i in (1, 2, 3)] == [0, 0, 0]
        assert "configure, then activate (/ccr_dynamixel_driver/change_state)" in text


def test_ccr_launch_fails_when_the_driver_cannot_be_configured(spawn, tmp_path: Path) -> None:
    from ccr_dynamixel_driver import protocol as p
    from ccr_dynamixel_driver.emulator_process import EmulatorProcess

    graph = tmp_path / "driver_graph.yaml"
    graph.write_text(DRIVER_GRAPH)
    with EmulatorProcess(ids=(1, 2, 3), models={3: 18}) as emu:
        proc = spawn([*_ccr_launch(), str(graph), f"port:={emu.port}"], name="ccr-launch")
        rc = proc.wait(timeout=90)
        text = proc.output()
        assert rc == 1, text[-3000:]
        assert "servo id 3 (u3) reports model number 18" in text
        assert "/ccr_dynamixel_driver: configure failed" in text
        assert "lifecycle node driver did not come up" in text
        assert all(emu.counters(i)["instructions"].get(p.INST_WRITE, 0) == 0
                   for i in (1, 2, 3))
