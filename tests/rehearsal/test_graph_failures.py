"""Faults that end the rehearsal graph, each on a graph of its own: the controller killed (4)
and a malformed parameter file for each node (6)."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from ccr_bringup.bag_reader import BagReader
from ccr_common import topics
from rehearsal_graph import Rehearsal
from ros_helpers import REPO_ROOT, console_script, start_process

SRC = REPO_ROOT / "src"
GRAPH = {"recorder", "sim", "emulator", "bridge", "controller", "driver"}


def _exit_codes(out: str) -> dict[str, str]:
    m = re.search(r"exit codes: (.*)", out)
    assert m, out[-3000:]
    return dict(item.split("=") for item in m.group(1).split(", "))


def test_controller_killed_driver_torque_off_launcher_reports(tmp_path: Path) -> None:
    g = Rehearsal(tmp_path / "graph")
    try:
        g.wait_running()
        time.sleep(2.0)
        t_fault = time.monotonic()
        os.kill(g.pid("controller"), signal.SIGKILL)
        rc = g.launch.wait(40.0)
        took = time.monotonic() - t_fault
        out = g.launch.output()
        assert rc == 1, out[-4000:]
        assert "[launch] controller exited with code -9" in out
        assert "[launch] stopping: required process controller exited (-9)" in out
        assert re.search(r"^\[launch\] failed: controller$", out, re.M), out[-2000:]
        codes = _exit_codes(out)
        assert codes.pop("controller") == "-9"
        assert set(codes) == GRAPH - {"controller"} and all(c == "0" for c in codes.values())
        assert "torque off: {1: 'ok', 2: 'ok', 3: 'ok'}" in out
        assert "torque_enable at exit {1: 0, 2: 0, 3: 0}" in out
        assert BagReader(g.bag).complete
        # the controller's own streams: all but what its death left undelivered (see there)
        n = g.assert_bag_holds_until(t_fault, timeout=0.0,
                                     killed=(topics.TENDON_COMMAND, topics.CONTROLLER_STATE))
        stop = re.search(r"driver stopped in ([\d.]+) s", out)
        assert stop
        print(f"\n[rehearsal] controller killed: the launcher ended the graph {took:.2f} s after "
              f"the kill (the driver, torque off, in {stop.group(1)} s); the bag holds the "
              f"{n} checked messages, less at most the killed writer's last "
              f"{topics.COMMAND_DEPTH} per topic")
    finally:
        g.close()


# One malformed parameter file per node: (launch argument, shipped file, executable, the key,
# the bad value, the kind), keys the launch file does not set with -p (which would win over
# the file). Every kind is used; test_each_kind_for_each_node covers all.
BAD_FILES = [
    ("sim_params", "ccr_sim/config/sim.yaml", "ccr_sim_node", "marker_noise_mm", "fast",
     "wrong type"),
    ("emulator_params", "ccr_dynamixel_driver/config/emulator.yaml",
     "ccr_dynamixel_emulator_node", "publish_rate", -5.0, "out of range"),
    ("bridge_params", "ccr_vicon_bridge/config/bridge.yaml", "ccr_vicon_bridge_node",
     "stale_timout", 0.2, "unknown key"),
    ("controller_params", "ccr_controller/config/controller.yaml", "ccr_controller_node",
     "tension_bound", "strong", "wrong type"),
    ("driver_params", "ccr_dynamixel_driver/config/driver.yaml", "ccr_dynamixel_driver_node",
     "torque_limit", 5000, "out of range"),
]
LABEL = {"sim_params": "sim", "emulator_params": "emulator", "bridge_params": "bridge",
         "controller_params": "controller", "driver_params": "driver"}
KINDS: dict[str, tuple[str, Any]] = {"wrong type": ("", "fast"), "out of range": ("", -1.0),
                                     "unknown key": ("typo_of_a_key", 1.0)}


def _bad_copy(shipped: str, key: str, value: Any, folder: Path) -> Path:
    """The shipped parameter file with `key` set to `value` in its node's section."""
    data = yaml.safe_load((SRC / shipped).read_text())
    section = next(iter(data.values()))["ros__parameters"]
    section[key] = value
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / Path(shipped).name
    path.write_text(yaml.safe_dump(data))
    return path


def _one_error_line(out: str, exe: str, path: Path, key: str) -> None:
    lines = [line for line in out.splitlines() if "invalid parameters" in line]
    assert len(lines) == 1, out[-3000:]
    assert f"{exe}: invalid parameters: parameter '{key}': " in lines[0], lines[0]
    assert lines[0].rstrip().endswith(f"(in {path})"), lines[0]


@pytest.mark.parametrize(("argument", "shipped", "exe", "key", "value", "kind"), BAD_FILES,
                         ids=[LABEL[b[0]] for b in BAD_FILES])
def test_malformed_parameter_file_exits_2_naming_file_and_key(
        tmp_path: Path, argument: str, shipped: str, exe: str, key: str, value: Any,
        kind: str) -> None:
    bad = _bad_copy(shipped, key, value, tmp_path / "params")
    # the others are stopped while they start: on a loaded machine a node can still be
    # importing after the default 5 s grace (and a SIGTERM then ends it before its handler)
    g = Rehearsal(tmp_path / "graph", f"{argument}:={bad}", grace=30.0)
    try:
        rc = g.launch.wait(200.0)
        out = g.launch.output()
        node = LABEL[argument]
        assert rc == 1, out[-4000:]
        assert f"[launch] {node} exited with code 2" in out, out[-4000:]
        assert re.search(rf"^\[launch\] failed: {node}$", out, re.M), out[-3000:]
        _one_error_line(out, exe, bad, key)
        codes = _exit_codes(out)
        assert codes.pop(node) == "2"
        # nothing else crashed: the others were stopped by the launcher (the driver is never
        # started when the emulator's port does not appear)
        assert set(codes) <= GRAPH and all(c == "0" for c in codes.values()), (kind, codes)
        assert "Traceback" not in out, out[-4000:]
        reader = BagReader(g.bag)
        assert reader.complete  # what was published before the launch ended, readable
        reader.summary()
        list(reader.messages([topics.DIAGNOSTICS]))
    finally:
        g.close()


def test_each_kind_for_each_node(tmp_path: Path, ros_domain_id: int) -> None:
    """Every node alone, with each kind of malformation in its shipped file: exit 2, one line."""
    runs = []
    for argument, shipped, exe, *_ in BAD_FILES:
        good = next(iter(yaml.safe_load((SRC / shipped).read_text()).values()))
        good = good["ros__parameters"]
        numeric = next(k for k, v in good.items() if isinstance(v, float)
                       and k != "use_sim_time")
        for kind, (typo, bad_value) in KINDS.items():
            k = typo or numeric
            path = _bad_copy(shipped, k, bad_value, tmp_path / f"{LABEL[argument]}_{kind[:3]}")
            cmd = [console_script(exe), "--ros-args", "--params-file", str(path)]
            if exe == "ccr_dynamixel_emulator_node":  # it would make a pty: keep it in here
                cmd += ["-p", f"link:={tmp_path / 'tty'}"]
            runs.append((exe, path, k, kind, start_process(cmd, name=f"{exe}-{kind[:3]}")))
    try:
        for exe, path, k, kind, proc in runs:
            rc = proc.wait(timeout=120)
            out = proc.output()
            assert rc == 2, (exe, kind, out[-2000:])
            _one_error_line(out, exe, path, k)
    finally:
        for *_, proc in runs:
            proc.kill()
