"""ccr-experiment's launch arguments after `--` and its --trajectory: parsing, the graph's
command lines they give, the refusals before anything starts, and one short sim_rig run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ccr_bringup.experiment_cli import main
from ccr_bringup.experiment_plan import (
    check_passed_arguments,
    launch_arguments,
    split_passed_arguments,
)
from ccr_bringup.launch_cli import resolve_launch_file
from ccr_bringup.launch_file import LaunchFileError, load_launch
from ros_helpers import node_command

REPO = Path(__file__).resolve().parents[3]
EXAMPLE = REPO / "src" / "ccr_controller" / "config" / "trajectory_example.yaml"


def test_launch_arguments_after_the_double_dash_are_split_off() -> None:
    own, passed = split_passed_arguments(["--duration", "3", "--", "plant_dt:=0.001",
                                          "sim_params:=my.yaml", "capture_latency:=0.03"])
    assert own == ["--duration", "3"]
    assert passed == {"plant_dt": "0.001", "sim_params": "my.yaml", "capture_latency": "0.03"}
    assert split_passed_arguments(["--duration", "3"]) == (["--duration", "3"], {})
    assert split_passed_arguments(["--"]) == ([], {})
    with pytest.raises(LaunchFileError, match="'plant_dt=0.001'.*NAME:=VALUE"):
        split_passed_arguments(["--", "plant_dt=0.001"])
    with pytest.raises(LaunchFileError, match="'plant_dt' given twice"):
        split_passed_arguments(["--", "plant_dt:=0.001", "plant_dt:=0.002"])


def test_a_passed_argument_must_be_declared_and_not_one_ccr_experiment_sets() -> None:
    rig = load_launch(resolve_launch_file("sim_rig"))
    check_passed_arguments(rig, {"plant_dt": "0.001", "sim_params": "x.yaml",
                                 "servo_motion": "false", "capture_jitter": "0.005"})
    with pytest.raises(LaunchFileError, match=r"declares no argument 'plant_step'.*plant_dt"):
        check_passed_arguments(rig, {"plant_step": "0.001"})
    for name, option in (("inertia_scale", "--inertia-scale"), ("seed", "--seed"),
                         ("mode", "--controller"), ("trajectory_file", "--trajectory"),
                         ("output", "--out"), ("namespace", "--namespace")):
        with pytest.raises(LaunchFileError, match=f"{name!r} is set by ccr-experiment.*"
                                                  f"use {option}"):
            check_passed_arguments(rig, {name: "1"})
    with pytest.raises(LaunchFileError, match="declares no argument 'scenario_dt'"):
        check_passed_arguments(rig, {"scenario_dt": "0.001"})  # derived, not declared


def test_passed_arguments_and_the_trajectory_reach_the_graph_s_nodes(tmp_path: Path) -> None:
    params = tmp_path / "my_sim.yaml"
    params.write_text("/**:\n  ros__parameters: {marker_noise_mm: 0.2}\n")
    args = launch_arguments("nominal", "trajectory", tmp_path / "b.mcap", 0.7, 3,
                            trajectory=EXAMPLE,
                            passed={"plant_dt": "0.001", "sim_params": str(params),
                                    "capture_latency": "0.03", "servo_motion": "false"})
    desc = load_launch(resolve_launch_file("sim_rig"), args)
    sim, controller = desc.spec("sim").argv, desc.spec("controller").argv
    assert "dt:=0.001" in sim and str(params) in sim
    assert "capture_latency:=0.03" in sim and "servo_motion:=false" in sim
    assert "seed:=3" in sim and "inertia_scale:=0.7" in sim
    assert "scenario:=trajectory" in controller
    assert f"trajectory_file:={EXAMPLE.resolve()}" in controller
    # without a trajectory, the scenario's reference; the graphs' defaults stay
    plain = load_launch(resolve_launch_file("sim_rig"),
                        launch_arguments("nominal", "tracking", tmp_path / "b.mcap"))
    assert "scenario:=tracking" in plain.spec("controller").argv
    assert "servo_motion:=true" in plain.spec("sim").argv
    for graph in ("sim", "rehearsal"):
        desc = load_launch(resolve_launch_file(graph),
                           launch_arguments("adaptive", "trajectory", tmp_path / "b.mcap",
                                            trajectory=EXAMPLE))
        assert f"trajectory_file:={EXAMPLE.resolve()}" in desc.spec("controller").argv


def test_bad_launch_arguments_and_trajectories_end_before_anything_starts(
        tmp_path: Path, capsys) -> None:
    out = tmp_path / "x"
    assert main(["--out", str(out), "--", "plant_step:=0.001"]) == 2
    assert "declares no argument 'plant_step'" in capsys.readouterr().err
    assert main(["--out", str(out), "--", "inertia_scale:=1.5"]) == 2
    assert "use --inertia-scale" in capsys.readouterr().err
    assert main(["--out", str(out), "--", "nonsense"]) == 2
    assert main(["--out", str(out), "--trajectory", str(tmp_path / "none.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        main(["--out", str(out), "--trajectory", str(EXAMPLE), "--scenario", "tracking"])
    assert stop.value.code == 2 and "not both" in capsys.readouterr().err
    assert main(["--graph", "hardware", "--out", str(out), "--trajectory", str(EXAMPLE)]) == 2
    assert "trajectory_file" in capsys.readouterr().err
    assert not out.exists()


def test_a_short_sim_rig_run_takes_the_trajectory_and_the_passed_arguments(
        spawn, tmp_path: Path) -> None:
    """2 s on sim_rig with the example trajectory and a 1 ms plant step passed through: the
    controller followed the file's reference, and the sim stepped at 1 ms."""
    from ccr_bringup.bag_reader import BagReader
    from ccr_bringup.run_record import from_bag
    from ccr_controller.reference import load_reference

    cmd = node_command("ccr-experiment", "ccr_bringup.experiment_cli")
    out = tmp_path / "runs"
    proc = spawn([*cmd, "--controller", "nominal", "--duration", "2", "--trajectory",
                  str(EXAMPLE), "--out", str(out), "--quiet", "--timeout", "300", "--",
                  "plant_dt:=0.001", "capture_latency:=0.02"], name="ccr-experiment")
    rc = proc.wait(timeout=420)
    text = proc.output()
    assert rc == 0, text[-3000:]
    assert "plant_dt:=0.001 capture_latency:=0.02" in text and "scenario trajectory" in text
    bag = out / "trajectory_nominal.mcap"
    run = from_bag(bag)
    reference = load_reference(EXAMPLE)

    def error(shift: float) -> float:
        want = np.array([reference(t - run.t0 + shift).x for t in run.t])
        return float(np.abs(run.x_d - want).max())

    # the file's path, on the controller's own reference clock: it starts at the controller's
    # first midpoint (the model source's first sample only starts its model, so before the
    # bag's first update) and reports x_d where its model's integration ends
    coarse = min(np.arange(0.0, 0.2, 0.001), key=error)
    fine = min(coarse + np.arange(-1e-3, 1e-3, 1e-5), key=error)
    assert error(fine) < 1e-6, (fine, error(fine))
    assert np.ptp(run.x_d[:, 1]) > 1e-3  # the file's motion in y, not a regulation target
    steps = []
    for m in BagReader(bag).messages(["/diagnostics"]):
        for st in m.message.status:
            if st.name.endswith("ccr_sim: simulation"):
                v = {kv.key: kv.value for kv in st.values}
                if float(v["sim_time"]) > 0.5:
                    steps.append(int(v["steps"]) / float(v["sim_time"]))
    assert steps and all(abs(s - 1000.0) < 1.0 for s in steps), steps  # dt = 1 ms


def test_the_help_names_the_passed_arguments() -> None:
    out = subprocess.run([sys.executable, "-m", "ccr_bringup.experiment_cli", "--help"],
                         capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 0 and "-- NAME:=VALUE" in out.stdout and "--trajectory" in out.stdout
