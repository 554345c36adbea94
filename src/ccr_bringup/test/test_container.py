"""ccr_container: its command line, what it refuses, and the lockstep pair run in it.

The sim graph's own run through the container (equal to the offline loop) is
test_experiment's lockstep test; here the container's own contract.
"""

from __future__ import annotations

import signal
import time

import pytest

from ccr_bringup.container import (
    ContainerArgumentError,
    main,
    node_program,
    split_segments,
)
from ccr_bringup.launch_file import CONTAINER_EXECUTABLE, CONTAINER_PACKAGE, find_executable
from ccr_common.runner import STOP_GRACE, NodeProgram

#: s from SIGINT to the container's exit, asserted: run_node's grace plus the slack of a loaded
#: machine (idle the lockstep pair exits about 0.7 s after the signal); a hang ends at the wait's
#: own timeout
STOP_BOUND = STOP_GRACE + 2.5


def test_the_command_line_splits_into_one_segment_per_node() -> None:
    argv = ["--node", "ccr_sim_node", "--ros-args", "-p", "dt:=0.001",
            "--node", "ccr_controller_node"]
    assert split_segments(argv) == [("ccr_sim_node", ["--ros-args", "-p", "dt:=0.001"]),
                                    ("ccr_controller_node", [])]


@pytest.mark.parametrize(("argv", "message"), [
    ([], "expected '--node EXECUTABLE"),
    (["ccr_sim_node"], "expected '--node EXECUTABLE"),
    (["--node"], "at argument 1 is not followed by an executable"),
    (["--node", "--ros-args"], "not followed by an executable"),
    (["--node", "ccr_sim_node", "-p", "x:=1"], "ccr_sim_node: expected '--ros-args"),
    (["--node", "ccr_sim_node", "--node", "ccr_sim_node"], "given twice"),
])
def test_a_malformed_command_line_is_named(argv: list[str], message: str) -> None:
    with pytest.raises(ContainerArgumentError, match=message):
        split_segments(argv)


def test_composable_nodes_are_found_by_their_executable() -> None:
    sim = node_program("ccr_sim_node")
    assert isinstance(sim, NodeProgram) and sim.executable == "ccr_sim_node"
    for exe in ("ccr_controller_node", "ccr_vicon_bridge_node", "ccr_vicon_source_node",
                "ccr_dynamixel_emulator_node"):
        assert node_program(exe).executable == exe
    with pytest.raises(ContainerArgumentError, match="'no_such_node' is not an installed"):
        node_program("no_such_node")
    # an executable whose module defines no PROGRAM (the player takes a bag argument)
    with pytest.raises(ContainerArgumentError, match="'ccr_player' cannot be composed"):
        node_program("ccr_player")


def test_bad_arguments_exit_2_before_anything_starts(capsys) -> None:
    assert main(["--node", "no_such_node"]) == 2
    assert "ccr_container: cannot start: 'no_such_node'" in capsys.readouterr().err


def _pair(spawn, *sim_args: str):
    exe = find_executable(CONTAINER_PACKAGE, CONTAINER_EXECUTABLE)
    assert exe, "ccr_container is not installed (make setup)"
    cmd = [exe, "--node", "ccr_sim_node", "--ros-args", "-p", "timing_mode:=lockstep",
           "-p", "start_paused:=true", *sim_args,
           "--node", "ccr_controller_node", "--ros-args", "-p", "state_source:=plant",
           "-p", "midpoint_from_state:=true"]
    return spawn(cmd, name="ccr_container", extra_env={"CCR_EXECUTOR": "events"})


def test_a_bad_parameter_of_one_node_exits_2_naming_it(spawn) -> None:
    proc = _pair(spawn, "-p", "dt:=-0.001")
    assert proc.wait(timeout=120.0) == 2, proc.output()
    assert "ccr_sim_node: invalid parameters: parameter 'dt'" in proc.output()


def test_the_lockstep_pair_answers_sigint_within_the_bound(spawn) -> None:
    proc = _pair(spawn)
    proc.wait_for_output(r"ready: timing_mode=lockstep", timeout=180.0)
    proc.wait_for_output(r"ccr_controller.*ready", timeout=180.0)
    time.sleep(0.5)
    t0 = time.monotonic()
    proc.popen.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10.0) == 0, proc.output()
    assert time.monotonic() - t0 < STOP_BOUND, proc.output()


def test_the_simulated_rig_sim_and_bridge_run_composed(spawn) -> None:
    """Realtime sim and midpoint bridge in one process: each comes up with its own parameters
    and both stop on SIGINT with status 0."""
    exe = find_executable(CONTAINER_PACKAGE, CONTAINER_EXECUTABLE)
    assert exe, "ccr_container is not installed (make setup)"
    cmd = [exe, "--node", "ccr_sim_node", "--ros-args", "-p", "marker_rate:=25.0",
           "--node", "ccr_vicon_bridge_node", "--ros-args", "-p", "input:=markers"]
    proc = spawn(cmd, name="ccr_container-rig", extra_env={"CCR_EXECUTOR": "single"})
    proc.wait_for_output(r"\[ccr_sim\]: ready: timing_mode=realtime", timeout=180.0)
    proc.wait_for_output(r"\[ccr_vicon_bridge\]: ready: input=markers", timeout=180.0)
    time.sleep(1.0)
    proc.popen.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10.0) == 0, proc.output()
