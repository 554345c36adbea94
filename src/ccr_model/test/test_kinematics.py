"""GVS kinematics: J and Jdot against finite differences, the Magnus step's order, task points,
constraint rates and tendon geometry."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from ccr_model import se3
from ccr_model.chain import ClosedChain
from ccr_model.constraints import constraints
from ccr_model.dynamics import coriolis_matrix, gravity_force, mass_matrix, regressor
from ccr_model.kinematics import integrate_pose
from ccr_model.state import ChainState
from ccr_model.statics import Equilibrium
from ccr_model.task import point, task
from ccr_model.tendons import length_change, tendon_force, tendon_map, tendons

# strain scale per mode (kx ky kz in 1/m, ex gy gz dimensionless): large, but a sane rod
MODE_SCALE = {"kx": 3.0, "ky": 6.0, "kz": 6.0, "ex": 0.1, "gy": 0.05, "gz": 0.05}
ALL_MODES = ("kx", "ky", "kz", "ex", "gy", "gz")


def _one_body(make_beam: Callable[..., dict], chain_from: Callable[..., ClosedChain],
              free: bool, backend: str) -> ClosedChain:
    base = "free" if free else {"position": [0.1, -0.2, 0.3], "rotation_rpy": [0.3, -1.1, 0.7]}
    body = make_beam(length=0.3, radius=0.002, modes=ALL_MODES, order=2, base=base,
                     quadrature_points=5)
    if free:
        body["initial_pose"] = {"position": [0.1, -0.2, 0.3], "rotation_rpy": [0.3, -1.1, 0.7]}
    return chain_from({"gravity": [0.0, 0.0, -9.81], "bodies": [body]}, backend)


def _random_state(chain: ClosedChain, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    q = np.zeros(chain.n)
    for b, sl in zip(chain.bodies, chain.slices, strict=True):
        scale = np.repeat([MODE_SCALE[m] for m in b.basis.modes], b.basis.order + 1)
        if b.free_base:
            scale = np.concatenate([[0.8, 0.8, 0.8, 0.1, 0.1, 0.1], scale])
        q[sl] = scale * rng.uniform(-1.0, 1.0, b.ndof)
    qd = rng.standard_normal(chain.n) * np.maximum(np.abs(q), 0.1)
    return q, qd


def _body_twist_fd(chain: ClosedChain, q: np.ndarray, X: float, h: float = 1e-6) -> np.ndarray:
    """6 x n: column i is the body twist of g(q, X) per unit q_i (central differences)."""
    g = ChainState(chain, q).bodies[0].at(X).g
    g_inv = se3.inv(g)
    out = np.zeros((6, chain.n))
    for i in range(chain.n):
        dq = np.zeros(chain.n)
        dq[i] = h
        gp = ChainState(chain, q + dq).bodies[0].at(X).g
        gm = ChainState(chain, q - dq).bodies[0].at(X).g
        out[:, i] = se3.vee6(g_inv @ (gp - gm) / (2 * h))
    return out


@pytest.mark.parametrize("free", [False, True], ids=["fixed_base", "free_base"])
def test_jacobian_and_rate_against_finite_differences(free: bool, backend: str, make_beam,
                                                      chain_from, rng) -> None:
    chain = _one_body(make_beam, chain_from, free, backend)
    L = chain.bodies[0].length
    h = 1e-6
    for _ in range(2):
        q, qd = _random_state(chain, rng)
        kin = ChainState(chain, q, qd)
        # the base, a quadrature node, points between nodes and the tip
        for X in (0.0, float(chain.bodies[0].quad_X[2]), 0.0123, 0.1771, L):
            st = kin.bodies[0].at(X)
            J_fd = _body_twist_fd(chain, q, X)
            np.testing.assert_allclose(st.J, J_fd, rtol=0, atol=1e-7 * max(1.0, abs(J_fd).max()))
            # Jdot = d/dt J(q + t qd) at t = 0
            Jp = ChainState(chain, q + h * qd, qd).bodies[0].at(X).J
            Jm = ChainState(chain, q - h * qd, qd).bodies[0].at(X).J
            Jdot_fd = (Jp - Jm) / (2 * h)
            np.testing.assert_allclose(st.Jdot, Jdot_fd, rtol=0,
                                       atol=1e-6 * max(1.0, abs(Jdot_fd).max()))
        if not free:
            np.testing.assert_allclose(kin.bodies[0].at(0.0).J, 0.0, atol=0)


def test_backends_agree(make_beam, chain_from, rig_dict, rng) -> None:
    """The compiled kinematics and dynamic terms equal the reference implementation."""
    ref, fast = chain_from(rig_dict, "reference"), chain_from(rig_dict, "fast")
    q, qd = _random_state(ref, rng)
    qr, qdr = rng.standard_normal(ref.n), rng.standard_normal(ref.n)
    kr, kf = ChainState(ref, q, qd), ChainState(fast, q, qd)
    for br, bf in zip(kr.bodies, kf.bodies, strict=True):
        for X in (0.0, 0.07, br.body.length):
            np.testing.assert_allclose(bf.at(X).g, br.at(X).g, rtol=0, atol=1e-13)
            np.testing.assert_allclose(bf.at(X).J, br.at(X).J, rtol=0, atol=1e-12)
            np.testing.assert_allclose(bf.at(X).Jdot, br.at(X).Jdot, rtol=0, atol=1e-11)
    pairs = [
        (mass_matrix(ref, kr), mass_matrix(fast, kf)),
        (coriolis_matrix(ref, kr), coriolis_matrix(fast, kf)),
        (gravity_force(ref, kr), gravity_force(fast, kf)),
        (regressor(ref, kr, qr, qdr), regressor(fast, kf, qr, qdr)),
        (tendon_map(ref, kr), tendon_map(fast, kf)),
        (tendons(ref, kr).S, tendons(fast, kf).S),
        *zip(constraints(ref, kr), constraints(fast, kf), strict=True),
    ]
    for a, b in pairs:
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-14 * max(1.0, abs(a).max()))


def test_magnus_step_is_fourth_order() -> None:
    """Error of g(L) against a very fine reference falls ~16x per halving of the step."""

    def xi(X: float) -> np.ndarray:  # smooth, non-constant, non-commuting 3D strain field
        return np.array([1.5 * np.sin(2.0 * X) + 0.3, 2.0 * np.cos(3.0 * X), 1.2 * X * X - 0.5,
                         1.0 + 0.2 * np.sin(X), 0.3 * np.cos(2.0 * X), 0.1 * X])

    L = 1.5
    g_ref = integrate_pose(xi, L, 4096)
    steps = [4, 8, 16, 32]
    errors = [float(np.linalg.norm(se3.log_se3(se3.inv(g_ref) @ integrate_pose(xi, L, n))))
              for n in steps]
    ratios = [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]
    assert errors[0] > 1e-6, errors  # the field is hard enough for the coarse steps to show
    for r in ratios:
        assert 14.5 < r < 17.5, (errors, ratios)
    # a constant strain is integrated exactly by one step (exp of a constant twist)
    c = np.array([0.4, -2.0, 1.0, 1.0, 0.1, 0.0])
    np.testing.assert_allclose(integrate_pose(lambda X: c, L, 1), se3.exp_se3(L * c), atol=1e-14)


def test_task_point_jacobian_and_rate(rig: ClosedChain, rng) -> None:
    q, qd = _random_state(rig, rng)
    kin = ChainState(rig, q, qd)
    p, Jp, Jdot_qd = task(rig, kin)
    h = 1e-6
    Jp_fd = np.zeros_like(Jp)
    for i in range(rig.n):
        dq = np.zeros(rig.n)
        dq[i] = h
        Jp_fd[:, i] = (task(rig, ChainState(rig, q + dq)).x - task(rig, ChainState(rig, q - dq)).x
                       ) / (2 * h)
    np.testing.assert_allclose(Jp, Jp_fd, rtol=0, atol=1e-7)
    # Jdot qdot = d/dt (J qdot) along q + t qdot with qdot constant
    Jpp = task(rig, ChainState(rig, q + h * qd, qd)).J
    Jpm = task(rig, ChainState(rig, q - h * qd, qd)).J
    np.testing.assert_allclose(Jdot_qd, (Jpp - Jpm) @ qd / (2 * h), rtol=0,
                               atol=1e-6 * max(1.0, abs(Jdot_qd).max()))
    # the task point is the rod midpoint and point() agrees with task()
    assert rig.bodies[rig.task_point.body].name == "rod"
    assert rig.task_point.X == pytest.approx(0.11)
    np.testing.assert_allclose(point(rig, kin, rig.task_point.body, 0.11)[0], p, atol=0)


def test_constraint_rate_terms(rig: ClosedChain, rig_eq: Equilibrium, rng) -> None:
    """Adot qdot against finite differences of A; at a closed configuration de/dt = A qdot."""
    h = 1e-6
    q, qd = _random_state(rig, rng)
    A, Adot_qd, _ = constraints(rig, ChainState(rig, q, qd))
    Ap = constraints(rig, ChainState(rig, q + h * qd)).A
    Am = constraints(rig, ChainState(rig, q - h * qd)).A
    np.testing.assert_allclose(Adot_qd, (Ap - Am) @ qd / (2 * h), rtol=0,
                               atol=1e-6 * max(1.0, abs(Adot_qd).max()))
    q0 = rig_eq.q
    A0, _, e0 = constraints(rig, ChainState(rig, q0))
    assert np.abs(e0).max() < 1e-9
    qd = rng.standard_normal(rig.n)
    ep = constraints(rig, ChainState(rig, q0 + h * qd)).e
    em = constraints(rig, ChainState(rig, q0 - h * qd)).e
    np.testing.assert_allclose(A0 @ qd, (ep - em) / (2 * h), rtol=0, atol=1e-7)


def test_tendon_geometry(rig: ClosedChain, rng) -> None:
    """dS/dq against finite differences of S; for bending-only arms S = int (kz ry - ky rz) dX."""
    h = 1e-7
    q, _ = _random_state(rig, rng)
    kin = ChainState(rig, q)
    def every_tendon(state: ChainState) -> tuple[np.ndarray, np.ndarray]:
        """S and dS/dq of every tendon, actuated or not (u4 has no motor)."""
        rows = [length_change(rig, state, i) for i in range(len(rig.tendons))]
        return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])

    S, dS = every_tendon(kin)
    actuated = tendons(rig, kin)
    np.testing.assert_array_equal(actuated.S, S[rig.actuated])
    np.testing.assert_array_equal(actuated.dS, dS[rig.actuated])
    for i in range(rig.n):
        dq = np.zeros(rig.n)
        dq[i] = h
        Sp, _ = every_tendon(ChainState(rig, q + dq))
        Sm, _ = every_tendon(ChainState(rig, q - dq))
        np.testing.assert_allclose(dS[:, i], (Sp - Sm) / (2 * h), rtol=0, atol=1e-9)
    for row, t in enumerate(rig.tendons):
        body, sl = rig.bodies[t.body], rig.slices[t.body]
        k = np.array([phi @ q[sl][body.n_base:] for phi in body.phi_quad])  # (N, 6)
        ry, rz = t.offset
        expected = float(body.quad_w @ (k[:, 2] * ry - k[:, 1] * rz))
        assert S[row] == pytest.approx(expected, rel=1e-12, abs=1e-15)
    # B is dS/dq^T of the actuated tendons, and tau = B u for bending-only bases
    B = tendon_map(rig, kin)
    assert B.shape == (rig.n, 3)
    np.testing.assert_allclose(B, dS[rig.actuated].T, atol=0)
    u = np.array([1.5, -2.0, 0.7])
    np.testing.assert_allclose(tendon_force(rig, kin, u), B @ u, rtol=1e-12, atol=1e-15)
