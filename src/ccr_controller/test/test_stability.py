"""The gain study's evidence: the sampled loop's spectral radius with the paper's and our gains,
and the model source's step (ccr_controller.stability)."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.gains import (
    MODEL_SOURCE_DEFAULTS,
    PAPER_GAINS,
    SCENARIO_DEFAULTS,
    TWO_DOF_DEFAULTS,
    Gains,
)
from ccr_controller.params import LINEAR_IMPLICIT_DT
from ccr_controller.stability import spectral_radius


@pytest.mark.parametrize("scenario", ["regulation", "tracking"])
def test_paper_gains_in_si_are_unstable_and_ours_are_not(rig, scenario: str) -> None:
    chain, q0 = rig
    d = PAPER_GAINS[scenario]
    rho, ev = spectral_radius(chain, q0, d.gains(chain.n, chain.n_theta), d.dt)
    # K_s = 0.07 at dt = 3.5e-4 / 4e-4: a real eigenvalue near -35 / -40 (K_s dt / m >> 2)
    lead = ev[np.argmax(np.abs(ev))]
    assert rho > 30.0 and lead.real < -30.0 and abs(lead.imag) < 1e-9
    for table in (SCENARIO_DEFAULTS, MODEL_SOURCE_DEFAULTS):
        d = table[scenario]
        rho, _ = spectral_radius(chain, q0, d.gains(chain.n, chain.n_theta), d.dt)
        assert rho < 1.0, (scenario, rho)


def test_ks_limit_is_a_few_thousandths(rig) -> None:
    chain, q0 = rig
    lam = SCENARIO_DEFAULTS["regulation"].Lambda
    rho = {ks: spectral_radius(chain, q0, Gains.make(lam, ks, 1e-4, chain.n, chain.n_theta),
                               3.5e-4)[0] for ks in (1e-3, 4e-3, 1e-2)}
    assert rho[1e-3] < 1.0 < rho[4e-3] < rho[1e-2]


@pytest.mark.parametrize(("table", "inverse"), [(MODEL_SOURCE_DEFAULTS, "projected"),
                                                (TWO_DOF_DEFAULTS, "constrained")],
                         ids=["paper scheme", "two_dof scheme"])
@pytest.mark.parametrize("scenario", ["regulation", "tracking"])
def test_the_model_step_is_stable_with_half_its_margin(rig, table, inverse, scenario) -> None:
    """The model source's gains on its shipped step: the linearly implicit step is stable there
    and at twice it, where the explicit steps are not; four times the step (the Baumgarte
    closure's limit) is unstable, so the check sees a step made too coarse."""
    chain, q0 = rig
    gains = table[scenario].gains(chain.n, chain.n_theta)
    dt = LINEAR_IMPLICIT_DT

    def rho(step: float, integrator: str) -> float:
        return spectral_radius(chain, q0, gains, step, integrator=integrator,
                               task_inverse=inverse)[0]

    assert rho(dt, "linear_implicit") < 1.0
    assert rho(2 * dt, "linear_implicit") < 1.0
    assert rho(dt, "semi_implicit") > 1.5
    assert rho(dt, "euler") > 1.5
    assert rho(4 * dt, "linear_implicit") > 1.0
