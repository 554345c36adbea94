"""Linearised natural frequencies: cantilever and clamped-clamped beams against beam theory, and
the rig's first mode against the period of the simulated free oscillation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from ccr_model.constraints import constraints
from ccr_model.dynamics import mass_matrix
from ccr_model.modes import natural_frequencies, tangent_stiffness
from ccr_model.plant import Plant
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium

# beta_n L of the first bending modes: cantilever and clamped-clamped
CANTILEVER = (1.8751, 4.6941)
CLAMPED = (4.7300, 7.8532)


def _bending_hz(chain, beta_L: float, L: float) -> float:
    b = chain.bodies[0]
    EI, mass = b.youngs_modulus * b.section.inertia, b.density * b.section.area
    return beta_L**2 * np.sqrt(EI / (mass * L**4)) / (2 * np.pi)


def test_cantilever_bending_frequencies(make_beam, chain_from) -> None:
    chain = chain_from({"gravity": [0.0, 0.0, 0.0],
                        "bodies": [make_beam(modes=("ky", "kz"), order=3)]})
    f = natural_frequencies(chain, np.zeros(chain.n), np.zeros(0))
    assert len(f) == chain.n == 8
    f1 = _bending_hz(chain, CANTILEVER[0], 1.0)
    assert f1 == pytest.approx(14.168, rel=1e-3)  # the reference itself (steel, r = 1 cm, 1 m)
    # two planes, the same frequencies; rotary inertia lowers them a little (slender: ~1e-4)
    np.testing.assert_allclose(f[:2], f1, rtol=0.01)
    np.testing.assert_allclose(f[2:4], _bending_hz(chain, CANTILEVER[1], 1.0), rtol=0.01)
    assert abs(f[0] - f[1]) < 1e-9 * f[0]


def test_cantilever_torsion_and_axial_frequencies(make_beam, chain_from) -> None:
    """Quarter-wave rods: f = sqrt(G / rho) / (4 L) in torsion and sqrt(E / rho) / (4 L) axially;
    the torsional one checks the rotary inertia rho Jx of the screw inertia."""
    torsion = chain_from({"gravity": [0.0, 0.0, 0.0],
                          "bodies": [make_beam(modes=("kx",), order=4)]})
    axial = chain_from({"gravity": [0.0, 0.0, 0.0],
                        "bodies": [make_beam(modes=("ex",), order=4)]})
    b = torsion.bodies[0]
    f_t = natural_frequencies(torsion, np.zeros(torsion.n), np.zeros(0))[0]
    f_a = natural_frequencies(axial, np.zeros(axial.n), np.zeros(0))[0]
    assert f_t == pytest.approx(np.sqrt(b.shear_modulus / b.density) / 4.0, rel=1e-3)
    assert f_a == pytest.approx(np.sqrt(b.youngs_modulus / b.density) / 4.0, rel=1e-3)


def test_clamped_clamped_frequencies_on_the_constraint_manifold(clamped_clamped, chain_from
                                                               ) -> None:
    """Two bodies closed by two fixed joints: the linearisation must live on A dq = 0."""
    chain = chain_from(clamped_clamped(1.0, 0.0, order=3))
    eq = solve_equilibrium(chain)
    f = natural_frequencies(chain, eq.q, eq.multipliers)
    assert len(f) == chain.n - chain.n_c
    np.testing.assert_allclose(f[:2], _bending_hz(chain, CLAMPED[0], 1.0), rtol=0.01)
    np.testing.assert_allclose(f[2:4], _bending_hz(chain, CLAMPED[1], 1.0), rtol=0.01)


@pytest.mark.slow  # ~1 s on the compiled backend, about 20x that on the plain reference one
def test_rig_first_mode_matches_free_oscillation(rig_dict, chain_from) -> None:
    """Excite the rig's first mode (D = 0) and time the plant's oscillation: same frequency."""
    data = {**rig_dict, "bodies": [{**b, "damping": 0.0} for b in rig_dict["bodies"]]}
    chain = chain_from(data)
    eq = solve_equilibrium(chain)
    f = natural_frequencies(chain, eq.q, eq.multipliers)
    assert len(f) == chain.n - chain.n_c == 4
    assert np.all(f > 0.5) and np.all(np.diff(f) >= 0)
    # mode shape on the constraint manifold, as natural_frequencies builds it
    kin = ChainState(chain, eq.q)
    N = sla.null_space(constraints(chain, kin).A)
    M = mass_matrix(chain, kin)
    Kt = tangent_stiffness(chain, eq.q, eq.multipliers)
    lam, V = sla.eigh(N.T @ Kt @ N, N.T @ M @ N)
    assert np.sqrt(lam[0]) / (2 * np.pi) == pytest.approx(f[0], rel=1e-9)
    shape = N @ V[:, 0]
    plant = Plant(chain, integrator="rk4")
    q, qd = eq.q.copy(), 1e-3 * shape / np.linalg.norm(shape)
    dt, t, ts, ys = 2e-3, 0.0, [], []
    while t < 1.25:
        ts.append(t)
        ys.append(float(shape @ M @ (q - eq.q)))
        q, qd = plant.step(q, qd, np.zeros(3), dt)
        t += dt
    ys_arr = np.array(ys)
    k = np.nonzero(np.sign(ys_arr[1:]) != np.sign(ys_arr[:-1]))[0][1:]  # skip the start at 0
    crossings = [ts[i] - ys_arr[i] * dt / (ys_arr[i + 1] - ys_arr[i]) for i in k]
    assert len(crossings) >= 5
    f_sim = (len(crossings) - 1) / (2.0 * (crossings[-1] - crossings[0]))
    assert f_sim == pytest.approx(f[0], rel=1e-4), (f_sim, f[0])


def test_frequencies_for_scaled_inertia_use_the_scaled_gravity(rig_dict, chain_from) -> None:
    """natural_frequencies(..., theta=0.7 theta_nominal) about the 0.7-plant's equilibrium must
    equal the frequencies of a rig built with 0.7 x the density: gravity is part of theta
    (F_g is linear in rho A), so its geometric stiffness has to scale with M."""
    nominal = chain_from(rig_dict)
    light = chain_from({**rig_dict, "bodies": [{**b, "density": 0.7 * b["density"]}
                                               for b in rig_dict["bodies"]]})
    np.testing.assert_allclose(light.theta_nominal, 0.7 * nominal.theta_nominal, rtol=1e-15)
    eq = solve_equilibrium(light)
    truth = natural_frequencies(light, eq.q, eq.multipliers)
    via_theta = natural_frequencies(nominal, eq.q, eq.multipliers,
                                    theta=0.7 * nominal.theta_nominal)
    np.testing.assert_allclose(via_theta, truth, rtol=1e-6)
