"""The compiled closed loop (fused.py) against the reference harness of simulation.py."""

import numpy as np
import pytest

from ccr_controller.simulation import SimulationConfig, _fused_eligible, simulate
from ccr_model.config import default_system_path, load_system
from ccr_model.task import task_node


@pytest.mark.parametrize("scenario", ["regulation", "tracking"])
@pytest.mark.parametrize("mode", ["adaptive", "nominal", "baseline"])
def test_fused_loop_equals_the_reference_harness(rig, scenario, mode) -> None:
    chain, q0 = rig
    cfg = SimulationConfig(scenario=scenario, mode=mode, duration=0.05)
    assert _fused_eligible(chain, cfg)
    a = simulate(chain, cfg, q0)
    b = simulate(chain, SimulationConfig(scenario=scenario, mode=mode, duration=0.05,
                                         fused=False), q0)
    assert a.failure is None and b.failure is None and a.steps == b.steps > 100
    scale = np.max(np.abs(b.e))
    assert np.max(np.abs(a.e - b.e)) < 1e-10 * scale
    assert np.max(np.abs(a.u - b.u)) < 1e-8 * max(1.0, np.max(np.abs(b.u)))
    np.testing.assert_array_equal(a.saturated, b.saturated)
    assert np.max(np.abs(a.theta_hat - b.theta_hat)) <= 1e-10 * np.max(np.abs(b.theta_hat))
    assert a.metrics["saturation_events"] == b.metrics["saturation_events"]
    np.testing.assert_allclose(a.V, b.V, rtol=1e-8)


def test_the_fused_loop_needs_a_task_point_on_a_node(rig) -> None:
    chain, _ = rig
    assert task_node(chain) == 4  # the rod's midpoint is its middle Gauss point
    moved = load_system(default_system_path()).with_task_point(X=0.1)
    assert task_node(moved) is None
    assert not _fused_eligible(moved, SimulationConfig())
