"""The plant source's compiled update (plant_update.py) against ProjectedController.update."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.core import ControllerCore
from ccr_controller.params import validate
from ccr_model.state import ChainState
from ccr_model.task import task


@pytest.mark.parametrize("mode", ["adaptive", "nominal", "baseline", "oracle"])
def test_the_compiled_update_equals_the_python_update(mode: str) -> None:
    params = validate({"state_source": "plant", "mode": mode, "scenario": "tracking",
                       "true_inertia_scale": 0.7})
    core = ControllerCore(params)
    assert core.compiled is not None  # the rig's chain is one the compiled update models
    python = ControllerCore(params, chain=core.chain, q_rest=core.q_rest)
    python.compiled = None
    rng = np.random.default_rng(3)
    n = core.chain.n
    q, qd = core.q_rest.copy(), np.zeros(n)
    for k in range(40):
        t = 3.5e-4 * k
        q = q + rng.normal(scale=2e-4, size=n)
        qd = rng.normal(scale=2e-2, size=n)
        x = core.rest_midpoint + rng.normal(scale=2e-3, size=3)
        a = core.on_plant_state(t, q, qd, midpoint=x)
        b = python.on_plant_state(t, q, qd, midpoint=x)
        assert a is not None and b is not None and a.t == b.t
        sa, sb = a.step, b.step
        for name in ("e", "xd_r", "qd_r", "qdd_r", "s", "tau_p", "tau", "theta_hat",
                     "theta_rate", "S"):
            va, vb = getattr(sa, name), getattr(sb, name)
            scale = max(1.0, float(np.max(np.abs(vb))))
            assert np.max(np.abs(va - vb)) <= 1e-9 * scale, (k, name, va, vb)
        np.testing.assert_allclose(sa.u, sb.u, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(sa.saturated, sb.saturated)
        assert sa.saturation_events == sb.saturation_events
        np.testing.assert_allclose(sa.V, sb.V, rtol=1e-9)
        np.testing.assert_array_equal(sa.x, x)
    # the run exercised the adaptation and the bound
    if mode == "adaptive":
        assert not np.allclose(core.controller.theta_hat, core.controller.theta_init)
    assert core.controller.saturation_events > 0


def test_a_reset_starts_the_compiled_update_afresh() -> None:
    params = validate({"state_source": "plant", "mode": "adaptive", "scenario": "regulation"})
    core = ControllerCore(params)
    fresh = ControllerCore(params, chain=core.chain, q_rest=core.q_rest)
    n = core.chain.n
    rng = np.random.default_rng(5)
    states = [(core.q_rest + rng.normal(scale=1e-4, size=n), rng.normal(scale=1e-2, size=n))
              for _ in range(4)]
    for k, (q, qd) in enumerate(states):
        core.on_plant_state(1e-3 * k, q, qd, midpoint=core.rest_midpoint)
    core.reset()
    for k, (q, qd) in enumerate(states):
        a = core.on_plant_state(1e-3 * k, q, qd, midpoint=core.rest_midpoint)
        b = fresh.on_plant_state(1e-3 * k, q, qd, midpoint=core.rest_midpoint)
        np.testing.assert_array_equal(a.command.tension, b.command.tension)
        np.testing.assert_array_equal(a.step.theta_hat, b.step.theta_hat)


def test_the_midpoint_from_the_state_needs_no_midpoint_sample() -> None:
    params = validate({"state_source": "plant", "mode": "adaptive", "scenario": "regulation"})
    core = ControllerCore(params)
    n = core.chain.n
    # without it, a plant state waits for its midpoint (sync_midpoint)
    assert core.on_plant_state(0.0, core.q_rest, np.zeros(n)) is None
    core.reset()
    out = core.on_plant_state(0.0, core.q_rest, np.zeros(n), midpoint=core.rest_midpoint)
    assert out is not None
    np.testing.assert_array_equal(out.step.x, core.rest_midpoint)
    rest = ChainState(core.chain, core.q_rest)
    np.testing.assert_allclose(out.step.x, task(core.chain, rest).x, atol=1e-12)
