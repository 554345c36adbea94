"""The plant state's quantities compiled (outputs.py) against the Python ChainState path."""

from __future__ import annotations

import numpy as np

from ccr_sim import outputs
from ccr_sim.params import SimParams
from ccr_sim.simulation import Simulation


def test_compiled_outputs_equal_the_python_snapshot(chain, true_start) -> None:
    assert outputs.supported(chain)
    sim = Simulation(SimParams.from_mapping({"dt": 1e-3}), chain=chain, q_start=true_start)
    sim.actuator.hold(np.array([6.0, -3.0, 2.0]))
    seen_motion = False
    for _ in range(5):
        sim.run(7)  # moving: qdot, kinetic energy and the closure error are not zero
        fast = sim.snapshot()
        python = sim.snapshot(compiled=False)
        assert fast.stamp_ns == python.stamp_ns
        np.testing.assert_allclose(fast.midpoint, python.midpoint, rtol=0, atol=1e-13)
        np.testing.assert_allclose(fast.kinetic_energy, python.kinetic_energy, rtol=1e-10)
        np.testing.assert_allclose(fast.potential_energy, python.potential_energy, rtol=1e-10)
        np.testing.assert_allclose(fast.constraint_error, python.constraint_error, rtol=1e-6,
                                   atol=1e-15)
        np.testing.assert_array_equal(fast.q, python.q)
        np.testing.assert_array_equal(fast.tension, python.tension)
        seen_motion |= python.kinetic_energy > 1e-9 and python.constraint_error > 0.0
    assert seen_motion
