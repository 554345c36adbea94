"""ccr-experiment end to end: the rig's graph in simulation, recorded, stopped, analysed."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from ccr_bringup.bag import BagReader


def test_one_sim_rig_run_is_recorded_and_analysed(spawn, tmp_path: Path) -> None:
    exe = Path(sys.executable).parent / "ccr-experiment"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "ccr_bringup.experiment_cli"]
    out = tmp_path / "runs"
    proc = spawn([*cmd, "--controller", "adaptive", "--duration", "4", "--out", str(out),
                  "--quiet", "--timeout", "300"], name="ccr-experiment")
    rc = proc.wait(timeout=420)  # a fresh install compiles the controller's kernels first
    text = proc.output()
    assert rc == 0, text[-3000:]
    assert "exit codes {'recorder': 0, 'sim': 0, 'bridge': 0, 'controller': 0}" in text, text
    assert "paper RMSE" in text and "adaptive" in text
    summary = json.loads((out / "regulation.json").read_text())["adaptive"]
    assert all(math.isfinite(summary[k]) for k in ("rmse_mm", "tv_e", "tv_s", "final_error_mm"))
    assert summary["final_error_mm"] < 10.0  # from ~18 mm; marker noise leaves ~1 mm
    assert (out / "regulation.png").stat().st_size > 10_000
    bag = BagReader(out / "regulation_adaptive.mcap").summary()
    assert bag.complete
    counts = {t: s.count for t, s in bag.topics.items()}
    # every stage of the graph is in the bag: markers -> bridge -> controller -> sim
    for topic in ("/ccr/vicon/markers", "/ccr/midpoint", "/ccr/tip_poses", "/ccr/tendon_command",
                  "/ccr/controller_state", "/ccr/plant_state", "/clock", "/diagnostics"):
        assert counts.get(topic, 0) > 0, (topic, counts)
    # 25 Hz midpoints for >= 4 s of control, nearly all answered by the controller (it starts
    # after the sim and the bridge: count from its first update)
    from ccr_bringup.run_record import from_bag

    run = from_bag(out / "regulation_adaptive.mcap")
    mids = [m for m in BagReader(out / "regulation_adaptive.mcap").messages(["/ccr/midpoint"])
            if run.t[0] <= m.message.header.stamp.sec + 1e-9 * m.message.header.stamp.nanosec
            <= run.t[-1]]
    assert run.t[-1] - run.t[0] >= 4.0 and len(mids) >= 95, (len(mids), run.t[[0, -1]])
    # (on a quiet machine all but a few; with /clock at 1 kHz it was half; two test suites at
    # once on the 2 cores left 77-86 %)
    assert len(run.t) >= 0.75 * len(mids), (len(run.t), len(mids))


def test_the_lockstep_graph_reproduces_the_offline_run(spawn, tmp_path: Path) -> None:
    """`--graph sim` (lockstep, control every plant step, perfect sensing) is the paper's loop
    over topics: recorded and analysed, its metrics equal ccr-simulate's for the same run."""
    bindir = Path(sys.executable).parent
    offline = subprocess.run([str(bindir / "ccr-simulate"), "--scenario", "regulation",
                              "--controller", "adaptive", "--duration", "0.3", "--json"],
                             capture_output=True, text=True, timeout=300, check=False)
    assert offline.returncode == 0, offline.stderr[-2000:]
    want = json.loads(offline.stdout)
    exe = bindir / "ccr-experiment"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "ccr_bringup.experiment_cli"]
    out = tmp_path / "runs"
    proc = spawn([*cmd, "--graph", "sim", "--controller", "adaptive", "--duration", "0.3",
                  "--out", str(out), "--quiet", "--timeout", "300"], name="ccr-experiment")
    rc = proc.wait(timeout=420)
    assert rc == 0, proc.output()[-3000:]
    got = json.loads((out / "regulation.json").read_text())["adaptive"]
    # the same arithmetic on both sides up to the last digits; the graph's window may hold
    # one sample more or less at its end
    for key in ("rmse_mm", "tv_e", "tv_s"):
        assert got[key] == pytest.approx(want[key], rel=0.02), (key, got[key], want[key])
    assert got["saturation_events"] == want["saturation_events"]
    assert got["final_error_mm"] == pytest.approx(want["final_error_mm"], abs=0.02)
