"""The compiled run of plant steps (plant_run.py) against Simulation.run's Python loop."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_sim import plant_run
from ccr_sim.params import SimParams
from ccr_sim.simulation import Simulation


def _pair(chain, true_start, mapping):
    """Two simulations of the same plant: one on the compiled run, one on the Python loop."""
    compiled = Simulation(SimParams.from_mapping(mapping), chain=chain, q_start=true_start)
    python = Simulation(SimParams.from_mapping(mapping), chain=chain, q_start=true_start)
    assert compiled._packed is not None
    python._packed = None
    return compiled, python


@pytest.mark.parametrize("integrator", ["euler", "semi_implicit"])
def test_displacement_mode_run_equals_the_python_loop(chain, true_start, integrator) -> None:
    mapping = {"dt": 3.5e-4, "integrator": integrator, "actuation_mode": "displacement"}
    compiled, python = _pair(chain, true_start, mapping)
    S0 = compiled.actuator.displacement_cmd.copy()
    saturated = False
    for k, dS in enumerate(([2e-4, -1e-4, 5e-5], [-3e-4, 2e-4, 1e-4], [0.0, 0.0, -2e-4])):
        for sim in (compiled, python):
            sim.actuator.hold(S0 + np.array(dS))
            assert sim.run(40 + 13 * k) == 40 + 13 * k
        np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(compiled.qd, python.qd, rtol=0, atol=1e-9)
        u = python.actuator.tensions(python.q, python.qd)
        np.testing.assert_allclose(compiled.actuator.tensions(compiled.q, compiled.qd), u,
                                   rtol=0, atol=1e-6)
        saturated |= bool(np.any(np.abs(u) >= python.actuator.bound))
    # the commands moved the chain, and one of them reached the servo's bound (the clip)
    assert np.max(np.abs(compiled.q - true_start)) > 1e-4
    assert saturated


def test_tension_mode_run_equals_the_python_loop(chain, true_start) -> None:
    compiled, python = _pair(chain, true_start, {"dt": 1e-3})
    for sim in (compiled, python):
        sim.actuator.hold(np.array([6.0, -3.0, 2.0]))
        sim.run(60)
    np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.qd, python.qd, rtol=0, atol=1e-9)
    assert np.max(np.abs(compiled.q - true_start)) > 1e-4


def test_rk4_keeps_the_python_loop(chain, true_start) -> None:
    sim = Simulation(SimParams.from_mapping({"dt": 1e-3, "integrator": "rk4"}), chain=chain,
                     q_start=true_start)
    assert not plant_run.supported(chain, "rk4")
    assert sim._packed is None
    assert sim.run(3) == 3


def test_a_diverging_compiled_run_keeps_the_last_finite_state(chain, true_start) -> None:
    sim = Simulation(SimParams.from_mapping({"dt": 1e-3}), chain=chain, q_start=true_start)
    sim.run(5)
    q, k = sim.q.copy(), sim.k
    sim.plant.theta = sim.plant.theta * np.nan
    assert sim.run(10) == 0
    assert sim.diverged is not None
    np.testing.assert_array_equal(sim.q, q)
    assert sim.k == k
