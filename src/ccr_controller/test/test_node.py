"""ccr_controller_node in its own process: scripted streams in, commands out, hold, bad files."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ccr_model.state import ChainState
from ccr_model.task import task
from ros_helpers import venv_bin, wait_until

NODE_ARGS = ["--ros-args", "--params-file"]
#: start-up includes the warm-up of the compiled model: about a minute on a fresh install
READY_TIMEOUT = 180.0
REST = np.array([0.3145, 0.0, 0.350932])  # the shipped rig's zero-tension midpoint (approx.)


def node_cmd(params: Path) -> list[str]:
    script = venv_bin() / "ccr_controller_node"
    head = [str(script)] if script.exists() else [sys.executable, "-m", "ccr_controller.node"]
    return [*head, *NODE_ARGS, str(params)]


def write_params(path: Path, **overrides) -> Path:
    # the paper's scheme with gains for its projected task inverse (P J^+)
    p = {"mode": "adaptive", "state_source": "model", "scenario": "regulation", "scheme": "paper",
         "gains": {"lambda": [9.0e3, 4.5e2, 2.25e3], "ks": [1.0e-4], "gamma": [1.0e-4]},
         "model_dt": 4.0e-3, "measurement_period": 0.04, "midpoint_timeout": 0.3,
         "watchdog_rate": 20.0}
    p.update(overrides)
    path.write_text(yaml.safe_dump({"ccr_controller": {"ros__parameters": p}}))
    return path


class Probe:
    """An in-process test node: publishes midpoints / plant states, records what comes back."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped

        from ccr_common import topics
        from ccr_msgs.msg import ControllerState, PlantState, TendonCommand

        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node("controller_probe")
        self.PointStamped, self.PlantState = PointStamped, PlantState
        self.pub_mid = self.node.create_publisher(PointStamped, topics.MIDPOINT, 10)
        self.pub_plant = self.node.create_publisher(PlantState, topics.PLANT_STATE, 10)
        self.commands: list = []
        self.states: list = []
        self.diags: list = []
        self.node.create_subscription(TendonCommand, topics.TENDON_COMMAND,
                                      lambda m: self.commands.append((time.monotonic(), m)), 50)
        self.node.create_subscription(ControllerState, topics.CONTROLLER_STATE,
                                      self.states.append, 50)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.diags.append, 50)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.005)

    def spin_until(self, predicate, timeout: float, what: str) -> None:
        def step() -> bool:
            self.rclpy.spin_once(self.node, timeout_sec=0.01)
            return predicate()
        wait_until(step, timeout, interval=0.0, what=what)

    @staticmethod
    def stamp(msg, t: float) -> None:
        msg.header.stamp.sec = int(t)
        msg.header.stamp.nanosec = int(round((t - int(t)) * 1e9))

    def midpoint(self, t: float, x) -> None:
        m = self.PointStamped()
        self.stamp(m, t)
        m.header.frame_id = "world"
        m.point.x, m.point.y, m.point.z = (float(v) for v in x)
        self.pub_mid.publish(m)

    def plant_state(self, t: float, q, qd) -> None:
        m = self.PlantState()
        self.stamp(m, t)
        m.q = [float(v) for v in q]
        m.qdot = [float(v) for v in qd]
        self.pub_plant.publish(m)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.shutdown()


def t_of(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


@pytest.fixture
def probe():
    p = Probe()
    yield p
    p.close()


def test_model_source_answers_holds_and_refuses_nan(spawn, probe, tmp_path: Path) -> None:
    proc = spawn(node_cmd(write_params(tmp_path / "ok.yaml")), name="controller")
    proc.wait_for_output(r"ccr_controller_node ready", timeout=READY_TIMEOUT)
    probe.spin_until(lambda: probe.pub_mid.get_subscription_count() > 0, 20, "discovery")
    probe.spin_until(lambda: any(d.status and "missing" in d.status[0].message
                                 for d in probe.diags), 10, "missing-midpoint diagnostics")
    stamps = [100.0 + 0.04 * k for k in range(12)]
    for t in stamps:
        probe.midpoint(t, REST)
        probe.spin(0.04)
    # command and state travel on separate topics: wait for both of the last sample
    probe.spin_until(lambda: any(abs(t_of(m) - stamps[-1]) < 1e-6 for _, m in probe.commands)
                     and any(abs(t_of(s) - stamps[-1]) < 1e-6 for s in probe.states),
                     10, "the command and state of the last sample")
    answered = {round(t_of(m), 6): m for _, m in probe.commands
                if any(abs(t_of(m) - t) < 1e-6 for t in stamps)}
    assert len(answered) >= 10, sorted(answered)  # one command per sample (best effort in)
    for m in answered.values():
        assert list(m.names) == ["u1", "u2", "u3"]
        assert all(math.isfinite(v) and abs(v) <= 20.0 for v in m.tension)
        assert all(math.isfinite(v) for v in m.displacement) and len(m.saturated) == 3
    ordered = [answered[k] for k in sorted(answered)]
    # the target is 18.2 mm in +y: the model pulls u2 and its displacement grows
    assert ordered[-1].displacement[1] > ordered[0].displacement[1] > 0.0
    st = [s for s in probe.states if abs(t_of(s) - stamps[-1]) < 1e-6]
    assert st and st[0].mode == "adaptive" and len(st[0].theta_hat) == 12 and len(st[0].s) == 16
    assert st[0].error.y == pytest.approx(st[0].x_desired.y - REST[1], abs=1e-12)
    assert st[0].x_desired.y == pytest.approx(0.0182, abs=1e-9)
    assert st[0].error_norm == pytest.approx(math.dist((0, 0, 0), (st[0].error.x, st[0].error.y,
                                                                   st[0].error.z)), rel=1e-12)
    # a NaN sample is refused: no NaN goes out, the node keeps running
    n_before = len(probe.commands)
    probe.midpoint(stamps[-1] + 0.04, [float("nan"), 0.0, 0.35])
    proc.wait_for_output(r"input refused: midpoint: non-finite", timeout=5)
    # stale: no more samples; the last command is held and republished, WARN on /diagnostics
    last = ordered[-1]
    probe.spin_until(lambda: any(d.status and "stale" in d.status[0].message
                                 for d in probe.diags), 5, "stale diagnostics")
    t_stale = time.monotonic()
    probe.spin(1.0)
    held = [m for w, m in probe.commands[n_before:] if w > t_stale]
    assert len(held) >= 8, len(held)  # about 20 Hz; a loaded machine may lose a few
    for m in held:
        assert list(m.tension) == list(last.tension)
        assert list(m.displacement) == list(last.displacement)
        # stamped as the command it repeats: a fresh stamp would pass for a lockstep answer
        assert t_of(m) == pytest.approx(t_of(last), abs=1e-9)
    warn = [d.status[0] for d in probe.diags if d.status and "stale" in d.status[0].message]
    from diagnostic_msgs.msg import DiagnosticStatus

    assert warn[-1].level == DiagnosticStatus.WARN
    assert proc.returncode is None
    for _, m in probe.commands:
        assert all(math.isfinite(v) for v in (*m.tension, *m.displacement))


def test_plant_source_answers_each_plant_state(spawn, probe, tmp_path: Path) -> None:
    from ccr_model import config, statics

    chain = config.load_system(config.default_system_path())
    q = statics.solve_equilibrium(chain).q
    params = write_params(tmp_path / "plant.yaml", state_source="plant",
                          gains={"lambda": [9e5, 4.5e4, 2.25e5], "ks": [1e-3], "gamma": [1e-4]},
                          true_inertia_scale=0.7)
    proc = spawn(node_cmd(params), name="controller")
    proc.wait_for_output(r"ccr_controller_node ready", timeout=READY_TIMEOUT)
    probe.spin_until(lambda: probe.pub_plant.get_subscription_count() > 0
                     and probe.pub_mid.get_subscription_count() > 0, 20, "discovery")
    x = task(chain, ChainState(chain, q)).x
    # discovery can drop the very first samples: warm up until one pair is answered
    for k in range(100):
        probe.plant_state(4.0 + 1e-3 * k, q, np.zeros(chain.n))
        probe.midpoint(4.0 + 1e-3 * k, x)
        probe.spin(0.05)
        if probe.commands:
            break
    assert probe.commands, "no command for any warm-up pair"
    probe.spin(0.2)
    stamps = [5.0 + 3.5e-4 * k for k in range(6)]
    for t in stamps:
        probe.plant_state(t, q, np.zeros(chain.n))  # arrives first: waits for its midpoint
        probe.midpoint(t, x)
        probe.spin(0.03)
    probe.spin_until(lambda: any(abs(t_of(m) - stamps[-1]) < 1e-9 for _, m in probe.commands)
                     and any(abs(t_of(s) - stamps[0]) < 1e-9 for s in probe.states),
                     10, "the command of the last plant state and the state of the first")
    got = sorted({round(t_of(m), 9) for _, m in probe.commands
                  if any(abs(t_of(m) - t) < 1e-9 for t in stamps)})
    assert len(got) == len(stamps)
    first = next(s for s in probe.states if abs(t_of(s) - stamps[0]) < 1e-9)
    # at rest: s = -qdot_r; the update asks u2 for the full +y pull (saturated)
    cmd0 = next(m for _, m in probe.commands if abs(t_of(m) - stamps[0]) < 1e-9)
    assert cmd0.tension[1] == pytest.approx(20.0) and cmd0.saturated[1]
    assert math.isfinite(first.lyapunov) and first.lyapunov > 0  # true inertia known here
    assert first.error.y == pytest.approx(0.0182 - x[1], abs=1e-12)


@pytest.mark.parametrize(("override", "name"), [
    ({"gains": {"ks": [-1.0]}}, "gains.ks"),
    ({"gains": {"lambda": [1.0, 2.0]}}, "gains.lambda"),
    ({"tension_bund": 20.0}, "tension_bund"),
    ({"mode": "fuzzy"}, "mode"),
    ({"midpoint_timeout": -0.1}, "midpoint_timeout"),
    ({"scenario": "trajectory"}, "trajectory_file"),
])
def test_bad_parameter_file_is_refused(spawn, tmp_path: Path, override: dict, name: str) -> None:
    proc = spawn(node_cmd(write_params(tmp_path / "bad.yaml", **override)), name="controller")
    rc = proc.wait(timeout=60)
    out = proc.output()
    assert rc == 2, out
    assert f"invalid parameters: parameter '{name}'" in out, out


def test_sigint_while_updating_ends_cleanly(spawn, probe, tmp_path: Path) -> None:
    """SIGINT in the middle of 25 Hz model-source updates (compiled model periods): exit 0,
    no traceback: an interrupt raised inside the compiled period must not end in SystemError."""
    import signal

    proc = spawn(node_cmd(write_params(tmp_path / "ok.yaml")), name="controller")
    proc.wait_for_output(r"ccr_controller_node ready", timeout=READY_TIMEOUT)
    probe.spin_until(lambda: probe.pub_mid.get_subscription_count() > 0, 20, "discovery")
    t = 200.0
    for _ in range(2):
        n0 = len(probe.commands)
        end = time.monotonic() + 10.0
        while len(probe.commands) < n0 + 5:  # updates are running
            assert time.monotonic() < end, "no updates"
            t += 0.04
            probe.midpoint(t, REST)
            probe.spin(0.04)
    proc.send_signal_group(signal.SIGINT)
    for _ in range(5):  # keep it busy while it stops
        t += 0.04
        probe.midpoint(t, REST)
        probe.spin(0.02)
    rc = proc.wait(timeout=20)
    out = proc.output()
    assert rc == 0, out[-3000:]
    assert "Traceback" not in out and "SystemError" not in out, out[-3000:]


def test_model_source_measures_its_delay_and_reports_its_timing(spawn, probe,
                                                               tmp_path: Path) -> None:
    """The shipped scheme (two_dof): each command answers its midpoint with the same stamp,
    to the nanosecond at epoch stamps; the applier's ccr/command_applied reports (here 50 ms
    after each stamp) become the delay estimate, and the horizon is the period plus it plus
    the servo lag; ccr/loop_timing says so per update and counts a midpoint that never came;
    /diagnostics carries the update times."""
    import rclpy  # noqa: F401 - the probe's context

    from ccr_common import stamps, topics
    from ccr_msgs.msg import CommandApplied, LoopTiming

    params = tmp_path / "two_dof.yaml"
    params.write_text(yaml.safe_dump({"ccr_controller": {"ros__parameters": {
        "state_source": "model", "scenario": "regulation", "mode": "nominal",
        "delay": {"window": 3, "initial": 0.02, "servo_lag": 0.03},
        "midpoint_timeout": 5.0, "watchdog_rate": 20.0}}}))
    timings: list = []
    probe.node.create_subscription(LoopTiming, topics.LOOP_TIMING, timings.append, 50)
    applied = probe.node.create_publisher(CommandApplied, topics.COMMAND_APPLIED, 10)
    proc = spawn(node_cmd(params), name="controller")
    proc.wait_for_output(r"ccr_controller_node ready", timeout=READY_TIMEOUT)
    probe.spin_until(lambda: probe.pub_mid.get_subscription_count() > 0
                     and applied.get_subscription_count() > 0, 20, "discovery")
    base = 1_795_000_000_123_456_789  # ns: a system-clock stamp, beyond float seconds' ns
    sent = []
    for k in range(12):
        if k == 8:
            continue  # a midpoint that never comes: skipped
        ns = base + 40_000_000 * k
        from geometry_msgs.msg import PointStamped

        m = PointStamped()
        stamps.set_ns(m.header.stamp, ns)
        m.point.x, m.point.y, m.point.z = (float(v) for v in REST)
        sent.append(ns)

        def answered(ns=ns) -> bool:
            return any(stamps.to_ns(c.header.stamp) == ns for _, c in probe.commands)
        # the first midpoint is sent again while unanswered: a best-effort reader that has not
        # yet matched the writer the writer already sees drops it (a repeat of one it took
        # would count as skipped, hence only while nothing came back for seconds)
        for attempt in range(3 if k == 0 else 1):
            probe.pub_mid.publish(m)
            try:
                probe.spin_until(answered, 3.0 if k == 0 else 10.0,
                                 f"the command of stamp {ns}")
                break
            except TimeoutError:
                if attempt == 2 or k > 0:
                    raise
        report = CommandApplied()
        stamps.set_ns(report.header.stamp, ns)
        stamps.set_ns(report.applied, ns + 50_000_000)
        applied.publish(report)
        probe.spin(0.02)
    answered = {stamps.to_ns(c.header.stamp) for _, c in probe.commands}
    assert set(sent) <= answered  # every stamp copied exactly
    probe.spin_until(lambda: len(timings) >= len(sent), 10, "a loop timing per update")
    last = timings[-1]
    assert stamps.to_ns(last.header.stamp) == sent[-1]
    assert last.delay_estimate == pytest.approx(0.05, abs=1e-9)
    assert last.horizon == pytest.approx(0.04 + 0.05 + 0.03, abs=1e-9)
    assert last.skipped_inputs == 1
    assert 0.0 < last.compute_time < 1.0
    probe.spin_until(lambda: any(d.status and any(kv.key == "update_median_ms"
                                                  for kv in d.status[0].values)
                                 for d in probe.diags), 5, "update times on /diagnostics")
    values = {kv.key: kv.value for kv in next(
        d for d in reversed(probe.diags)
        if d.status and any(kv.key == "skipped_inputs" for kv in d.status[0].values)
    ).status[0].values}
    assert values["skipped_inputs"] == "1" and float(values["delay_estimate_s"]) == 0.05
