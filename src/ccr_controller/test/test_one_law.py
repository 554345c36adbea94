"""One control law run two ways: the compiled loop (fused.py) equals the reference harness.

Both paths call kernel.py's law; they differ in how the model terms are evaluated (one numba
call per run against ClosedChain's methods per step) and in the plant's integration code. The
comparison covers three geometries (the rig, a lone cantilever with no loop, an arm carrying a
free rod), every integrator, every controller and both adaptation laws.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller.adaptation import Adaptation
from ccr_controller.simulation import SimulationConfig, _fused_eligible, simulate
from ccr_model import config
from ccr_model.config import default_system_path, load_system
from ccr_model.plant import INTEGRATORS
from ccr_model.statics import solve_equilibrium

ARM = {"length": 0.3, "radius": 0.0009, "density": 39317.0, "youngs_modulus": 120.0e9,
       "poisson_ratio": 0.3, "damping": 2.7e8, "strain": {"modes": ["ky", "kz"], "order": 1},
       "quadrature_points": 5}


def _cantilever():
    """One vertical arm with two tendon pairs, task point at its tip (n = 4, no loop)."""
    return config.system_from_dict({
        "gravity": [0, 0, -9.81],
        "bodies": [{"name": "arm", **ARM,
                    "base": {"position": [0, 0, 0], "rotation_rpy": [0, -np.pi / 2, 0]}}],
        "tendons": [{"name": "u1", "body": "arm", "offset": [0.0, -0.0018]},
                    {"name": "u2", "body": "arm", "offset": [0.0018, 0.0]}],
        "task_point": {"body": "arm", "X": 0.3}})


def _arm_and_rod():
    """An arm holding a free rod at its tip (n = 4 + 8, one joint: n_c = 6)."""
    return config.system_from_dict({
        "gravity": [0, 0, -9.81],
        "bodies": [{"name": "arm", **ARM,
                    "base": {"position": [0, 0, 0], "rotation_rpy": [0, -np.pi / 2, 0]}},
                   {"name": "rod", "length": 0.15, "radius": 0.0008, "density": 6450.0,
                    "youngs_modulus": 50.0e9, "poisson_ratio": 0.3, "damping": 1.1e8,
                    "strain": {"modes": ["ky", "kz"], "order": 0}, "quadrature_points": 5,
                    "base": "free"}],
        "joints": [{"type": "fixed", "a": "arm:tip", "b": "rod:base",
                    "offset_rpy": [0.0, np.pi / 2, 0.0]}],
        "tendons": [{"name": "u1", "body": "arm", "offset": [0.0, -0.0018]},
                    {"name": "u2", "body": "arm", "offset": [0.0018, 0.0]}],
        "task_point": {"body": "rod", "X": 0.15}})


@pytest.fixture(scope="module", params=["rig", "cantilever", "arm_and_rod"])
def geometry(request):
    chain = {"rig": lambda: load_system(default_system_path()), "cantilever": _cantilever,
             "arm_and_rod": _arm_and_rod}[request.param]()
    return request.param, chain, solve_equilibrium(chain).q


COMPOSITE = Adaptation(law="composite", kappa=1e3, filter_time=2e-3)
CASES = [("adaptive", None), ("adaptive", COMPOSITE), ("nominal", None), ("baseline", None),
         ("oracle", None)]


def _config(mode: str, adaptation: Adaptation | None, integrator: str, fused: bool
            ) -> SimulationConfig:
    extra = {} if adaptation is None else {"adaptation": adaptation}
    return SimulationConfig(scenario="tracking", mode=mode, duration=0.02, dt=4e-4,
                            integrator=integrator, fused=fused, **extra)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize(("mode", "adaptation"), CASES,
                         ids=[f"{m}-{'composite' if a else 'paper'}" for m, a in CASES])
def test_compiled_loop_equals_the_reference(geometry, integrator, mode, adaptation) -> None:
    name, chain, q0 = geometry
    cfg = _config(mode, adaptation, integrator, True)
    assert _fused_eligible(chain, cfg)
    a = simulate(chain, cfg, q0)
    b = simulate(chain, _config(mode, adaptation, integrator, False), q0)
    assert a.failure is None and b.failure is None, (a.failure, b.failure)
    assert a.steps == b.steps == 50
    assert np.max(np.abs(b.e)) > 1e-4  # the run moves: not a trivial comparison
    np.testing.assert_allclose(a.e, b.e, rtol=0, atol=1e-10 * np.max(np.abs(b.e)))
    # atol: a coordinate that is exactly 0 at the start (the arm-and-rod geometry's y) comes out
    # as ~1e-17 m on one path, which no relative tolerance admits
    np.testing.assert_allclose(a.x, b.x, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-8 * max(1.0, np.max(np.abs(b.u))))
    np.testing.assert_array_equal(a.saturated, b.saturated)
    # the estimate as a vector, sample by sample. The two paths sum M, C qd and F_g in
    # different orders; the composite law (kappa = 1e3, normalized by |Phi|^2) carries that
    # rounding into theta_hat at about 1e-10 of its norm over these 50 steps, so the bound
    # sits a few times above it (a wrong formula moves theta_hat by orders more)
    diff = np.linalg.norm(a.theta_hat - b.theta_hat, axis=1)
    assert np.all(diff <= 5e-10 * np.linalg.norm(b.theta_hat, axis=1))
    if mode == "adaptive":
        assert np.max(np.abs(b.theta_hat[-1] - b.theta_hat[0])) > 0.0
    np.testing.assert_allclose(a.V, b.V, rtol=1e-8)
    assert a.metrics["saturation_events"] == b.metrics["saturation_events"]


def test_the_law_projector_and_its_rank_test() -> None:
    """linalg.projector (both paths' P): an orthogonal projector onto the null space of A, and
    'rank lost' for an A with dependent rows, where the reference path raises."""
    from ccr_model.constraints import PROJECTOR_RCOND, ConstraintRankError, null_space_projector
    from ccr_model.fast import linalg

    rng = np.random.default_rng(7)
    A = rng.normal(size=(12, 16))
    P, ok = linalg.projector(A, PROJECTOR_RCOND)
    assert ok
    np.testing.assert_allclose(P @ P, P, atol=1e-12)
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    np.testing.assert_allclose(A @ P, 0.0, atol=1e-12)
    assert np.linalg.matrix_rank(P) == 4
    bad = A.copy()
    bad[5] = bad[2] + 1e-14 * bad[7]
    assert not linalg.projector(bad, PROJECTOR_RCOND)[1]
    # rounding leaves a repeated row a pivot near sqrt(eps), not 0: the test must see past it
    for _ in range(50):
        twice = rng.normal(size=(12, 16))
        i, j = rng.choice(12, 2, replace=False)
        twice[i] = twice[j]
        assert not linalg.projector(twice, PROJECTOR_RCOND)[1]
    with pytest.raises(ConstraintRankError, match="lost row rank"):
        null_space_projector(bad)
    np.testing.assert_array_equal(linalg.projector(np.zeros((0, 5)), PROJECTOR_RCOND)[0], np.eye(5))
