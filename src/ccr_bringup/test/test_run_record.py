"""Runs as arrays: from ccr-simulate's .npz and from ccr_msgs messages; figures."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from ccr_bringup.figures import plot_runs
from ccr_bringup.run_record import RunRecordError, from_messages, from_npz
from ccr_common.stamps import set_ns, set_seconds
from ccr_controller.metrics import run_metrics


def _messages(n: int):
    from geometry_msgs.msg import Point, Vector3

    from ccr_msgs.msg import ControllerState, TendonCommand

    rng = np.random.default_rng(3)
    states, commands, truth = [], [], []
    for k in range(n):
        ns = 5_000_000_000 + 40_000_000 * k
        e = rng.normal(scale=1e-3, size=3)
        x_d = np.array([0.3145, 0.0182, 0.3316])
        x = x_d - e
        st = ControllerState()
        set_ns(st.header.stamp, ns)
        st.mode = "adaptive"
        st.x, st.x_desired = Point(x=x[0], y=x[1], z=x[2]), Point(x=x_d[0], y=x_d[1], z=x_d[2])
        st.error = Vector3(x=e[0], y=e[1], z=e[2])
        st.theta_hat = [1.0 + 0.01 * k, 2.0]
        st.lyapunov = 1.0 / (k + 1)
        c = TendonCommand()
        set_ns(c.header.stamp, ns)
        c.names = ["u1", "u2", "u3"]
        c.tension = [float(k), 20.0, -1.0]
        c.displacement = [1e-4 * k, 2e-4, 0.0]
        c.saturated = [False, k % 3 == 0, False]
        states.append(st)
        commands.append(c)
        truth.append((e, c.displacement, c.saturated))
    return states, commands, truth


def test_messages_pair_by_stamp_and_held_repeats_count_once() -> None:
    states, commands, truth = _messages(12)
    # a held command repeats the stamp of the one it holds; a stray command has no state
    held = [commands[5]] * 4
    from ccr_msgs.msg import TendonCommand

    stray = TendonCommand()
    set_ns(stray.header.stamp, 1)
    stray.tension, stray.displacement, stray.saturated = [9.0] * 3, [9.0] * 3, [True] * 3
    run = from_messages(states[::-1], [stray, *commands[:6], *held, *commands[6:]], "r")
    assert len(run.t) == 12 and np.all(np.diff(run.t) > 0)
    assert run.t[0] == pytest.approx(5.0) and run.mode == "adaptive"
    e = np.array([t[0] for t in truth])
    S = np.array([t[1] for t in truth])
    sat = np.array([t[2] for t in truth])
    np.testing.assert_array_equal(run.e, e)
    np.testing.assert_array_equal(run.S, S)
    # time counts from the first update (the controller's reference start), not the stamps'
    # origin: the tail (t >= 2 s) of a run that starts at sim time 5 s is its last part
    assert run.t0 == pytest.approx(5.0)
    assert run.metrics() == run_metrics(e, S, sat, t=run.t - 5.0, theta_hat=run.theta_hat)
    assert run.metrics()["tail_rmse_mm"] is None  # 12 updates span 0.44 s
    assert run.metrics()["saturation_events"] == 4  # k = 0, 3, 6, 9 on u2
    np.testing.assert_allclose(run.x + run.e, run.x_d, atol=1e-15)
    late = run.window(5.2)
    assert len(late.t) == 7 and late.t[0] == pytest.approx(5.2)
    middle = run.window(5.1, 5.3)
    assert len(middle.t) == 5 and middle.t[-1] == pytest.approx(5.28)
    with pytest.raises(RunRecordError, match="no controller update"):
        from_messages(states, [stray], "lonely")


def test_npz_of_ccr_simulate_gives_its_own_metrics(tmp_path: Path) -> None:
    exe = Path(sys.executable).parent / "ccr-simulate"
    out = tmp_path / "run.npz"
    done = subprocess.run([str(exe), "--scenario", "regulation", "--controller", "adaptive",
                           "--duration", "0.3", "--output", str(out), "--json"],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    printed = json.loads(done.stdout)
    run = from_npz(out)
    m = run.metrics()
    for key in ("rmse_mm", "tv_e", "tv_s", "saturation_events", "final_error_mm"):
        assert m[key] == pytest.approx(printed[key], rel=1e-12, abs=1e-12), key
    assert run.label == "run" and run.mode == "adaptive" and run.theta_hat.shape[1] == 12
    png = plot_runs([run, run.window(0.1)], tmp_path / "fig.png", title="test")
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(RunRecordError, match="bad.npz"):
        from_npz(tmp_path / "bad.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(RunRecordError, match="missing arrays"):
        from_npz(tmp_path / "other.npz")


def test_ccr_analyze_prints_the_table_and_json(tmp_path: Path) -> None:
    from ccr_bringup.analyze_cli import main

    exe = Path(sys.executable).parent / "ccr-simulate"
    done = subprocess.run([str(exe), "--scenario", "regulation", "--controller", "all",
                           "--duration", "0.2", "--output", str(tmp_path / "reg.npz"), "--json"],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    printed = json.loads(done.stdout)
    files = [str(tmp_path / f"reg_{m}.npz") for m in ("adaptive", "baseline", "nominal")]

    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main([*files, "--json"]) == 0
    got = json.loads(buf.getvalue())
    for mode in ("adaptive", "baseline", "nominal"):
        assert got[mode]["rmse_mm"] == pytest.approx(printed[mode]["rmse_mm"], rel=1e-12)
        assert got[mode]["saturation_events"] == printed[mode]["saturation_events"]
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main([*files, "--scenario", "regulation", "--skip", "0.1",
                     "--figure", str(tmp_path / "f.svg")]) == 0
    text = buf.getvalue()
    assert "paper RMSE" in text and "2.03" in text and (tmp_path / "f.svg").exists()
    row = next(line for line in text.splitlines() if line.startswith("adaptive "))
    skipped = from_npz(files[0]).window(0.1).metrics()
    assert float(row.split()[1]) == pytest.approx(skipped["rmse_mm"], abs=6e-4)
    assert main([str(tmp_path / "missing.mcap")]) == 2
    assert main([str(tmp_path / "run.txt")]) == 2


@pytest.mark.parametrize("namespace", ["", "/rig2", "/lab/ccr"])
def test_a_bag_of_controller_messages_reads_as_the_same_run(tmp_path: Path,
                                                            namespace: str) -> None:
    """Recorded without a namespace or in one: the topics are found by relative name."""
    from rclpy.serialization import serialize_message

    from ccr_bringup.bag_writer import BagWriter
    from ccr_bringup.run_record import from_bag, load_run

    states, commands, _ = _messages(20)
    with BagWriter(tmp_path / "run.mcap") as w:
        for k, (st, c) in enumerate(zip(states, commands, strict=True)):
            t = 1_000_000 * k
            w.write(f"{namespace}/ccr/tendon_command", "ccr_msgs/msg/TendonCommand",
                    serialize_message(c), t, t)
            w.write(f"{namespace}/ccr/controller_state", "ccr_msgs/msg/ControllerState",
                    serialize_message(st), t + 1, t + 1)
    direct = from_messages(states, commands, "direct")
    run = from_bag(tmp_path / "run.mcap")
    assert run.label == "run" and run.mode == "adaptive" and len(run.t) == 20
    for key in ("t", "x", "x_d", "e", "u", "S", "saturated", "theta_hat", "V"):
        np.testing.assert_array_equal(getattr(run, key), getattr(direct, key), err_msg=key)
    assert load_run(tmp_path / "run.mcap").metrics() == direct.metrics()
    (tmp_path / "torn.mcap").write_bytes((tmp_path / "run.mcap").read_bytes()[:40])
    with pytest.raises(RunRecordError):
        from_bag(tmp_path / "torn.mcap")


def test_a_bag_of_two_namespaces_asks_which(tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message

    from ccr_bringup.bag_writer import BagWriter
    from ccr_bringup.run_record import from_bag

    states, commands, _ = _messages(3)
    with BagWriter(tmp_path / "two.mcap") as w:
        for ns in ("/rig_a", "/rig_b"):
            w.write(f"{ns}/ccr/controller_state", "ccr_msgs/msg/ControllerState",
                    serialize_message(states[0]), 1, 1)
    with pytest.raises(RunRecordError, match=r"two.mcap: .*several namespaces.*/rig_a/ccr/"):
        from_bag(tmp_path / "two.mcap")


def _plant_states(t: np.ndarray, midpoints: np.ndarray) -> list:
    from geometry_msgs.msg import Point

    from ccr_msgs.msg import PlantState

    out = []
    for tk, xk in zip(t, midpoints, strict=True):
        ps = PlantState()
        set_seconds(ps.header.stamp, tk)
        ps.midpoint = Point(x=float(xk[0]), y=float(xk[1]), z=float(xk[2]))
        ps.q, ps.qdot = [0.0] * 4, [0.0] * 4
        out.append(ps)
    return out


def test_true_midpoint_errors_come_from_the_plant_state_stream(tmp_path: Path) -> None:
    """The sim's ground truth, sampled at 100 Hz while the controller updates at 25 Hz: the
    true midpoint's RMSE over the controller's run, its tail from the first update + 2 s."""
    from rclpy.serialization import serialize_message

    from ccr_bringup.bag_writer import BagWriter
    from ccr_bringup.run_record import from_bag, true_midpoint_metrics

    states, commands, _ = _messages(100)  # updates at 5.00 ... 8.96 s, x_d constant
    x_d = np.array([0.3145, 0.0182, 0.3316])
    # plant at 100 Hz from 4.5 s (before the controller's first update) to 9.5 s (after its
    # last): true error 3 mm along x before t = 7 s (2 s after the first update), 1 mm after
    tp = 4.5 + 0.01 * np.arange(501)
    err = np.where(tp < 7.0 - 1e-9, 3e-3, 1e-3)
    xp = x_d - np.outer(err, [1.0, 0.0, 0.0])
    plant = _plant_states(tp[::-1], xp[::-1])  # any order: sorted by stamp
    run = from_messages(states, commands, "r", plant)
    np.testing.assert_allclose(run.plant_t, tp)
    m = run.metrics()
    inside = (tp >= 5.0 - 1e-9) & (tp <= 8.96 + 1e-9)
    want = np.sqrt(np.mean((1e3 * err[inside]) ** 2))
    assert m["true_rmse_mm"] == pytest.approx(want, rel=1e-9)
    assert m["true_tail_rmse_mm"] == pytest.approx(1.0, rel=1e-9)
    assert m["true_final_error_mm"] == pytest.approx(1.0, rel=1e-9)
    assert 1.0 < want < 3.0
    # the measured errors (1 mm noise) are the controller's, untouched by the truth
    assert m["rmse_mm"] == from_messages(states, commands, "r").metrics()["rmse_mm"]
    # a window keeps both streams and the time origin
    late = run.window(7.5)
    assert late.t0 == run.t0 and late.plant_t[0] >= 7.5
    assert late.metrics()["true_rmse_mm"] == pytest.approx(1.0, rel=1e-9)
    # x_d is interpolated between updates: a ramp reference is followed exactly
    t = np.linspace(0.0, 4.0, 101)
    ramp = np.column_stack([0.01 * t, np.zeros_like(t), np.zeros_like(t)])
    tq = np.linspace(0.0, 4.0, 401)
    exact = np.column_stack([0.01 * tq - 2e-3, np.zeros_like(tq), np.zeros_like(tq)])
    got = true_midpoint_metrics(t, ramp, tq, exact)
    assert got["true_rmse_mm"] == pytest.approx(2.0, rel=1e-9)
    assert true_midpoint_metrics(t, ramp, tq + 10.0, exact)["true_rmse_mm"] is None
    # through a bag: the recorder's topics give the same run
    with BagWriter(tmp_path / "run.mcap") as w:
        for k, (st, c) in enumerate(zip(states, commands, strict=True)):
            w.write("/ccr/tendon_command", "ccr_msgs/msg/TendonCommand", serialize_message(c),
                    2 * k, 2 * k)
            w.write("/ccr/controller_state", "ccr_msgs/msg/ControllerState",
                    serialize_message(st), 2 * k + 1, 2 * k + 1)
        for k, ps in enumerate(plant):
            w.write("/ccr/plant_state", "ccr_msgs/msg/PlantState", serialize_message(ps),
                    1000 + k, 1000 + k)
    assert from_bag(tmp_path / "run.mcap").metrics() == m


def test_ccr_analyze_judges_estimates_against_the_true_inertia_scale(tmp_path: Path) -> None:
    from ccr_bringup.analyze_cli import main

    exe = Path(sys.executable).parent / "ccr-simulate"
    done = subprocess.run([str(exe), "--scenario", "regulation", "--controller", "nominal",
                           "--duration", "0.1", "--output", str(tmp_path / "n.npz")],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    run = str(tmp_path / "n.npz")
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main([run, "--json"]) == 0
    assert json.loads(buf.getvalue())["nominal"]["rhoA_error_pct"] is None  # truth unknown
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main([run, "--json", "--true-inertia-scale", "0.7"]) == 0
    got = json.loads(buf.getvalue())["nominal"]
    # the nominal controller keeps theta_nominal: 1 / 0.7 of the truth
    assert got["rhoA_error_pct"] == pytest.approx(100.0 * (1.0 / 0.7 - 1.0), rel=1e-9)
    assert got["rhoA_ratio"] == pytest.approx([1.0 / 0.7] * 3, rel=1e-9)
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main([run, "--true-inertia-scale", "0.7"]) == 0
    assert "1.429/1.429/1.429" in buf.getvalue() and "inertia scale 0.7" in buf.getvalue()
    assert main([run, "--true-inertia-scale", "-1"]) == 2
    assert main([run, "--true-inertia-scale", "nan"]) == 2
