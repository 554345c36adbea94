"""The composite adaptation law (adaptation.py): exact prediction regression, projection, and
what it buys over the nominal law in short offline runs of the rig (true inertia 0.7 x)."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller import kernel
from ccr_controller.adaptation import COMPOSITE, PAPER, Adaptation, AdaptationConfigError
from ccr_controller.gains import GainError, Gains, default_gains
from ccr_controller.law import ProjectedController
from ccr_controller.reference import scenario_reference
from ccr_controller.simulation import SimulationConfig, simulate
from ccr_model.dynamics import accelerations
from ccr_model.state import ChainState
from ccr_model.task import task


def _tail(res, t0: float) -> float:
    keep = res.t >= t0
    return float(np.sqrt(np.mean(np.sum(res.e[keep] ** 2, axis=1))))


def test_prediction_regression_holds_with_the_applied_force(rig) -> None:
    """P Y(q, qd, qd, qdd) theta = P (B u - K q - D qd) at the true theta, to rounding, for the
    explicit Euler plant: the regression needs no constraint force and no model of the plant."""
    chain, q0 = rig
    theta = 0.7 * chain.theta_nominal
    gains = default_gains("regulation").gains(chain.n, chain.n_theta)
    ctrl = ProjectedController(chain, gains, "adaptive", theta_true=theta, adaptation=COMPOSITE)
    ref = scenario_reference("regulation", "equilibrium",
                             task(chain, ChainState(chain, q0)).x)
    q, qd, dt = q0.copy(), np.zeros(chain.n), 3.5e-4
    for k in range(60):
        terms = ChainState(chain, q, qd)
        step = ctrl.update(k * dt, terms, ref(k * dt))
        qdd = accelerations(chain, terms, theta, step.tau, 0.01).qdd
        q, qd = q + dt * qd, qd + dt * qdd
    mem = ctrl.memory
    assert mem.has_filter
    b = mem.b_f
    assert np.linalg.norm(b) > 1e-4  # tendons saturated early on: a real force to explain
    assert np.linalg.norm(mem.Phi_f @ theta - b) <= 1e-9 * np.linalg.norm(b)
    # and the nominal parameters do not explain it
    assert np.linalg.norm(mem.Phi_f @ chain.theta_nominal - b) > 0.1 * np.linalg.norm(b)


def test_the_projection_stops_outward_rates_at_the_bounds(rig) -> None:
    chain, _ = rig
    nom = chain.theta_nominal
    gains = default_gains("regulation").gains(chain.n, chain.n_theta)
    cfg = ProjectedController(chain, gains, "adaptive", adaptation=COMPOSITE).config
    n, p = chain.n, chain.n_theta
    rng = np.random.default_rng(3)
    Y = rng.normal(size=(n, p))
    s = rng.normal(size=n)
    P = np.eye(n)
    theta = nom.copy()
    theta[0], theta[5] = 0.2 * nom[0], 5.0 * nom[5]
    free = kernel.adaptation_rate(cfg, nom, Y, P, s, np.zeros((n, p)), np.zeros(n), False)
    rate = kernel.adaptation_rate(cfg, theta, Y, P, s, np.zeros((n, p)), np.zeros(n), False)
    assert rate[0] == (free[0] if free[0] > 0 else 0.0)
    assert rate[5] == (free[5] if free[5] < 0 else 0.0)
    np.testing.assert_array_equal(np.delete(rate, [0, 5]), np.delete(free, [0, 5]))
    # the rates are Gamma_rel-scaled: each parameter moves relative to its own nominal
    np.testing.assert_allclose(free, -(nom**2) * (Y.T @ s), rtol=1e-12)


def test_estimates_stay_positive_and_in_the_band_where_the_paper_law_runs_off(rig) -> None:
    chain, q0 = rig
    nom = chain.theta_nominal
    paper = simulate(chain, SimulationConfig(scenario="regulation", duration=0.3,
                                             adaptation=PAPER), q0)
    assert paper.theta_hat.min() < 0.0  # eq. 46 with Table II's Gamma: negative inertias
    hard = Adaptation(kappa=0.0)  # the tracking term alone, with Gamma_rel = 1e4
    g = default_gains("regulation").gains(chain.n, chain.n_theta, "composite")
    loud = Gains(g.Lambda, g.Ks, 1e4 * g.Gamma)
    res = simulate(chain, SimulationConfig(scenario="regulation", duration=0.3, gains=loud,
                                           adaptation=hard), q0)
    assert res.failure is None
    ratio = res.theta_hat / nom
    assert ratio.min() >= 0.2 - 1e-12 and ratio.max() <= 5.0 + 1e-12
    assert np.isclose(ratio.min(), 0.2) or np.isclose(ratio.max(), 5.0)  # the band was needed


@pytest.mark.parametrize("scenario", ["regulation", "tracking"])
def test_composite_adaptation_reaches_the_truth_and_beats_nominal(rig, scenario) -> None:
    """The acceptance run of the paper's scenarios: 20 s, identical gains, true inertia 0.7 x."""
    chain, q0 = rig
    runs = {mode: simulate(chain, SimulationConfig(scenario=scenario, mode=mode, duration=20.0,
                                                   record_every=20), q0)
            for mode in ("adaptive", "nominal", "oracle")}
    a, n, o = runs["adaptive"], runs["nominal"], runs["oracle"]
    assert all(r.failure is None for r in runs.values())
    assert _tail(a, 2.0) <= 0.5 * _tail(n, 2.0)
    # most of the oracle's gain over nominal
    assert _tail(n, 2.0) - _tail(a, 2.0) >= 0.9 * (_tail(n, 2.0) - _tail(o, 2.0))
    assert a.metrics["rmse_mm"] <= 1.02 * n.metrics["rmse_mm"]
    truth = 0.7 * chain.theta_nominal
    arms_rho_A = a.theta_hat[-1, [3, 7]] / truth[[3, 7]]
    assert np.all(np.abs(arms_rho_A - 1.0) <= 0.05)
    assert np.all(a.theta_hat > 0.0)
    assert a.metrics["rhoA_error_pct"] == pytest.approx(
        100 * np.max(np.abs(a.theta_hat[-1, 3::4] / truth[3::4] - 1)))


def test_at_the_nominal_inertia_adaptation_changes_nothing(rig) -> None:
    chain, q0 = rig
    runs = {mode: simulate(chain, SimulationConfig(scenario="tracking", mode=mode, duration=3.0,
                                                   inertia_scale=1.0, record_every=5), q0)
            for mode in ("adaptive", "nominal")}
    a, n = runs["adaptive"], runs["nominal"]
    # the start transient moves the estimates a little; the prediction error brings them back
    assert np.max(np.abs(a.theta_hat[-1] / chain.theta_nominal - 1.0)) < 0.01
    assert _tail(a, 2.0) <= 1.01 * _tail(n, 2.0)
    assert a.metrics["rmse_mm"] <= 1.01 * n.metrics["rmse_mm"]


def test_bad_adaptation_settings_are_refused(rig) -> None:
    chain, _ = rig
    gains = default_gains("regulation").gains(chain.n, chain.n_theta)
    with pytest.raises(AdaptationConfigError, match="band"):
        ProjectedController(chain, gains, adaptation=Adaptation(band=(0.0, 2.0)))
    with pytest.raises(AdaptationConfigError, match="law"):
        ProjectedController(chain, gains, adaptation=Adaptation(law="robust"))
    with pytest.raises(AdaptationConfigError, match="kappa"):
        ProjectedController(chain, gains, adaptation=Adaptation(kappa=-1.0))
    full = type(gains)(gains.Lambda, gains.Ks, gains.Gamma + 0.1 * np.ones_like(gains.Gamma))
    with pytest.raises(GainError, match="diagonal"):
        ProjectedController(chain, full, adaptation=COMPOSITE)
