"""The compiled `model` state source against ModelPropagator's reference loop."""

import numpy as np
import pytest

from ccr_controller.gains import default_gains
from ccr_controller.law import ProjectedController
from ccr_controller.model_source import ModelPropagator
from ccr_controller.reference import scenario_reference
from ccr_controller.rig_observer import MidpointObserver, ObserverConfigError, RigObserver
from ccr_model.state import ChainState
from ccr_model.task import task


def _run(chain, q0, mode, fused, periods=3, observer=None, integrator="euler", dt=4e-4):
    gains = default_gains("tracking", "model").gains(chain.n, chain.n_theta)
    ctrl = ProjectedController(chain, gains, mode, theta_true=0.7 * chain.theta_nominal)
    prop = ModelPropagator(chain, ctrl, q0, dt=dt, fused=fused, observer=observer,
                           integrator=integrator)
    assert prop._fused == fused
    x0 = task(chain, ChainState(chain, q0)).x
    ref = scenario_reference("tracking", "equilibrium", x0)
    steps = []
    for k in range(periods):
        x_meas = x0 + np.array([0.0, 1e-3, -2e-3]) * (k + 1)  # a drifting measurement
        steps.append(prop.advance(0.04 * k, 0.04 * (k + 1), x_meas, ref))
    return prop, ctrl, steps


@pytest.mark.parametrize(("integrator", "dt"), [("euler", 4e-4), ("linear_implicit", 2e-3)])
@pytest.mark.parametrize("observed", [False, True], ids=["held", "observer"])
@pytest.mark.parametrize("mode", ["adaptive", "nominal", "baseline"])
def test_compiled_model_periods_equal_the_reference(rig, mode, observed, integrator,
                                                    dt) -> None:
    chain, q0 = rig
    observer = RigObserver(0.5) if observed else None
    pa, ca, sa = _run(chain, q0, mode, True, observer=observer, integrator=integrator, dt=dt)
    pb, cb, sb = _run(chain, q0, mode, False, observer=observer, integrator=integrator, dt=dt)
    assert np.max(np.abs(pa.q - pb.q)) < 1e-10 * np.max(np.abs(pb.q))
    np.testing.assert_allclose(pa.displacement, pb.displacement, rtol=0, atol=1e-12)
    for a, b in zip(sa, sb, strict=True):
        assert a.t == pytest.approx(b.t)
        np.testing.assert_allclose(a.u, b.u, rtol=1e-8, atol=1e-9)
        np.testing.assert_array_equal(a.saturated, b.saturated)
        np.testing.assert_allclose(a.theta_hat, b.theta_hat, rtol=1e-9, atol=0)
        # e is reported against the measurement, the same in both paths
        np.testing.assert_array_equal(a.e, b.e)
        np.testing.assert_allclose(a.V, b.V, rtol=1e-7)
    assert ca.saturation_events == cb.saturation_events
    np.testing.assert_allclose(ca.memory.qd_r, cb.memory.qd_r, rtol=1e-7, atol=1e-12)


def test_the_observer_puts_the_model_midpoint_plus_the_offset_in_e(rig) -> None:
    """With the observer, c follows x_meas - x_model(period start) through the low-pass and the
    law's error is x_d - (x_model + c), so the commands differ from the held scheme's; what is
    reported (x, e) stays the measurement."""
    chain, q0 = rig
    tau = 0.5
    gains = default_gains("tracking", "model").gains(chain.n, chain.n_theta)
    ctrl = ProjectedController(chain, gains, "nominal")
    prop = ModelPropagator(chain, ctrl, q0, dt=4e-4, observer=RigObserver(tau))
    x0 = task(chain, ChainState(chain, q0)).x
    ref = scenario_reference("tracking", "equilibrium", x0)
    held = ModelPropagator(chain, ProjectedController(chain, gains, "nominal"), q0, dt=4e-4)
    c = None
    for k in range(4):
        x_meas = x0 + np.array([0.0, 1e-3, -2e-3]) * (k + 1)
        d = x_meas - task(chain, prop.terms).x
        c = d if c is None else c + (1.0 - np.exp(-0.04 / tau)) * (d - c)
        step = prop.advance(0.04 * k, 0.04 * (k + 1), x_meas, ref)
        held.advance(0.04 * k, 0.04 * (k + 1), x_meas, ref)
        np.testing.assert_allclose(prop.observer.offset, c, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(step.x, x_meas)
        np.testing.assert_allclose(step.e, step.x_d - x_meas, rtol=0, atol=1e-15)
        if k > 0:  # the first sample sets c to the whole discrepancy: x_hat = x_meas then
            assert np.max(np.abs(prop.displacement - held.displacement)) > 1e-7
    assert ctrl.last is step
    prop.reset(q0)
    assert prop.observer.offset is None


def test_the_observer_attenuates_white_noise_as_stated() -> None:
    """Var(c) -> sigma^2 a / (2 - a), a = 1 - exp(-T / tau): ~ sigma^2 T / (2 tau)."""
    obs = MidpointObserver(RigObserver(1.0))
    rng = np.random.default_rng(3)
    sigma = 1e-3
    cs = np.array([obs.update(sigma * rng.standard_normal(3), np.zeros(3), 0.04 * k)
                   for k in range(40000)])[1000:]
    a = 1.0 - np.exp(-0.04)
    assert np.std(cs) == pytest.approx(sigma * np.sqrt(a / (2 - a)), rel=0.05)
    assert np.std(cs) < 0.15 * sigma


def test_observer_settings_are_checked() -> None:
    assert not RigObserver(0.0).active
    with pytest.raises(ObserverConfigError, match="observer.time_constant"):
        RigObserver(-1.0)


@pytest.mark.parametrize("scenario", ["regulation", "tracking"])
def test_a_period_of_reference_samples_equals_the_samples_one_by_one(scenario) -> None:
    ref = scenario_reference(scenario, "equilibrium", np.array([0.3, 0.01, 0.32]))
    ts = 1.234 + 3.5e-4 * np.arange(114)
    X, XD = ref.positions_and_velocities(ts)
    for k, t in enumerate(ts):
        smp = ref(t)
        np.testing.assert_allclose(X[k], smp.x, rtol=0, atol=1e-15)
        np.testing.assert_allclose(XD[k], smp.xd, rtol=1e-14, atol=1e-17)
