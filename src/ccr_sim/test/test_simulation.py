"""The ROS-free simulation core: parameters, start state, schedule, lockstep gate, pacing."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from ccr_common.params import ParameterError, load_param_file
from ccr_model.plant import Plant
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task
from ccr_sim.lockstep import LockstepGate
from ccr_sim.pacing import Pacer, RtfMeter
from ccr_sim.params import DEFAULTS, NODE_NAME, SimParams, default_param_file
from ccr_sim.schedule import RateStream
from ccr_sim.simulation import Simulation


def make_sim(chain, true_start, **params) -> Simulation:
    return Simulation(SimParams.from_mapping(params), chain=chain, q_start=true_start)


# ------------------------------------------------------------------ parameters
def test_sim_yaml_holds_exactly_the_code_defaults() -> None:
    values = load_param_file(default_param_file(), NODE_NAME)
    assert values == DEFAULTS
    SimParams.from_mapping(values)


@pytest.mark.parametrize("key,value,expected", [
    ("dt", -1e-3, "'dt'"),
    ("dt", 0.5, "'dt'"),
    ("integrator", "leapfrog", "'integrator'"),
    ("actuation_mode", "torque", "'actuation_mode'"),
    ("timing_mode", "fast", "'timing_mode'"),
    ("marker_occlusion_probability", 1.5, "'marker_occlusion_probability'"),
    ("world_to_vicon", [0.0, 0.0], "'world_to_vicon'"),
    ("marker_set_file", 3, "'marker_set_file'"),
    ("marker_set_file", "/nonexistent/markers.yaml", "'marker_set_file'"),
    ("tip_template_arm1", [0.0] * 12, "'tip_template_arm1': unknown"),
    ("seed", -3, "'seed'"),
    ("publish_midpoint", "yes", "'publish_midpoint'"),
    ("marker_rate", float("nan"), "'marker_rate'"),
    ("bogus_key", 1.0, "'bogus_key': unknown"),
])
def test_bad_parameters_name_the_key(key, value, expected) -> None:
    with pytest.raises(ParameterError, match=expected):
        SimParams.from_mapping({key: value})


def test_lockstep_control_period_must_be_a_multiple_of_dt() -> None:
    with pytest.raises(ParameterError, match="'control_period'"):
        SimParams.from_mapping({"timing_mode": "lockstep", "dt": 1e-3, "control_period": 0.0035})
    p = SimParams.from_mapping({"timing_mode": "lockstep", "dt": 3.5e-4, "control_period": 0.007})
    assert p.period_steps == 20 and p.dt_ns == 350_000
    # realtime does not use it
    SimParams.from_mapping({"dt": 1e-3, "control_period": 0.0035})


def test_marker_layout_comes_from_the_marker_set_file(tmp_path, chain, true_start) -> None:
    """marker_set_file '' is ccr_model's rig layout; another file changes the marked bodies,
    and a malformed one is refused naming the parameter, the file and the key."""
    from ccr_model.marker_set import default_marker_set_path
    p = SimParams.from_mapping({})
    assert p.marker_set.bodies == ("arm1", "arm2")
    assert p.marker_set_path == default_marker_set_path()
    data = yaml.safe_load(default_marker_set_path().read_text())
    data["tips"] = [{"body": "rod", "markers": {
        "rod_0": [0.0, 0.01, 0.0], "rod_1": [0.0, 0.0, 0.01], "rod_2": [0.01, 0.0, 0.0]}}]
    path = tmp_path / "rod_markers.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    sim = make_sim(chain, true_start, marker_set_file=str(path), marker_noise_mm=0.0,
                   marker_occlusion_probability=0.0)
    frame = sim.marker_frame()
    assert frame.names == ("rod_0", "rod_1", "rod_2", "base_0", "base_1", "base_2")
    g = sim.kinematics().bodies[chain.body_index("rod")].tip.g
    np.testing.assert_allclose(frame.positions[2], g[:3, :3] @ [0.01, 0.0, 0.0] + g[:3, 3],
                               atol=1e-12)
    data["tips"][0]["markers"]["rod_2"] = [0.0, 0.02]
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ParameterError, match=r"'marker_set_file'.*rod_markers.yaml: key "
                                             r"'tips\[0\].markers.rod_2'"):
        SimParams.from_mapping({"marker_set_file": str(path)})


# ------------------------------------------------------------------ start state
def test_start_state_is_the_rest_point_of_the_true_plant(chain, true_start) -> None:
    """The 0.7-inertia plant starts at rest at its own equilibrium, not at the nominal one."""
    plant = Plant(chain, inertia_scale=0.7)
    z = np.zeros(chain.n)
    assert np.abs(plant.accelerations(true_start, z, np.zeros(3)).qdd).max() < 1e-6
    nominal = solve_equilibrium(chain, q0=true_start).q
    assert np.abs(plant.accelerations(nominal, z, np.zeros(3)).qdd).max() > 1.0


# ------------------------------------------------------------------ schedule
@pytest.mark.parametrize("rate,dt", [(250.0, 3.5e-4), (25.0, 3.5e-4), (100.0, 1e-3),
                                     (333.0, 4e-4)])
def test_rate_stream_samples_at_the_first_step_after_each_instant(rate, dt) -> None:
    s = RateStream("x", 1.0 / (rate * dt))
    steps = []
    while s.next_step * dt < 2.0 - 1e-12:
        steps.append(s.next_step)
        s.pop()
    assert len(steps) == round(2.0 * rate)  # exactly the configured rate
    for j, k in enumerate(steps):
        assert k * dt >= j / rate - 1e-12 and (k - 1) * dt < j / rate - 1e-12
    spacing = 1.0 / (rate * dt)
    if abs(spacing - round(spacing)) < 1e-9:  # exactly periodic when it can be
        assert set(np.diff(steps)) == {round(spacing)}


def test_simulation_publishes_each_stream_at_its_rate(chain, true_start) -> None:
    sim = make_sim(chain, true_start, dt=1e-3, plant_state_rate=100.0, marker_rate=250.0,
                   clock_rate=500.0, publish_midpoint=True, midpoint_rate=50.0,
                   shape_rate=20.0)
    counts: dict[str, int] = {}
    due_at: dict[str, list[int]] = {}
    for name in sim.pop_due():
        counts[name] = 1
        due_at[name] = [0]
    while sim.k < 200:  # 0.2 s
        sim.advance(200 - sim.k)
        for name in sim.pop_due():
            counts[name] = counts.get(name, 0) + 1
            due_at.setdefault(name, []).append(sim.k)
    assert sim.k == 200 and sim.t_ns == 200_000_000
    assert counts == {"plant_state": 21, "markers": 51, "clock": 101, "midpoint": 11,
                      "shape": 5}
    assert due_at["plant_state"][:3] == [0, 10, 20]
    assert due_at["shape"] == [0, 50, 100, 150, 200]
    assert due_at["markers"][:4] == [0, 4, 8, 12]


def test_lockstep_schedule_marks_period_boundaries(chain, true_start) -> None:
    sim = make_sim(chain, true_start, timing_mode="lockstep", dt=1e-3, control_period=0.01,
                   marker_rate=250.0)
    assert sim.pop_due() == {"boundary", "markers", "clock"}
    boundaries = []
    while sim.k < 50:
        sim.advance(50 - sim.k)
        if "boundary" in sim.pop_due():
            boundaries.append(sim.k)
    assert boundaries == [10, 20, 30, 40, 50]


def test_lockstep_clock_falls_due_on_its_own_rate(chain, true_start) -> None:
    """/clock is not part of the lockstep exchange: it follows clock_rate, between boundaries
    too (a period of 3 steps, /clock every 5)."""
    sim = make_sim(chain, true_start, timing_mode="lockstep", dt=1e-3, control_period=0.003,
                   clock_rate=200.0, marker_rate=10.0)
    due_at: dict[str, list[int]] = {"boundary": [], "clock": []}
    while sim.k <= 15:
        for name in sim.pop_due() & set(due_at):
            due_at[name].append(sim.k)
        if sim.k == 15:
            break
        sim.advance(15 - sim.k)
    assert due_at["boundary"] == [0, 3, 6, 9, 12, 15]
    assert due_at["clock"] == [0, 5, 10, 15]


# ------------------------------------------------------------------ stepping and outputs
def test_held_tension_drives_the_plant_like_plant_step(chain, true_start) -> None:
    sim = make_sim(chain, true_start, dt=1e-3)
    u = np.array([4.0, -2.0, 1.0])
    sim.actuator.hold(u)
    sim.run(30)
    plant = Plant(chain, inertia_scale=0.7)
    q, qd = true_start.copy(), np.zeros(chain.n)
    for _ in range(30):
        q, qd = plant.step(q, qd, u, 1e-3)
    np.testing.assert_array_equal(sim.q, q)
    np.testing.assert_array_equal(sim.qd, qd)
    snap = sim.snapshot()
    assert snap.stamp_ns == 30_000_000
    np.testing.assert_array_equal(snap.tension, u)
    np.testing.assert_allclose(snap.midpoint, task(chain, ChainState(chain, q, qd)).x, atol=0)
    assert snap.kinetic_energy > 0.0 and snap.constraint_error < 1e-6


def test_reset_returns_to_the_start_state_and_keeps_time(chain, true_start) -> None:
    sim = make_sim(chain, true_start, dt=1e-3)
    sim.actuator.hold(np.array([5.0, 5.0, 5.0]))
    sim.run(20)
    sim.reset()
    assert sim.k == 20
    np.testing.assert_array_equal(sim.q, true_start)
    np.testing.assert_array_equal(sim.qd, np.zeros(chain.n))
    np.testing.assert_array_equal(sim.snapshot().tension, np.zeros(3))


class _BlowUp:
    """Stands in for the plant: finite for a few steps, then NaN."""

    def __init__(self, good_steps: int) -> None:
        self.left = good_steps

    def step(self, q, qd, u, dt):
        self.left -= 1
        return (q + 1e-6, qd) if self.left >= 0 else (q * np.nan, qd)


def test_divergence_halts_on_the_last_finite_state(chain, true_start) -> None:
    sim = make_sim(chain, true_start, dt=1e-3)
    sim.plant = _BlowUp(good_steps=5)
    sim._packed = None  # the stand-in plant steps through the Python loop
    assert sim.run(5) == 5
    q_good = sim.q.copy()
    assert sim.run(5) == 0
    assert sim.diverged and "non-finite" in sim.diverged
    assert sim.k == 5 and np.array_equal(sim.q, q_good)
    assert sim.run(1) == 0  # stays halted
    sim.reset()
    assert sim.diverged is None


# ------------------------------------------------------------------ lockstep gate
def test_lockstep_gate_matches_only_the_current_period_stamp() -> None:
    gate = LockstepGate()
    assert gate.offer(0) == "stale"  # nothing published yet
    gate.open(3_500_000)
    assert gate.offer(0) == "stale"
    assert gate.offer(7_000_000) == "future"
    assert gate.offer(3_500_000) == "match"
    gate.accept()
    assert gate.offer(3_500_000) == "duplicate"
    gate.open(7_000_000)
    assert not gate.matched and gate.offer(7_000_000) == "match"
    assert (gate.stale, gate.future, gate.duplicates) == (2, 1, 1)


# ------------------------------------------------------------------ pacing
def test_pacer_targets_overruns_and_slips() -> None:
    p = Pacer(dt=1e-3, rtf=1.0, overrun_tolerance=0.005, max_lag=0.1)
    p.anchor(100.0, 0)
    assert p.target(100.0) == 0 and p.target(100.0105) == 10
    p.account(100.0105, 10)
    assert p.overruns == 0 and p.lag == pytest.approx(0.0005)
    p.account(100.020, 10)  # 10 ms behind: one overrun episode
    p.account(100.021, 11)
    assert p.overruns == 1
    p.account(100.0125, 12)  # caught up
    p.account(100.030, 12)  # late again: a second episode
    assert p.overruns == 2 and p.slips == 0
    p.account(100.5, 13)  # far behind: slip, re-anchored at (wall, k)
    assert p.slips == 1 and p.target(100.5) == 13 and p.target(100.51) == 23
    half = Pacer(dt=1e-3, rtf=0.5)
    half.anchor(0.0, 0)
    assert half.target(1.0) == 500


def test_rtf_meter_leaves_out_paused_time() -> None:
    m = RtfMeter()
    m.start(0.0, 0.0)
    m.stop(1.0, 2.0)  # 2 s of sim in 1 s
    m.start(5.0, 2.0)  # 4 s paused
    assert m.window(6.0, 3.0) == pytest.approx(1.5)  # (2 + 1) / (1 + 1)
    assert m.window(7.0, 3.5) == pytest.approx(0.5)
    assert m.total(7.0, 3.5) == pytest.approx(3.5 / 3.0)
    assert math.isnan(float("nan")) and RtfMeter().window(1.0, 1.0) is None


def test_the_plant_kernels_are_loaded_when_the_simulation_is_built() -> None:
    """A fresh process: building the Simulation loads (or compiles) the plant's compiled step, so
    the node's 'ready' is not followed by a silent compile; the state is left at the start."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from ccr_model.fast import plant\n"
        "from ccr_sim.params import SimParams\n"
        "from ccr_sim.simulation import Simulation\n"
        "before = len(plant.plant_accelerations.signatures)\n"
        "sim = Simulation(SimParams.from_mapping({}))\n"
        "assert before == 0 and len(plant.plant_accelerations.signatures) > 0\n"
        "assert sim.k == 0 and np.array_equal(sim.q, sim.q_start) and not sim.qd.any()\n"
        "print('warm')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "warm", out.stderr[-2000:]
