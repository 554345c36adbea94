"""The packed plant kernel (ccr_model.fast.plant.plant_accelerations) against the reference path,
and the KKT solve."""


import numpy as np
import pytest

from ccr_model.config import default_system_path, load_system
from ccr_model.constraints import constraints, null_space_projector
from ccr_model.dynamics import mass_matrix
from ccr_model.fast import linalg
from ccr_model.plant import Plant
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium


@pytest.fixture(scope="module")
def chains():
    fast = load_system(default_system_path())
    reference = fast.with_backend("reference")
    return fast, reference, solve_equilibrium(fast).q


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fused_plant_equals_the_reference_on_random_states(chains, seed) -> None:
    fast, reference, q_eq = chains
    rng = np.random.default_rng(seed)
    # states about the rig's rest shape, moved along the loop-closure manifold (far off it the
    # Baumgarte term makes qdd ~1e6 and both paths lose digits to the conditioning of
    # A M^-1 A^T)
    A = constraints(fast, ChainState(fast, q_eq)).A
    q = q_eq + null_space_projector(A) @ rng.normal(0.0, 0.05, fast.n)
    qd = rng.normal(0.0, 1.0, fast.n)
    u = rng.uniform(-20.0, 20.0, len(fast.actuated))  # both sides of the pairs
    pf = Plant(fast, inertia_scale=0.7)
    pr = Plant(reference, inertia_scale=0.7)
    assert pf._packed is not None and pr._packed is None
    a, b = pf.accelerations(q, qd, u), pr.accelerations(q, qd, u)
    # the terms agree to round-off (test_dynamics); the KKT solve amplifies that by the
    # conditioning of M (~1e8 on the rig) and of A M^-1 A^T (~3e8), so the two accelerations
    # agree to ~1e-9 relative: the precision the problem itself allows
    assert np.max(np.abs(a.qdd - b.qdd)) < 1e-8 * np.max(np.abs(b.qdd))
    assert np.max(np.abs(a.constraint_error - b.constraint_error)) < 1e-12
    assert np.max(np.abs(a.multipliers - b.multipliers)) < 1e-8 * np.max(np.abs(b.multipliers))
    kin = ChainState(fast, q, qd)
    M = mass_matrix(fast, kin, pf.theta)
    assert np.linalg.cond(M) > 1e7  # why the tolerance is what it is
    # and so do whole steps
    qa, va = pf.step(q, qd, u, 3.5e-4)
    qb, vb = pr.step(q, qd, u, 3.5e-4)
    np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-12)
    np.testing.assert_allclose(va, vb, rtol=0, atol=1e-8 * np.max(np.abs(vb)))


@pytest.mark.parametrize("nc", [0, 1, 5])
def test_kkt_solve_equals_the_dense_saddle_point_system(nc) -> None:
    """fast.linalg.kkt_accelerations (forward substitutions, Schur complement Z^T Z) against the
    whole system [[M, -A^T], [A, 0]] [qdd; lambda] = [f; gamma] solved densely, with M block
    diagonal as the chain's is (its envelope skips the zero blocks)."""
    rng = np.random.default_rng(nc)
    n, T = 9, 0.02
    M = np.zeros((n, n))
    for lo, hi in ((0, 3), (3, 7), (7, 9)):
        B = rng.normal(size=(hi - lo, hi - lo))
        M[lo:hi, lo:hi] = B @ B.T + (hi - lo) * np.eye(hi - lo)
    f, qd = rng.normal(size=n), rng.normal(size=n)
    A, Adot_qd, e = rng.normal(size=(nc, n)), rng.normal(size=nc), rng.normal(size=nc)
    qdd, lam = linalg.kkt_accelerations(M, f, A, Adot_qd, e, qd, T)
    gamma = -Adot_qd - 2.0 / T * (A @ qd) - e / T**2
    K = np.block([[M, -A.T], [A, np.zeros((nc, nc))]])
    x = np.linalg.solve(K, np.concatenate([f, gamma]))
    np.testing.assert_allclose(qdd, x[:n], rtol=0, atol=1e-11 * np.abs(x[:n]).max())
    np.testing.assert_allclose(lam, x[n:], rtol=0, atol=1e-11 * np.max(np.abs(x[n:]), initial=1.0))
    assert lam.shape == (nc,)
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        linalg.kkt_accelerations(-M, f, A, Adot_qd, e, qd, T)
