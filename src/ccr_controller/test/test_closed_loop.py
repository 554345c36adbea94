"""Closed loops on the shipped rig: Lyapunov function, adaptation, harness and model source.

Short horizons only: the reference harness steps in Python.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.gains import Gains
from ccr_controller.reference import ConstantReference
from ccr_controller.simulation import SimulationConfig, simulate
from ccr_model.constraints import projector
from ccr_model.dynamics import accelerations, gravity_force
from ccr_model.plant import Plant
from ccr_model.state import ChainState
from ccr_model.task import task
from ccr_model.tendons import tendon_force


def test_shared_terms_give_the_plants_accelerations(rig) -> None:
    chain, q0 = rig
    rng = np.random.default_rng(7)
    q = q0 + 1e-3 * rng.normal(size=chain.n)
    qd = 1e-2 * rng.normal(size=chain.n)
    u = np.array([3.0, -7.0, 12.0])
    plant = Plant(chain, inertia_scale=0.7)
    ref = plant.accelerations(q, qd, u).qdd
    terms = ChainState(chain, q, qd)
    ours = accelerations(chain, terms, plant.theta, tendon_force(chain, terms, u),
                         plant.baumgarte_time).qdd
    assert ours == pytest.approx(ref, rel=1e-9, abs=1e-9 * np.abs(ref).max())
    assert tendon_force(chain, terms, u, linear=True) == pytest.approx(
        tendon_force(chain, terms, u), abs=1e-15)


def test_lyapunov_non_increasing_with_exact_model(rig) -> None:
    """True theta = nominal, tau_p applied exactly (fully actuated): V_dot = -s^T K_s s."""
    chain, q0 = rig
    gains = Gains.make([9e5, 4.5e4, 2.25e5], 1e-3, 1e-2, chain.n, chain.n_theta)
    cfg = SimulationConfig(mode="adaptive", duration=0.06, gains=gains, ideal_actuation=True,
                           tension_bound=1e9, inertia_scale=1.0)
    r = simulate(chain, cfg, q0)
    assert r.failure is None
    V = r.V
    assert np.all(np.isfinite(V)) and V[0] > 0
    dV = np.diff(V)
    assert dV.max() <= 1e-9 * V[0], f"V increased by {dV.max():.3e} (V0 = {V[0]:.3e})"
    assert V[-1] < 0.7 * V[0]
    assert np.abs(r.theta_hat[-1] - chain.theta_nominal).max() > 0  # it did adapt


def test_theta_hat_moves_toward_the_true_inertia(rig) -> None:
    """True theta = 0.7 nominal; held at rest, the gravity mismatch is the excitation."""
    chain, q0 = rig
    th = chain.theta_nominal
    terms0 = ChainState(chain, q0)
    # Gamma relative to each parameter (rho J and rho A differ by 7 orders of magnitude)
    gains = Gains.make([9e5, 4.5e4, 2.25e5], 1e-3, 1e4 * th**2, chain.n, chain.n_theta)
    cfg = SimulationConfig(mode="adaptive", duration=0.2, gains=gains, ideal_actuation=True,
                           tension_bound=1e9, inertia_scale=0.7)
    r = simulate(chain, cfg, q0, reference=ConstantReference(task(chain, terms0).x))
    assert r.failure is None

    def gravity_mismatch(theta_hat: np.ndarray) -> float:
        dF = gravity_force(chain, terms0, theta_hat) - gravity_force(chain, terms0, 0.7 * th)
        return float(np.linalg.norm(projector(chain, terms0) @ dF))

    g = np.array([gravity_mismatch(t) for t in r.theta_hat[::50]])
    assert np.all(np.diff(g) < 0), g  # the projected gravity model error shrinks throughout
    assert g[-1] < 0.8 * g[0]
    arms_A = r.theta_hat[:, [3, 7]] / th[[3, 7]]
    assert np.all(np.diff(arms_A, axis=0) <= 1e-12)  # the arms' rho A fall toward 0.7
    assert np.all(arms_A[-1] < 0.96) and np.all(arms_A[-1] > 0.7)
    for other in ("nominal", "baseline"):  # they never move
        cfg.mode = other
        r2 = simulate(chain, cfg, q0, reference=ConstantReference(task(chain, terms0).x))
        assert np.all(r2.theta_hat == th)


@pytest.mark.parametrize("mode", ["adaptive", "nominal", "baseline"])
def test_regulation_starts_converging(rig, mode: str) -> None:
    chain, q0 = rig
    r = simulate(chain, SimulationConfig(mode=mode, duration=0.1), q0)
    assert r.failure is None and r.steps == round(0.1 / 3.5e-4)
    e = np.linalg.norm(r.e, axis=1)
    assert e[0] == pytest.approx(0.01824, abs=2e-4)  # 18.2 mm: the y step of Section V-A
    assert np.all(np.isfinite(r.u)) and np.abs(r.u).max() <= 20.0
    assert np.all(np.isfinite(r.S)) and np.abs(r.S).max() > 1e-6
    limit = 0.5 if mode != "baseline" else 0.8
    assert e[-1] < limit * e[0], (mode, e[-1])
    m = r.metrics
    assert m["rmse_mm"] > 0 and m["tv_e"] >= 1e3 * (e[0] - e[-1]) - 1e-9
    assert m["saturation_events"] >= 1  # the first update asks for more than 20 N
    assert r.V[0] > 0 and np.all(np.isfinite(r.V))


def test_model_state_source_runs_the_rig_scheme(rig) -> None:
    chain, q0 = rig
    cfg = SimulationConfig(mode="adaptive", duration=0.12, state_source="model",
                           measurement_period=0.04)
    r = simulate(chain, cfg, q0)
    assert r.failure is None
    e = np.linalg.norm(r.e, axis=1)
    assert np.all(np.isfinite(e)) and e[-1] < e[0]
    # the servo follows the model's displacements, so S moved off zero
    assert np.abs(r.S[-1]).max() > 1e-5


def test_harness_is_deterministic(rig) -> None:
    chain, q0 = rig
    a = simulate(chain, SimulationConfig(mode="adaptive", duration=0.02), q0)
    b = simulate(chain, SimulationConfig(mode="adaptive", duration=0.02), q0)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.theta_hat, b.theta_hat)
    c = simulate(chain, SimulationConfig(mode="adaptive", duration=0.02, control_period=7e-4),
                 q0)
    assert not np.array_equal(a.x, c.x)  # the control period matters
