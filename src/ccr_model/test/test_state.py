"""The model is immutable, the per-state workspace computes each term once, backends agree."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccr_model import backend_reference
from ccr_model import chain as chain_module
from ccr_model.chain import ClosedChain, FrozenChainError
from ccr_model.state import ChainState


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


def test_kinematics_is_the_workspace(rig, rng) -> None:
    q, qd = _state(rig, rng)
    st = rig.kinematics(q, qd)
    assert isinstance(st, ChainState) and st.chain is rig
    assert st.q is not None and len(st.bodies) == len(rig.bodies)
    with pytest.raises(ValueError, match="shape"):
        rig.kinematics(np.zeros(rig.n + 1))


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
    st = chain.kinematics(q, qd)
    nb, m = len(chain.bodies), len(chain.actuated)
    theta_hat, theta_true = 0.7 * chain.theta_nominal, chain.theta_nominal.copy()
    qd_r, qdd_r = rng.standard_normal(chain.n), rng.standard_normal(chain.n)
    for _ in range(3):
        for theta in (theta_hat, theta_true):
            M = st.mass_matrix(theta)
            st.coriolis_force(theta)
            st.coriolis_matrix(theta)
            st.gravity_force(theta)
            st.free_force(theta)
        _ = (st.constraints, st.task, st.tendons, st.P, st.B)
        Y = st.regressor(qd_r, qdd_r)
    assert calls == {"body_kinematics": nb, "body_mass": 2 * nb, "body_coriolis": 2 * nb,
                     "body_gravity": 2 * nb, "body_regressor": nb,
                     "joint_error": len(chain.joints), "tendon_length_change": m}
    assert st.mass_matrix(theta_true.copy()) is M  # same value, same entry
    assert st.regressor(qd_r.copy(), qdd_r.copy()) is Y
    st.regressor(qd_r, 2.0 * qdd_r)
    assert calls["body_regressor"] == 2 * nb  # another argument: computed again


def test_the_workspace_equals_the_chain_terms(rig, rng) -> None:
    q, qd = _state(rig, rng)
    st = rig.kinematics(q, qd)
    th = 0.8 * rig.theta_nominal
    np.testing.assert_array_equal(st.mass_matrix(th), rig.mass_matrix(st, th))
    np.testing.assert_array_equal(st.coriolis_force(th), rig.coriolis_matrix(st, th) @ qd)
    np.testing.assert_array_equal(
        st.free_force(th),
        rig.gravity_force(st, th) - rig.K @ q - rig.D @ qd - rig.coriolis_matrix(st, th) @ qd)
    for mine, theirs in zip(st.constraints, rig.constraints(st), strict=True):
        np.testing.assert_array_equal(mine, theirs)
    np.testing.assert_array_equal(st.P, rig.projector(st.constraints[0]))
    np.testing.assert_array_equal(st.B, rig.tendon_map(st))
    u = np.array([1.0, -2.0, 0.5])
    np.testing.assert_array_equal(st.tendon_force(u), rig.tendon_force(st, u))
    assert st.kinetic_energy(th) == rig.kinetic_energy(st, th)
    assert st.potential_energy(th) == rig.potential_energy(st, th)


def test_backends_agree_through_the_workspace(chain_from, rig_dict, rng) -> None:
    ref, fast = chain_from(rig_dict, "reference"), chain_from(rig_dict, "fast")
    assert fast.backend_module is chain_module.backend_fast
    q, qd = _state(ref, rng)
    qd_r, qdd_r = rng.standard_normal(ref.n), rng.standard_normal(ref.n)
    sr, sf = ref.kinematics(q, qd), fast.kinematics(q, qd)
    th = 0.9 * ref.theta_nominal
    pairs = [(sr.mass_matrix(th), sf.mass_matrix(th)),
             (sr.coriolis_force(th), sf.coriolis_force(th)),
             (sr.gravity_force(th), sf.gravity_force(th)),
             (sr.free_force(th), sf.free_force(th)),
             (sr.regressor(qd_r, qdd_r), sf.regressor(qd_r, qdd_r)),
             *zip(sr.constraints, sf.constraints, strict=True),
             *zip(sr.task, sf.task, strict=True),
             *zip(sr.tendons, sf.tendons, strict=True),
             (sr.P, sf.P)]
    for a, b in pairs:
        np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(a).max()))
