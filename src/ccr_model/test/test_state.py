"""The model is immutable, a state computes each term once, the backends agree."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccr_model import backend_reference
from ccr_model import chain as chain_module
from ccr_model.chain import ClosedChain, FrozenChainError
from ccr_model.constraints import constraints, null_space_projector, projector
from ccr_model.dynamics import (
    coriolis_force,
    coriolis_matrix,
    free_force,
    gravity_force,
    kinetic_energy,
    mass_matrix,
    potential_energy,
    regressor,
)
from ccr_model.state import ChainState
from ccr_model.task import task
from ccr_model.tendons import tendon_force, tendon_map, tendons


def _state(chain: ClosedChain, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return 1e-2 * rng.standard_normal(chain.n), 1e-1 * rng.standard_normal(chain.n)


def test_a_chain_cannot_be_changed(rig) -> None:
    with pytest.raises(FrozenChainError, match="immutable"):
        rig.backend = "reference"
    with pytest.raises(FrozenChainError):
        rig.task_point = None
    with pytest.raises(FrozenChainError):
        del rig.K
    with pytest.raises(dataclasses.FrozenInstanceError):
        rig.task_point.X = 0.1
    with pytest.raises(dataclasses.FrozenInstanceError):
        rig.joints[0].offset = np.eye(4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rig.bodies[0].base_pose = np.eye(4)
    with pytest.raises(TypeError):
        rig.bodies[0] = rig.bodies[1]  # a tuple
    for array in (rig.K, rig.D, rig.gravity, rig.theta_nominal, rig.actuated,
                  rig.bodies[0].base_pose, rig.bodies[0].phi_quad, rig.bodies[0].quad_w,
                  rig.joints[0].offset, rig.joints[0].world_pose, rig.joints[0].Ad_offset_inv,
                  rig.tendons[0].r):
        with pytest.raises(ValueError, match="read-only"):
            array[..., 0] = 1.0


def test_variants_are_new_chains(rig) -> None:
    moved = rig.with_task_point(X=0.05)
    assert moved.task_point.X == 0.05 and rig.task_point.X == pytest.approx(0.11)
    assert moved.bodies == rig.bodies and moved is not rig
    ref = rig.with_backend("reference")
    assert ref.backend == "reference" and ref.backend_module is backend_reference
    assert rig.replace(gravity=np.zeros(3)).gravity.tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="outside"):
        rig.with_task_point(X=1.0)
    with pytest.raises(ValueError, match="backend 'gpu' unavailable"):
        rig.with_backend("gpu")
    with pytest.raises(TypeError, match="unknown field"):
        rig.replace(stiffness=1.0)


def test_the_packed_chain_is_built_once(rig) -> None:
    assert rig.pack() is rig.pack()
    np.testing.assert_array_equal(rig.pack().K, rig.K)


def test_a_state_holds_the_kinematics(rig, rng) -> None:
    q, qd = _state(rig, rng)
    st = ChainState(rig, q, qd)
    assert st.chain is rig and st.q is q and st.qd is qd
    assert len(st.bodies) == len(rig.bodies)
    np.testing.assert_array_equal(ChainState(rig, q).qd, np.zeros(rig.n))
    with pytest.raises(ValueError, match="shape"):
        ChainState(rig, np.zeros(rig.n + 1))


def test_a_state_answers_for_its_own_chain_only(rig, rng) -> None:
    """A variant is a new chain: a state of the rig is not one of it (its terms would differ)."""
    st = ChainState(rig, *_state(rig, rng))
    with pytest.raises(ValueError, match="another chain"):
        mass_matrix(rig.with_backend("reference"), st)


def test_each_term_is_computed_once(chain_from, rig_dict, rng, monkeypatch) -> None:
    """Every term asked for twice (and by two users: controller and plant thetas) is computed once
    per state and per argument: the backend is called once per body and term."""
    chain = chain_from(rig_dict, "reference")
    calls: dict[str, int] = {}
    for name in ("body_kinematics", "body_mass", "body_coriolis", "body_gravity",
                 "body_regressor", "joint_error", "tendon_length_change"):
        original = getattr(backend_reference, name)

        def counted(*args, _name=name, _f=original):
            calls[_name] = calls.get(_name, 0) + 1
            return _f(*args)

        monkeypatch.setattr(backend_reference, name, counted)
    q, qd = _state(chain, rng)
    st = ChainState(chain, q, qd)
    nb, m = len(chain.bodies), len(chain.actuated)
    theta_hat, theta_true = 0.7 * chain.theta_nominal, chain.theta_nominal.copy()
    qd_r, qdd_r = rng.standard_normal(chain.n), rng.standard_normal(chain.n)
    for _ in range(3):
        for theta in (theta_hat, theta_true):
            M = mass_matrix(chain, st, theta)
            coriolis_force(chain, st, theta)
            coriolis_matrix(chain, st, theta)
            gravity_force(chain, st, theta)
            free_force(chain, st, theta)
            potential_energy(chain, st, theta)
        constraints(chain, st)
        task(chain, st)
        tendons(chain, st)
        projector(chain, st)
        tendon_map(chain, st)
        Y = regressor(chain, st, qd_r, qdd_r)
    assert calls == {"body_kinematics": nb, "body_mass": 2 * nb, "body_coriolis": 2 * nb,
                     "body_gravity": 2 * nb, "body_regressor": nb,
                     "joint_error": len(chain.joints), "tendon_length_change": m}
    assert mass_matrix(chain, st, theta_true.copy()) is M  # same value, same entry
    assert projector(chain, st) is projector(chain, st)
    assert regressor(chain, st, qd_r.copy(), qdd_r.copy()) is Y
    regressor(chain, st, qd_r, 2.0 * qdd_r)
    assert calls["body_regressor"] == 2 * nb  # another argument: computed again


def test_the_terms_are_the_formulas(rig, rng) -> None:
    """The derived terms are what their definitions say, from the cached parts."""
    q, qd = _state(rig, rng)
    st = ChainState(rig, q, qd)
    th = 0.8 * rig.theta_nominal
    np.testing.assert_array_equal(coriolis_force(rig, st, th), coriolis_matrix(rig, st, th) @ qd)
    np.testing.assert_array_equal(
        free_force(rig, st, th),
        gravity_force(rig, st, th) - rig.K @ q - rig.D @ qd - coriolis_matrix(rig, st, th) @ qd)
    np.testing.assert_array_equal(projector(rig, st),
                                  null_space_projector(constraints(rig, st).A))
    np.testing.assert_array_equal(tendon_map(rig, st), tendons(rig, st).dS.T)
    u = np.array([1.0, -2.0, 0.5])
    np.testing.assert_array_equal(tendon_force(rig, st, u, linear=True), tendon_map(rig, st) @ u)
    assert kinetic_energy(rig, st, th) == 0.5 * qd @ mass_matrix(rig, st, th) @ qd
    assert mass_matrix(rig, st) is mass_matrix(rig, st, rig.theta_nominal)  # default nominal
    with pytest.raises(ValueError, match="theta must have shape"):
        mass_matrix(rig, st, np.ones(3))


def test_backends_agree_through_the_state(chain_from, rig_dict, rng) -> None:
    ref, fast = chain_from(rig_dict, "reference"), chain_from(rig_dict, "fast")
    assert fast.backend_module is chain_module.backend_fast
    q, qd = _state(ref, rng)
    qd_r, qdd_r = rng.standard_normal(ref.n), rng.standard_normal(ref.n)
    sr, sf = ChainState(ref, q, qd), ChainState(fast, q, qd)
    th = 0.9 * ref.theta_nominal

    def both(term, *args):
        return term(ref, sr, *args), term(fast, sf, *args)

    pairs = [both(mass_matrix, th), both(coriolis_force, th), both(gravity_force, th),
             both(free_force, th), both(regressor, qd_r, qdd_r), both(projector),
             *zip(*both(constraints), strict=True), *zip(*both(task), strict=True),
             *zip(*both(tendons), strict=True)]
    for a, b in pairs:
        np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(a).max()))
