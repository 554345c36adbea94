"""ccr-experiment end to end: the rig's graph in simulation, recorded, stopped, analysed."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ccr_bringup.bag_reader import BagReader
from ccr_common.stamps import to_seconds
from ros_helpers import node_command


def test_one_sim_rig_run_is_recorded_and_analysed(spawn, tmp_path: Path) -> None:
    cmd = node_command("ccr-experiment", "ccr_bringup.experiment_cli")
    out = tmp_path / "runs"
    proc = spawn([*cmd, "--controller", "adaptive", "--duration", "4", "--out", str(out),
                  "--quiet", "--timeout", "300"], name="ccr-experiment")
    rc = proc.wait(timeout=420)  # a fresh install compiles the controller's kernels first
    text = proc.output()
    assert rc == 0, text[-3000:]
    assert "exit codes {'recorder': 0, 'sim': 0, 'bridge': 0, 'controller': 0}" in text, text
    assert re.search(r"ccr-experiment: adaptive: \d+\.\d+ s of control", text), text
    assert "paper RMSE" in text and "adaptive" in text
    assert " s sim [" not in text  # no progress bar off a terminal (output to a pipe)
    summary = json.loads((out / "regulation.json").read_text())["adaptive"]
    assert all(math.isfinite(summary[k]) for k in ("rmse_mm", "tv_e", "tv_s", "final_error_mm"))
    assert summary["final_error_mm"] < 10.0  # from ~18 mm; marker noise leaves ~1 mm
    assert (out / "regulation.png").stat().st_size > 10_000
    # how the graph kept time, from the bag: a realtime graph runs at 1 (a loaded machine
    # slips below it, never far above), /clock at 100 Hz, each midpoint answered at most once
    timing = summary["timing"]
    assert 0.5 < timing["real_time_factor"] < 1.02, timing
    assert timing["clock_messages"] > 300 and 0.0 < timing["midpoints_answered"] <= 1.0, timing
    assert "adaptive: real-time factor" in text, text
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
            if run.t[0] <= to_seconds(m.message.header.stamp)
            <= run.t[-1]]
    assert run.t[-1] - run.t[0] >= 4.0 and len(mids) >= 95, (len(mids), run.t[[0, -1]])
    # (on a quiet machine all but a few; with /clock at 1 kHz it was half; two test suites at
    # once on the 2 cores left 77-86 %)
    assert len(run.t) >= 0.75 * len(mids), (len(run.t), len(mids))


def test_forced_progress_shows_the_sim_time_of_control_done(spawn, tmp_path: Path) -> None:
    cmd = node_command("ccr-experiment", "ccr_bringup.experiment_cli")
    proc = spawn([*cmd, "--controller", "nominal", "--duration", "1.5", "--out",
                  str(tmp_path / "runs"), "--quiet", "--timeout", "300", "--progress", "always"],
                 name="ccr-experiment")
    rc = proc.wait(timeout=420)
    text = proc.output()
    assert rc == 0, text[-3000:]
    assert "regulation nominal:" in text and "/1.5 s sim [" in text, text[-3000:]
    assert "regulation nominal: 100%" in text, text[-3000:]


def test_the_lockstep_graph_reproduces_the_offline_run(spawn, tmp_path: Path) -> None:
    """`--graph sim` (lockstep, control every plant step, perfect sensing) is the paper's loop
    over topics: recorded and analysed, its metrics equal ccr-simulate's for the same run."""
    bindir = Path(sys.executable).parent
    offline = subprocess.run([str(bindir / "ccr-simulate"), "--scenario", "regulation",
                              "--controller", "adaptive", "--duration", "0.3", "--json"],
                             capture_output=True, text=True, timeout=300, check=False)
    assert offline.returncode == 0, offline.stderr[-2000:]
    want = json.loads(offline.stdout)
    cmd = node_command("ccr-experiment", "ccr_bringup.experiment_cli")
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


def test_experiment_flags_and_the_truth_of_each_graph(tmp_path: Path) -> None:
    """No graph runs: what ccr-experiment derives from its flags and the launch file."""
    from ccr_bringup.experiment_cli import main
    from ccr_bringup.experiment_plan import bag_path, graph_truth, launch_arguments, study_modes
    from ccr_bringup.launch_cli import resolve_launch_file
    from ccr_bringup.launch_file import LaunchFileError, load_launch
    from ccr_bringup.report import true_parameters
    from ccr_model.config import default_system_path, load_system

    rig = load_launch(resolve_launch_file("sim_rig"))
    assert graph_truth(rig, None, None) == (0.7, 0)  # the launch file's defaults
    assert graph_truth(rig, 0.5, 3) == (0.5, 3)
    hardware = load_launch(resolve_launch_file("hardware"))
    assert graph_truth(hardware, None, None) == (None, None)
    with pytest.raises(LaunchFileError, match="not a simulated graph"):
        graph_truth(hardware, 0.7, None)
    with pytest.raises(LaunchFileError, match="positive"):
        graph_truth(rig, -1.0, None)
    assert study_modes("all", 0.7) == ["adaptive", "nominal", "baseline", "oracle"]
    assert study_modes("all", None) == ["adaptive", "nominal", "baseline"]
    assert study_modes("oracle", 0.7) == ["oracle"]
    np.testing.assert_allclose(true_parameters(0.7),
                               0.7 * load_system(default_system_path()).theta_nominal)
    assert true_parameters(None) is None
    assert true_parameters(0.7, 12).shape == (12,)
    with pytest.raises(ValueError, match="estimate 8 parameters"):
        true_parameters(0.7, 8)
    assert bag_path(tmp_path, "tracking", "oracle", 0, 1).name == "tracking_oracle.mcap"
    assert bag_path(tmp_path, "tracking", "oracle", 2, 5).name == "tracking_oracle_2.mcap"
    # the scale and the seed reach the sim, the scale also the controller's truth
    args = launch_arguments("oracle", "regulation", tmp_path / "b.mcap", 0.6, 11)
    argv = {n.name: n.argv for n in load_launch(resolve_launch_file("sim_rig"), args).nodes}
    assert "inertia_scale:=0.6" in argv["sim"] and "seed:=11" in argv["sim"]
    assert "true_inertia_scale:=0.6" in argv["controller"]
    desc = load_launch(resolve_launch_file("sim"), args)
    assert "inertia_scale:=0.6" in desc.spec("sim").argv
    assert "true_inertia_scale:=0.6" in desc.spec("controller").argv
    # bad flags end before anything starts
    assert main(["--trials", "0", "--out", str(tmp_path / "x")]) == 2
    assert main(["--graph", "hardware", "--inertia-scale", "0.7",
                 "--out", str(tmp_path / "x")]) == 2
    seedless = tmp_path / "seedless.yaml"
    seedless.write_text("nodes:\n  - {name: a, command: [true]}\n")
    assert main(["--graph", str(seedless), "--trials", "2", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def test_trials_vary_the_marker_noise_and_report_mean_and_spread(spawn, tmp_path: Path) -> None:
    """Two short trials of one controller on the rig's graph: each its own seed (different
    marker noise), mean ± std and the true midpoint's errors in the summary, the figure."""
    from ccr_bringup.bag_reader import BagReader

    cmd = node_command("ccr-experiment", "ccr_bringup.experiment_cli")
    out = tmp_path / "runs"
    proc = spawn([*cmd, "--controller", "nominal", "--trials", "2", "--seed", "5",
                  "--duration", "2.5", "--out", str(out), "--quiet", "--timeout", "300"],
                 name="ccr-experiment")
    rc = proc.wait(timeout=420)
    text = proc.output()
    assert rc == 0, text[-3000:]
    assert "nominal trial 1 (seed 6)" in text and "2 trials per controller" in text
    assert "2.33 ± 0.18" in text  # the paper's experimental row beside the means
    summary = json.loads((out / "regulation.json").read_text())
    trials = summary["nominal"]["trials"]
    assert [t["seed"] for t in trials] == [5, 6]
    stats = summary["nominal"]["stats"]
    rmse = [t["rmse_mm"] for t in trials]
    assert stats["rmse_mm"]["mean"] == pytest.approx(sum(rmse) / 2)
    assert stats["rmse_mm"]["std"] == pytest.approx(abs(rmse[0] - rmse[1]) / math.sqrt(2))
    assert stats["rmse_mm"]["n"] == 2
    for t in trials:  # the sim's truth is in the bag; the estimates are judged (1 / 0.7)
        assert math.isfinite(t["true_rmse_mm"]) and math.isfinite(t["true_tail_rmse_mm"])
        assert t["rhoA_error_pct"] == pytest.approx(100.0 * (1.0 / 0.7 - 1.0), rel=1e-6)
    assert summary["_study"]["inertia_scale"] == 0.7
    assert (out / "regulation_trials.png").stat().st_size > 20_000
    assert "true" in (out / "regulation.txt").read_text()
    first = [next(BagReader(out / f"regulation_nominal_{i}.mcap").messages(
        ["/ccr/vicon/markers"])).message for i in (0, 1)]
    a, b = ([(p.x, p.y, p.z) for p in f.positions] for f in first)
    assert a != b  # other seed, other noise
    states = BagReader(out / "regulation_nominal_0.mcap").messages(["/ccr/controller_state"])
    assert all(math.isfinite(s.message.lyapunov) for s in states)  # the controller knew theta


def test_a_run_waits_for_the_graphs_lifecycle_nodes() -> None:
    """No sim starts (no run counts) before every lifecycle node is active."""
    from ccr_bringup.graph_run import RunGate

    class Watch:
        started = 0

        def missing(self, ready: tuple, bag: object = None) -> list[str]:
            return []

        def start_sim(self) -> None:
            self.started += 1

    active = [False]
    watch = Watch()
    gate = RunGate(watch, (), 1.0, active=lambda: active[0])  # type: ignore[arg-type]
    gate.SETTLE = 0.0
    assert not gate() and gate.waiting_for == ["lifecycle nodes active"]
    assert not gate() and watch.started == 0
    active[0] = True
    assert not gate() and gate.wired_at is not None
    assert not gate() and watch.started == 1


def test_a_run_waits_for_the_recorders_matched_subscriptions(tmp_path: Path) -> None:
    """A subscription in the ROS graph is not yet matched to its publishers: with the bag
    given, the wiring also wants the recorder's status (of that bag) to show the matches, and
    the controller's to show its commands' writer matched to every subscriber of them."""
    from ccr_bringup.graph_run import RunGate
    from ccr_bringup.graph_watch import GraphWatch

    bag = tmp_path / "run.mcap"
    watch = GraphWatch("/")
    try:
        assert f"the status of ccr_recorder recording {bag}" in watch.missing((), bag)
        assert not any("ccr_recorder recording" in m for m in watch.missing(()))
        watch.recorder_values[str(tmp_path / "other.mcap")] = {}  # another run's recorder
        assert f"the status of ccr_recorder recording {bag}" in watch.missing((), bag)
        watch.recorder_values[str(bag)] = {"publishers /ccr/controller_state": "1",
                                           "publishers /ccr/tendon_command": "0"}
        missing = watch.missing((), bag)
        assert ("ccr_recorder matched to 1 publisher(s) of /ccr/tendon_command (0 so far)"
                in missing), missing
        assert not any("matched to 1 publisher(s) of /ccr/controller_state" in m
                       for m in missing), missing
        assert "this node matched to the publisher of /ccr/controller_state" in missing
        # the controller's command writer must have matched each subscriber the graph shows
        from ccr_msgs.msg import TendonCommand

        assert "the status of ccr_controller" in missing
        watch._node.create_subscription(TendonCommand, "/ccr/tendon_command",
                                        lambda _m: None, 10)
        watch.controller_values = {"command_subscribers": "0"}
        assert ("ccr_controller matched to 1 subscriber(s) of /ccr/tendon_command (0 so far)"
                in watch.missing((), bag))
        watch.controller_values = {"command_subscribers": "1"}
        assert not any("ccr_controller" in m for m in watch.missing((), bag))
        watch.reset()  # the next run waits for its own recorder's status
        assert f"the status of ccr_recorder recording {bag}" in watch.missing((), bag)
        assert "the status of ccr_controller" in watch.missing((), bag)
    finally:
        watch.close()

    class Watch:
        def __init__(self) -> None:
            self.asked: list[object] = []

        def missing(self, ready: tuple, bag: object = None) -> list[str]:
            self.asked.append(bag)
            return []

    stub = Watch()
    RunGate(stub, (), 1.0, bag=bag)()  # type: ignore[arg-type]
    assert stub.asked == [bag]


def test_the_watch_takes_the_first_and_latest_controller_states_off_its_executor() -> None:
    """GraphWatch counts the controller's run from the stamps of its first and latest states:
    a burst of states (the lockstep graph sends thousands a second) gives exactly those two,
    and its executor is never woken for one (each wake-up cost this process half a core)."""
    import time

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from ccr_bringup.graph_run import RunGate
    from ccr_bringup.graph_watch import STATE_QUEUE, GraphWatch
    from ccr_common import topics
    from ccr_msgs.msg import ControllerState

    watch = GraphWatch("/")
    context = rclpy.Context()
    rclpy.init(context=context)
    node = None
    try:
        spun = [sub for n in watch._executor.get_nodes() for sub in n.subscriptions]  # noqa: SLF001
        assert watch._states not in spun  # noqa: SLF001
        node = rclpy.create_node("fake_controller", context=context)
        pub = node.create_publisher(ControllerState, topics.CONTROLLER_STATE, QoSProfile(
            depth=STATE_QUEUE, reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 10.0
        while watch._states.get_publisher_count() == 0 or pub.get_subscription_count() == 0:  # noqa: SLF001
            assert time.monotonic() < deadline, "the watch never matched the publisher"
            time.sleep(0.05)
        time.sleep(RunGate.SETTLE)  # as a run does: each end of a match completes on its own
        assert watch.elapsed() == -1.0 and watch.first_update is None
        msg = ControllerState()
        n = 600
        for k in range(n):
            msg.header.stamp.sec, msg.header.stamp.nanosec = 2, 350_000 * k
            pub.publish(msg)
        last = 2.0 + 350e-6 * (n - 1)
        deadline = time.monotonic() + 10.0
        while abs(watch.last_update - last) > 1e-12:
            assert time.monotonic() < deadline, (watch.first_update, watch.last_update)
            time.sleep(0.02)
        assert watch.first_update == pytest.approx(2.0, abs=1e-12)
        assert watch.elapsed() == pytest.approx(350e-6 * (n - 1), abs=1e-9)
        watch.reset()
        assert watch.first_update is None and watch.elapsed() == -1.0
    finally:
        if node is not None:  # before the context: a later test's peers must not see it
            node.destroy_node()
        rclpy.shutdown(context=context)
        watch.close()


def test_a_closed_watch_leaves_the_graph_of_a_peer_that_saw_it(ros_domain_id) -> None:
    """After close() neither of the watch's nodes nor its subscription is left in another
    participant's graph (a rig started next in the domain saw a closed watch's subscription
    on the un-namespaced controller states)."""
    import time

    from ccr_bringup.graph_watch import WATCH_NODE, GraphWatch
    from ccr_bringup.recording import TAKER_SUFFIX
    from ccr_common import topics
    from ros_helpers import RosPeer

    peer = RosPeer("ccr_watch_test_peer")
    try:
        def seen() -> tuple[set[str], int]:
            nodes = {n for n, _ in peer.node.get_node_names_and_namespaces()}
            return ({n for n in nodes if n.startswith(WATCH_NODE)},
                    peer.node.count_subscribers("/" + topics.CONTROLLER_STATE))

        watch = GraphWatch("/")
        try:
            deadline = time.monotonic() + 10.0
            while seen() != ({WATCH_NODE, WATCH_NODE + TAKER_SUFFIX}, 1):
                assert time.monotonic() < deadline, seen()
                time.sleep(0.05)
        finally:  # closed even when the wait fails, or it is left for the tests after it
            watch.close()
        deadline = time.monotonic() + 3.0
        while seen() != (set(), 0):
            assert time.monotonic() < deadline, seen()
            time.sleep(0.05)
    finally:
        peer.close()


def test_a_bag_without_the_first_update_is_named_and_a_dead_worker_redone() -> None:
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    from ccr_bringup.analysis_pool import job_result
    from ccr_bringup.graph_run import missed_start

    assert missed_start(0.36, 0.36) == "" and missed_start(0.36, None) == ""
    assert missed_start(0.30, 0.36) == ""  # this node missed one the recorder has
    assert "the recorder missed the first updates" in missed_start(0.40, 0.36)
    dead: Future = Future()
    dead.set_exception(BrokenProcessPool("gone"))
    assert job_result(dead, lambda a, b=0: a + b, 1, b=2) == 3
    failed: Future = Future()
    failed.set_exception(ValueError("bad bag"))
    with pytest.raises(ValueError, match="bad bag"):
        job_result(failed, lambda: None)


def test_a_run_is_stopped_only_after_the_drain_time_past_its_duration() -> None:
    """Reaching `duration` does not stop the graph at once: the recorder gets DRAIN s more."""
    import time

    from ccr_bringup.graph_run import RunGate

    class Watch:
        t = 0.0

        def elapsed(self) -> float:
            return self.t

    watch = Watch()
    gate = RunGate(watch, (), 1.0)  # type: ignore[arg-type]
    gate.started = True
    gate.DRAIN = 0.2
    assert not gate()
    watch.t = 1.0
    start = time.monotonic()
    assert not gate()  # reached: the drain begins
    while not gate():
        assert time.monotonic() - start < 2.0
    assert time.monotonic() - start >= 0.2
