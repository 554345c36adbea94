"""ControllerCore: warming up at start-up leaves no trace in what it computes."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.core import ControllerCore
from ccr_controller.params import validate


@pytest.mark.parametrize("source", ["model", "plant"])
def test_warm_up_then_run_equals_a_fresh_run(source: str) -> None:
    params = validate({"state_source": source, "mode": "adaptive", "scenario": "regulation"})
    fresh = ControllerCore(params)
    warmed = ControllerCore(params, chain=fresh.chain, q_rest=fresh.q_rest)
    warmed.warm_up()
    rng = np.random.default_rng(7)
    n = fresh.chain.n
    for k in range(6):
        t = 10.0 + 0.04 * k
        x = fresh.rest_midpoint + rng.normal(scale=1e-3, size=3)
        q = fresh.q_rest + rng.normal(scale=1e-4, size=n)
        qd = rng.normal(scale=1e-3, size=n)
        outs = []
        for core in (fresh, warmed):
            out = core.on_midpoint(t, x)
            if source == "plant":
                out = core.on_plant_state(t, q, qd)
            assert out is not None
            outs.append(out)
        a, b = outs
        assert a.t == b.t
        np.testing.assert_array_equal(a.command.tension, b.command.tension)
        np.testing.assert_array_equal(a.command.displacement, b.command.displacement)
        np.testing.assert_array_equal(a.step.theta_hat, b.step.theta_hat)
        np.testing.assert_array_equal(a.step.e, b.step.e)
    # the updates moved theta_hat away from nominal: the comparison compared something
    assert not np.array_equal(fresh.controller.theta_hat, fresh.controller.theta_init)
