"""The servos' motion (servo_motion.py) against the analytic first-order response and the speed
limit, and in the simulated plant (actuation.py, the Python and the compiled runs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccr_common.params import ParameterError
from ccr_sim.params import SimParams
from ccr_sim.servo_motion import follow
from ccr_sim.simulation import Simulation

TAU = 0.03  # s
SPEED = 3.487 * 0.005  # m/s: the AX-12A at Moving Speed 300 on a 10 mm shaft


def _at(x0: float, goal: float, t: float, tau: float = TAU, speed: float = SPEED) -> float:
    return float(follow(np.array([x0]), np.array([goal]), t, tau, speed)[0])


@pytest.mark.parametrize("t", [0.0, 0.001, 0.01, 0.03, 0.1, 0.3])
def test_a_small_step_is_the_first_order_response(t: float) -> None:
    """Inside the band speed x tau (0.52 mm here) the lag alone acts: e(t) = e0 exp(-t / tau)."""
    e0 = 0.4e-3
    assert _at(0.0, e0, t) == pytest.approx(e0 * (1.0 - math.exp(-t / TAU)), abs=1e-15)
    assert _at(0.0, -e0, t) == pytest.approx(-e0 * (1.0 - math.exp(-t / TAU)), abs=1e-15)


def test_a_large_step_runs_at_the_speed_limit_then_settles_exponentially() -> None:
    e0 = 5e-3  # 5 mm: far outside the band
    band = SPEED * TAU
    to_band = (e0 - band) / SPEED  # 0.257 s at 17.4 mm/s
    for t in (0.0, 0.05, 0.2, to_band):
        assert _at(0.0, e0, t) == pytest.approx(SPEED * t, abs=1e-15)
    for dt in (0.01, 0.03, 0.2):
        assert _at(0.0, e0, to_band + dt) == pytest.approx(e0 - band * math.exp(-dt / TAU),
                                                           abs=1e-15)
    # never faster than the limit, never past the goal
    ts = np.linspace(0.0, 1.0, 2001)
    xs = np.array([_at(0.0, e0, t) for t in ts])
    assert np.all(np.diff(xs) <= SPEED * (ts[1] - ts[0]) + 1e-15)
    assert np.all(np.diff(xs) >= 0.0) and xs.max() <= e0
    assert _at(0.0, -e0, 0.1) == pytest.approx(-SPEED * 0.1, abs=1e-15)


def test_steps_compose_exactly() -> None:
    """Many short steps land where one long one does: the solution is exact, not integrated."""
    x = np.array([0.0, 3e-3, -1e-3])
    goal = np.array([4e-3, 3.1e-3, -6e-3])
    one = follow(x, goal, 0.35, TAU, SPEED)
    many = x
    for _ in range(1000):
        many = follow(many, goal, 0.35e-3, TAU, SPEED)
    np.testing.assert_allclose(many, one, rtol=0, atol=1e-12)


def test_without_a_lag_or_a_limit() -> None:
    assert _at(0.0, 5e-3, 0.1, tau=0.0) == pytest.approx(SPEED * 0.1, abs=1e-15)  # speed only
    assert _at(0.0, 5e-3, 1.0, tau=0.0) == 5e-3
    assert _at(0.0, 5e-3, 0.02, speed=0.0) == pytest.approx(5e-3 * (1 - math.exp(-0.02 / TAU)),
                                                            abs=1e-15)
    assert _at(1e-3, 5e-3, 1e-6, tau=0.0, speed=0.0) == 5e-3  # ideal: the goal at once


def _sim(chain, true_start, compiled: bool = True, **params) -> Simulation:
    p = SimParams.from_mapping({"actuation_mode": "displacement", "dt": 1e-3,
                                "servo_motion": True, **params})
    sim = Simulation(p, chain=chain, q_start=true_start)
    if not compiled:
        sim._packed = None
    return sim


@pytest.mark.parametrize("compiled", [True, False])
def test_the_plant_s_servos_follow_their_goal(chain, true_start, compiled: bool) -> None:
    """A 3 mm goal step: the servo position is follow() of the goal over the run, and the tendon
    spring pulls against that position, not against the goal."""
    sim = _sim(chain, true_start, compiled)
    act = sim.actuator
    assert act.motion == pytest.approx((0.03, 3.487 * 0.005))
    start = act.servo_position.copy()
    goal = start + np.array([3e-3, -1e-3, 2e-4])
    act.hold(goal)
    assert sim.run(50) == 50
    np.testing.assert_allclose(act.servo_position,
                               follow(start, goal, 0.05, *act.motion), rtol=0, atol=1e-12)
    assert act.servo_position[0] == pytest.approx(start[0] + act.motion[1] * 0.05, abs=1e-12)
    np.testing.assert_array_equal(act.displacement_cmd, goal)
    S, Sdot = act.tendon_state(sim.q, sim.qd)
    np.testing.assert_allclose(act.tensions(sim.q, sim.qd),
                               act.servo.tension(act.servo_position, S, Sdot), rtol=0, atol=0)


def test_compiled_and_python_runs_move_the_servos_alike(chain, true_start) -> None:
    compiled, python = _sim(chain, true_start), _sim(chain, true_start, compiled=False)
    for sim in (compiled, python):
        sim.actuator.hold(sim.actuator.servo_position + np.array([2e-3, 1e-3, -5e-4]))
        assert sim.run(120) == 120
    np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.actuator.servo_position,
                               python.actuator.servo_position, rtol=0, atol=1e-15)
    assert np.max(np.abs(compiled.q - true_start)) > 1e-4


def test_ideal_servos_by_default(chain, true_start) -> None:
    sim = Simulation(SimParams.from_mapping({"actuation_mode": "displacement", "dt": 1e-3}),
                     chain=chain, q_start=true_start)
    assert sim.actuator.motion is None
    goal = sim.actuator.displacement_cmd + 1e-3
    sim.actuator.hold(goal)
    sim.run(5)
    np.testing.assert_array_equal(sim.actuator.servo_position, goal)


def test_reset_and_a_mode_switch_put_the_servos_at_their_goal(chain, true_start) -> None:
    sim = _sim(chain, true_start)
    act = sim.actuator
    act.hold(act.servo_position + 4e-3)
    sim.run(20)
    assert np.abs(act.servo_position - act.displacement_cmd).max() > 1e-3
    sim.reset()
    np.testing.assert_array_equal(act.servo_position, act.displacement_cmd)
    sim.set_actuation_mode("tension")
    sim.set_actuation_mode("displacement")  # no jump: the position is the new command
    np.testing.assert_array_equal(act.servo_position, act.displacement_cmd)


def test_servo_motion_is_refused_with_the_servo_states_source() -> None:
    with pytest.raises(ParameterError, match="'servo_motion'"):
        SimParams.from_mapping({"actuation_mode": "displacement",
                                "actuation_source": "servo_states", "servo_motion": True})
    with pytest.raises(ParameterError, match="'servo_speed'"):
        SimParams.from_mapping({"servo_speed": -1.0})
    p = SimParams.from_mapping({"servo_motion": True, "servo_speed": 2.0,
                                "servo_shaft_diameter": 0.02, "servo_time_constant": 0.05})
    assert p.servo_motion_model == (0.05, pytest.approx(0.02))
