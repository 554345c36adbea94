"""Dynamics of the 16-DOF rig: Lemma 2, the regressor identity, energy, the plant's KKT step."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model import se3
from ccr_model.chain import ClosedChain
from ccr_model.constraints import (
    ConstraintRankError,
    constraints,
    null_space_projector,
    projector,
)
from ccr_model.dynamics import (
    coriolis_matrix,
    gravity_force,
    mass_matrix,
    potential_energy,
    regressor,
    screw_inertia,
)
from ccr_model.plant import INTEGRATORS, Plant, integrate
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task
from ccr_model.tendons import tendon_force


def _state(chain: ClosedChain, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random state of the rig: curvatures of a few 1/m, a displaced free base, any rates."""
    q = rng.uniform(-3.0, 3.0, chain.n)
    for b, sl in zip(chain.bodies, chain.slices, strict=True):
        if b.free_base:
            q[sl.start:sl.start + 6] = rng.uniform(-0.5, 0.5, 6)
    return q, rng.standard_normal(chain.n) * 2.0


def _mass_rate(chain: ClosedChain, q: np.ndarray, qd: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """dM/dt along qd: central differences with one Richardson step (error ~h^4)."""
    def central(step: float) -> np.ndarray:
        Mp = mass_matrix(chain, ChainState(chain, q + step * qd))
        Mm = mass_matrix(chain, ChainState(chain, q - step * qd))
        return (Mp - Mm) / (2 * step)
    return (4.0 * central(h / 2) - central(h)) / 3.0


def _literal_coriolis(chain: ClosedChain, kin) -> np.ndarray:
    """The paper's C = int J^T (M_s Jdot + ad*_eta M_s J) dX (not the factorization we use)."""
    C = np.zeros((chain.n, chain.n))
    th = chain.theta_nominal.reshape(len(chain.bodies), 4)
    for i, bk in enumerate(kin.bodies):
        sl = chain.slices[i]
        Ms = np.diag(screw_inertia(th[i]))
        for w, st in zip(bk.body.quad_w, bk.quadrature, strict=True):
            eta = st.J @ kin.qd[sl]
            C[sl, sl] += w * st.J.T @ (Ms @ st.Jdot + se3.coad(eta) @ Ms @ st.J)
    return C


def test_lemma2_mdot_minus_2c_is_skew(rig_dict, chain_from, backend, rng) -> None:
    chain = chain_from(rig_dict, backend)
    assert (chain.n, chain.n_c) == (16, 12)
    for _ in range(3):
        q, qd = _state(chain, rng)
        kin = ChainState(chain, q, qd)
        C = coriolis_matrix(chain, kin)
        Mdot = _mass_rate(chain, q, qd)
        scale = float(np.abs(Mdot).max())
        assert scale > 1e-6  # the state really moves the mass matrix
        N = Mdot - 2.0 * C
        assert float(np.abs(N + N.T).max()) < 1e-8 * scale
        for _ in range(5):
            s = rng.standard_normal(chain.n)
            assert abs(s @ N @ s) < 1e-8 * scale * (s @ s)


def test_paper_literal_coriolis_has_the_same_product_but_is_not_skew(rig, rng) -> None:
    """Why C is factorized with -Abar(M_s eta) J: the literal ad*_eta M_s J breaks Lemma 2 once
    the section inertia is anisotropic (Jx = 2 Jy) and has a linear part."""
    q, qd = _state(rig, rng)
    kin = ChainState(rig, q, qd)
    C = coriolis_matrix(rig, kin)
    C_lit = _literal_coriolis(rig, kin)
    np.testing.assert_allclose(C_lit @ qd, C @ qd, rtol=1e-11, atol=1e-14 * abs(C @ qd).max())
    Mdot = _mass_rate(rig, q, qd)
    N_lit = Mdot - 2.0 * C_lit
    asym = float(np.abs(N_lit + N_lit.T).max()) / float(np.abs(Mdot).max())
    assert asym > 1e-2, f"the literal C is (nearly) skew too: {asym:.2e}"
    s = rng.standard_normal(rig.n)
    assert abs(s @ N_lit @ s) > 1e-3 * float(np.abs(Mdot).max()) * (s @ s)


def test_regressor_identity_per_body(rig_dict, chain_from, backend, rng) -> None:
    """Y(q, qd, qd_r, qdd_r) theta = M qdd_r + C(q, qd) qd_r - F_g, body by body, parameter by
    parameter (every term is linear in theta)."""
    chain = chain_from(rig_dict, backend)
    for _ in range(3):
        q, qd = _state(chain, rng)
        qd_r, qdd_r = rng.standard_normal(chain.n), rng.standard_normal(chain.n) * 5.0
        kin = ChainState(chain, q, qd)
        Y = regressor(chain, kin, qd_r, qdd_r)
        assert Y.shape == (16, 12)

        def rhs(theta: np.ndarray, kin=kin, qd_r=qd_r, qdd_r=qdd_r) -> np.ndarray:
            return (mass_matrix(chain, kin, theta) @ qdd_r
                    + coriolis_matrix(chain, kin, theta) @ qd_r - gravity_force(chain, kin, theta))

        for i in range(len(chain.bodies)):
            theta = np.zeros(chain.n_theta)
            theta[4 * i:4 * i + 4] = chain.theta_nominal[4 * i:4 * i + 4]
            expected = rhs(theta)
            assert np.linalg.norm(expected) > 0.0
            err = np.linalg.norm(Y @ theta - expected) / np.linalg.norm(expected)
            assert err < 1e-10, f"body {chain.bodies[i].name}: relative error {err:.2e}"
            # a body's parameters act on its own coordinates only
            others = np.ones(chain.n, bool)
            others[chain.slices[i]] = False
            assert np.all(expected[others] == 0.0) and np.all(Y[others, 4 * i:4 * i + 4] == 0.0)
        for k in range(chain.n_theta):  # column by column, too
            e_k = np.zeros(chain.n_theta)
            e_k[k] = 1.0
            col = rhs(e_k)
            assert np.linalg.norm(Y[:, k] - col) <= 1e-10 * np.linalg.norm(col)
        total = rhs(chain.theta_nominal)
        assert np.linalg.norm(Y @ chain.theta_nominal - total) < 1e-10 * np.linalg.norm(total)


def test_potential_energy_gradient_is_the_static_force(rig, rng) -> None:
    """dU/dq = K q - F_g: the gravity force and the gravity potential agree (sign, frames)."""
    q, _ = _state(rig, rng)
    h = 1e-6
    grad = np.zeros(rig.n)
    for i in range(rig.n):
        dq = np.zeros(rig.n)
        dq[i] = h
        grad[i] = (potential_energy(rig, ChainState(rig, q + dq))
                   - potential_energy(rig, ChainState(rig, q - dq))) / (2 * h)
    expected = rig.K @ q - gravity_force(rig, ChainState(rig, q))
    np.testing.assert_allclose(grad, expected, rtol=0, atol=1e-7 * abs(expected).max())


def _joint_gaps(chain: ClosedChain, q: np.ndarray) -> tuple[float, float]:
    """Largest position (m) and rotation (rad) mismatch over the joints."""
    kin = ChainState(chain, q)
    pos = rot = 0.0
    for joint in chain.joints:
        g_a = kin.end_state(joint.a).g @ joint.offset
        g_b = joint.world_pose if joint.b is None else kin.end_state(joint.b).g
        pos = max(pos, float(np.linalg.norm(g_a[:3, 3] - g_b[:3, 3])))
        rot = max(rot, float(np.linalg.norm(se3.log_so3(g_b[:3, :3].T @ g_a[:3, :3]))))
    return pos, rot


@pytest.mark.slow  # ~2 s on the compiled backend, about 20x that on the plain reference one
def test_energy_is_conserved_without_damping(rig_dict, chain_from, rng) -> None:
    """D = 0, no tension: released with a velocity along the constraint manifold (A qd = 0) from
    the equilibrium, the total energy drifts < 0.1 % over 2 s with rk4 (dt = 2 ms), and the joints
    stay closed to < 1e-6 m."""
    data = {**rig_dict, "bodies": [{**b, "damping": 0.0} for b in rig_dict["bodies"]]}
    chain = chain_from(data)
    assert np.abs(chain.D).max() == 0.0
    eq = solve_equilibrium(chain)
    kin = ChainState(chain, eq.q)
    A, _, _ = constraints(chain, kin)
    qd = null_space_projector(A) @ rng.standard_normal(chain.n)
    qd *= 0.05 / np.linalg.norm(task(chain, kin).J @ qd)  # the midpoint starts at 5 cm/s
    assert np.abs(A @ qd).max() < 1e-12
    plant = Plant(chain, integrator="rk4")
    q = eq.q.copy()
    E0 = sum(plant.energy(q, qd))
    U_eq = plant.energy(eq.q, np.zeros(chain.n))[1]
    moving = E0 - U_eq  # the energy that actually sloshes between kinetic and potential
    assert moving > 1e-6
    x0 = task(chain, kin).x
    drift = gap_p = gap_r = travel = 0.0
    dt = 2e-3
    for k in range(1000):
        q, qd = plant.step(q, qd, np.zeros(3), dt)
        if k % 10 == 9:
            drift = max(drift, abs(sum(plant.energy(q, qd)) - E0))
            p, r = _joint_gaps(chain, q)
            gap_p, gap_r = max(gap_p, p), max(gap_r, r)
            travel = max(travel, float(np.linalg.norm(task(chain, ChainState(chain, q)).x - x0)))
    assert travel > 1e-3  # it did move (a few mm)
    assert drift < 1e-3 * abs(E0)
    assert drift < 1e-3 * moving  # 0.1 % of the sloshing energy, not only of the total
    assert gap_p < 1e-6 and gap_r < 1e-6


def test_damping_dissipates(rig, rig_eq, rng) -> None:
    kin = ChainState(rig, rig_eq.q)
    qd = null_space_projector(constraints(rig, kin).A) @ rng.standard_normal(rig.n)
    plant = Plant(rig, integrator="rk4")
    q = rig_eq.q.copy()
    energies = [sum(plant.energy(q, qd))]
    for _ in range(5):
        for _ in range(10):
            q, qd = plant.step(q, qd, np.zeros(3), 2e-3)
        energies.append(sum(plant.energy(q, qd)))
    assert np.all(np.diff(energies) < 0.0)


def test_plant_solves_the_kkt_system_with_baumgarte(rig, rng) -> None:
    """M qdd = f + A^T lambda and A qdd + Adot qd + 2/T A qd + e/T^2 = 0, at an open state;
    inertia_scale scales theta (the paper's plant is 0.7 x nominal)."""
    plant = Plant(rig, inertia_scale=0.7, baumgarte_time=0.02)
    np.testing.assert_allclose(plant.theta, 0.7 * rig.theta_nominal, rtol=1e-15)
    q, qd = _state(rig, rng)
    q *= 0.3
    u = np.array([1.0, -0.5, 2.0])
    acc = plant.accelerations(q, qd, u)
    kin = ChainState(rig, q, qd)
    th = plant.theta
    M = mass_matrix(rig, kin, th)
    f = (gravity_force(rig, kin, th) - rig.K @ q - rig.D @ qd - coriolis_matrix(rig, kin, th) @ qd
         + tendon_force(rig, kin, u))
    A, Adot_qd, e = constraints(rig, kin)
    assert np.abs(e).max() > 1e-3  # an open configuration: stabilisation matters
    reaction = A.T @ acc.multipliers
    # tolerances: round-off through the Schur complement A M^-1 A^T at a far-open state
    np.testing.assert_allclose(M @ acc.qdd, f + reaction, rtol=0,
                               atol=1e-8 * max(abs(f).max(), abs(reaction).max()))
    T = 0.02
    np.testing.assert_allclose(A @ acc.qdd + Adot_qd + 2 / T * (A @ qd) + e / T**2, 0.0,
                               atol=1e-7 * abs(e / T**2).max())
    np.testing.assert_allclose(acc.constraint_error, e, atol=0)


@pytest.mark.parametrize(("method", "order"), [("euler", 1), ("semi_implicit", 1), ("rk4", 4)])
def test_integrator_orders(method: str, order: int) -> None:
    """Global error on a damped oscillator over 1 s falls like dt^order."""
    def f(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return -40.0 * q - 0.5 * v

    def run(dt: float) -> np.ndarray:
        q, v = np.array([1.0]), np.array([0.0])
        for _ in range(int(round(1.0 / dt))):
            q, v = integrate(method, f, q, v, dt)
        return np.concatenate([q, v])

    w_d = np.sqrt(40.0 - 0.0625)  # exact solution of q'' + 0.5 q' + 40 q = 0, q(0) = 1
    q_exact = np.exp(-0.25) * (np.cos(w_d) + 0.25 / w_d * np.sin(w_d))
    errs = [abs(run(dt)[0] - q_exact) for dt in (0.004, 0.002)]
    assert errs[0] / errs[1] == pytest.approx(2.0**order, rel=0.15)
    assert set(INTEGRATORS) == {"euler", "semi_implicit", "rk4"}
    with pytest.raises(ValueError, match="unknown integrator"):
        integrate("leapfrog", f, np.zeros(1), np.zeros(1), 0.1)


def test_projector_and_its_rank_error(rig, rig_eq) -> None:
    """P = I - A^+ A (Lemma 1): symmetric, idempotent, A P = 0, rank n - n_c; a rank-deficient A
    is refused with ConstraintRankError."""
    state = ChainState(rig, rig_eq.q)
    A = constraints(rig, state).A
    P = projector(rig, state)
    assert projector(rig, state) is P  # once per state
    np.testing.assert_array_equal(P, null_space_projector(A))
    np.testing.assert_allclose(P, P.T, atol=1e-14)
    np.testing.assert_allclose(P @ P, P, atol=1e-13)
    np.testing.assert_allclose(A @ P, 0.0, atol=1e-13)
    assert round(float(np.trace(P))) == rig.n - rig.n_c
    bad = A.copy()
    bad[7] = bad[2]  # two equal rows
    with pytest.raises(ConstraintRankError, match="lost row rank"):
        null_space_projector(bad)
    np.testing.assert_allclose(null_space_projector(np.zeros((0, 5))), np.eye(5))
    # a joint twice: its rows repeat, and the state's projector refuses them
    doubled = rig.replace(joints=(*rig.joints, rig.joints[0]))
    with pytest.raises(ConstraintRankError, match="lost row rank"):
        projector(doubled, ChainState(doubled, rig_eq.q))
