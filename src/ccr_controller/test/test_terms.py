"""The controller's per-state terms: ccr_model's ChainState with the law's projector."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_controller import terms as terms_module
from ccr_controller.terms import PROJECTOR_RCOND, StepTerms, constrained_accelerations
from ccr_model.chain import ConstraintRankError
from ccr_model.state import ChainState


def test_step_terms_are_the_model_workspace_with_the_law_projector(rig, monkeypatch) -> None:
    chain, q = rig
    qd = 1e-3 * np.random.default_rng(3).normal(size=chain.n)
    terms = StepTerms.at(chain, q, qd)
    assert isinstance(terms, ChainState)
    A = terms.constraints[0]
    np.testing.assert_array_equal(terms.P, terms_module.projector(A, PROJECTOR_RCOND))
    assert terms.P is terms.P
    # the law's rank test decides, not ClosedChain.projector's SVD
    calls = []

    def refusing(A: np.ndarray, rcond: float) -> np.ndarray:
        calls.append(rcond)
        raise ConstraintRankError("refused by the law's test")

    monkeypatch.setattr(terms_module, "projector", refusing)
    with pytest.raises(ConstraintRankError, match="law's test"):
        _ = StepTerms.at(chain, q, qd).P
    assert calls == [PROJECTOR_RCOND]


def test_plant_and_controller_share_one_state(rig) -> None:
    """The harness's plant (true theta) and controller (theta_hat) read one set of terms: the
    true M the plant uses is the one the Lyapunov function gets, computed once."""
    chain, q = rig
    terms = StepTerms.at(chain, q, np.zeros(chain.n))
    theta_true = 0.7 * chain.theta_nominal
    M = terms.mass_matrix(theta_true)
    constrained_accelerations(terms, theta_true, np.zeros(chain.n), 0.01)
    assert terms.mass_matrix(theta_true) is M
    assert terms.mass_matrix(chain.theta_nominal) is not M
