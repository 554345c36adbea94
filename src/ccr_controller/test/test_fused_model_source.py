"""The compiled `model` state source against ModelPropagator's reference loop."""

import numpy as np
import pytest

from ccr_controller.gains import default_gains
from ccr_controller.law import ProjectedController
from ccr_controller.model_source import ModelPropagator
from ccr_controller.reference import scenario_reference
from ccr_model.config import default_system_path, load_system
from ccr_model.statics import solve_equilibrium


@pytest.fixture(scope="module")
def rig():
    chain = load_system(default_system_path())
    return chain, solve_equilibrium(chain).q


def _run(chain, q0, mode, fused, periods=3):
    gains = default_gains("tracking", "model").gains(chain.n, chain.n_theta)
    ctrl = ProjectedController(chain, gains, mode, theta_true=0.7 * chain.theta_nominal)
    prop = ModelPropagator(chain, ctrl, q0, dt=4e-4, fused=fused)
    assert prop._fused == fused
    x0 = chain.task(chain.kinematics(q0))[0]
    ref = scenario_reference("tracking", "equilibrium", x0)
    steps = []
    for k in range(periods):
        x_meas = x0 + np.array([0.0, 1e-3, -2e-3]) * (k + 1)  # a drifting measurement
        steps.append(prop.advance(0.04 * k, 0.04 * (k + 1), x_meas, ref))
    return prop, ctrl, steps


@pytest.mark.parametrize("mode", ["adaptive", "nominal", "baseline"])
def test_compiled_model_periods_equal_the_reference(rig, mode) -> None:
    chain, q0 = rig
    pa, ca, sa = _run(chain, q0, mode, True)
    pb, cb, sb = _run(chain, q0, mode, False)
    assert np.max(np.abs(pa.q - pb.q)) < 1e-10 * np.max(np.abs(pb.q))
    np.testing.assert_allclose(pa.displacement, pb.displacement, rtol=0, atol=1e-12)
    for a, b in zip(sa, sb, strict=True):
        assert a.t == pytest.approx(b.t)
        np.testing.assert_allclose(a.u, b.u, rtol=1e-8, atol=1e-9)
        np.testing.assert_array_equal(a.saturated, b.saturated)
        np.testing.assert_allclose(a.theta_hat, b.theta_hat, rtol=1e-9, atol=0)
        np.testing.assert_allclose(a.e, b.e, rtol=0, atol=1e-15)
        np.testing.assert_allclose(a.V, b.V, rtol=1e-7)
    assert ca.saturation_events == cb.saturation_events
    np.testing.assert_allclose(ca.memory.qd_r, cb.memory.qd_r, rtol=1e-7, atol=1e-12)
