"""Midpoint estimators against the full closed chain's own midpoint."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model import se3
from ccr_model.config import system_from_dict
from ccr_model.dynamics import potential_energy
from ccr_model.state import ChainState
from ccr_vicon_bridge.midpoint import (
    ChainEstimator,
    ChordEstimator,
    EstimatorConfigError,
    RodModelEstimator,
    make_estimator,
    rod_clamps,
)


def test_clamps_are_read_from_the_joints(chain) -> None:
    rod, base, tip = rod_clamps(chain)
    assert chain.bodies[rod].name == "rod"
    assert (base.body, tip.body) == ("arm1", "arm2")
    np.testing.assert_allclose(base.offset, np.eye(4))
    np.testing.assert_allclose(tip.offset, chain.joints[1].offset)  # the rig's pi about z
    assert abs(tip.offset[0, 0] + 1.0) < 1e-12


@pytest.mark.parametrize("state", ["rest", "tensioned"])
def test_model_estimator_reproduces_the_chain_midpoint(chain, state, request) -> None:
    """Exact tip poses of the full chain's equilibrium (zero tension, and 10 N on u1, u2, u3) -> the
    chain's own task point within 0.1 mm (it is exact to round-off); the chord is ~30 mm off."""
    pose = request.getfixturevalue(state)
    model = make_estimator("model", chain)
    chord = make_estimator("chord", chain)
    est = model.estimate(pose.tips)
    assert est.method == "model" and est.converged
    err = np.linalg.norm(est.point - pose.midpoint)
    assert err < 1e-4, f"model estimator {1e3 * err:.4f} mm from the chain's midpoint"
    assert est.clamp_error < 1e-9
    chord_err = np.linalg.norm(chord.estimate(pose.tips).point - pose.midpoint)
    print(f"{state}: model {1e3 * err:.2e} mm, chord {1e3 * chord_err:.2f} mm")
    assert 0.02 < chord_err < 0.05


@pytest.mark.parametrize("state", ["rest", "tensioned"])
def test_chain_estimator_gives_back_the_chain_configuration(chain, marker_set, state,
                                                            request) -> None:
    """Exact tip poses of the full chain's equilibrium: the chain estimator's q is the chain's
    (1e-8), its task point the chain's midpoint, and a still chain has qdot = 0."""
    pose = request.getfixturevalue(state)
    est = make_estimator("chain", chain, tip_markers={t.body: t.points for t in marker_set.tips})
    assert isinstance(est, ChainEstimator)
    for k in range(3):
        out = est.estimate(pose.tips, 0.04 * k)
        assert out.method == "chain" and out.converged
        st = out.chain_state
        assert np.abs(st.q - pose.q).max() < 1e-8
        assert np.linalg.norm(out.point - pose.midpoint) < 1e-9
        assert st.constraint_error < 1e-10 and np.abs(st.qdot).max() < 1e-6
    assert st.potential_energy == pytest.approx(potential_energy(chain, ChainState(chain, pose.q)))


def test_chain_estimator_filters_the_velocity_unless_restarted(chain, rest, tensioned) -> None:
    """A jump from rest to the tensioned tips: the midpoint is the frame's fit at once, the
    velocity goes through the filter (non-zero after the jump, back to nil 1.5 s later);
    restarted at the jump, the velocity is zero at once."""
    est = ChainEstimator(chain)
    est.estimate(rest.tips, 0.0)
    jumped = est.estimate(tensioned.tips, 0.04)
    assert np.linalg.norm(jumped.point - tensioned.midpoint) < 1e-9
    assert np.abs(jumped.chain_state.qdot).max() > 0.1
    for k in range(2, 40):
        settled = est.estimate(tensioned.tips, 0.04 * k)
    assert np.abs(settled.chain_state.qdot).max() < 1e-3
    est.estimate(rest.tips, 2.0)
    restarted = est.estimate(tensioned.tips, 2.04, restart=True)
    assert np.linalg.norm(restarted.point - tensioned.midpoint) < 1e-9
    assert np.array_equal(restarted.chain_state.qdot, np.zeros(chain.n))


def test_chain_estimator_falls_back_to_the_chord_on_incompatible_tips(chain, rest) -> None:
    est = ChainEstimator(chain)
    far = dict(rest.tips)
    far["arm2"] = se3.pose(np.array([0.05, 0.0, 0.0]), np.eye(3)) @ rest.tips["arm2"]
    out = est.estimate(far, 0.0)
    assert out.method == "chord" and not out.converged and out.chain_state is None
    np.testing.assert_allclose(out.point, ChordEstimator(chain).estimate(far).point, atol=1e-15)
    good = est.estimate(rest.tips, 0.04)
    assert good.method == "chain" and np.linalg.norm(good.point - rest.midpoint) < 1e-9


def test_tensioned_and_rest_midpoints_differ(rest, tensioned) -> None:
    assert np.linalg.norm(rest.midpoint - tensioned.midpoint) > 8e-3  # so the test above has teeth


def test_warm_start_follows_a_moving_chain_and_is_cheap(chain, rest, truth_of) -> None:
    """A path of equilibria from rest to the tensioned one, estimated frame by frame with warm
    starts: every frame exact; the per-frame cost a few ms at most (median reported)."""
    model = RodModelEstimator(chain)
    from ccr_model.statics import solve_equilibrium
    q = rest.q
    costs = []
    for s in np.linspace(0.0, 1.0, 11):
        q = solve_equilibrium(chain, tensions=s * np.array([10.0, 10.0, 10.0]), q0=q).q
        pose = truth_of(q)
        for _ in range(3):
            est = model.estimate(pose.tips)
            costs.append(est.seconds)
            assert np.linalg.norm(est.point - pose.midpoint) < 1e-6
    median = float(np.median(costs))
    print(f"model estimator: median {1e3 * median:.3f} ms, max {1e3 * max(costs):.3f} ms")
    assert median < 5e-3


def test_noisy_clamps_give_a_nearby_midpoint(chain, rest) -> None:
    """Tip poses perturbed like a 0.5 mm marker fit (0.25 mm, 15 mrad): the model estimate stays
    within ~1 mm (the clamps are no longer compatible; the least-squares solve still converges)."""
    rng = np.random.default_rng(7)
    model = RodModelEstimator(chain)
    errs = []
    for _ in range(30):
        tips = {}
        for body, g in rest.tips.items():
            d = se3.pose(0.25e-3 * rng.standard_normal(3),
                         se3.exp_se3(np.concatenate([0.015 * rng.standard_normal(3),
                                                     np.zeros(3)]))[:3, :3])
            tips[body] = g @ d
        est = model.estimate(tips)
        assert est.converged and est.method == "model"
        errs.append(np.linalg.norm(est.point - rest.midpoint))
    rms = float(np.sqrt(np.mean(np.square(errs))))
    print(f"noisy clamps: midpoint RMS error {1e3 * rms:.3f} mm, max {1e3 * max(errs):.3f} mm")
    assert rms < 1.0e-3


def test_rod_weight_does_not_move_the_estimate_with_the_rig_basis(chain, tensioned) -> None:
    """The rig's rod (2 constant curvatures) is fixed by its clamps: the estimate is the same for
    the nominal and the 0.7 x nominal rod (the sim plant's), so the inertia bias is nil."""
    a = RodModelEstimator(chain, inertia_scale=1.0).estimate(tensioned.tips).point
    b = RodModelEstimator(chain, inertia_scale=0.7).estimate(tensioned.tips).point
    assert np.linalg.norm(a - b) < 1e-9


def test_a_system_whose_rod_is_not_held_by_two_tips_is_refused(chain) -> None:
    body = {"name": "rod", "length": 0.2, "radius": 0.001, "density": 6450.0,
            "youngs_modulus": 5e10, "poisson_ratio": 0.3, "strain": {"modes": ["ky"], "order": 0},
            "base": {"position": [0, 0, 0]}}
    lone = system_from_dict({"bodies": [body]})
    with pytest.raises(EstimatorConfigError, match="clamped at both ends"):
        ChordEstimator(lone)
    with pytest.raises(ValueError, match="unknown estimator"):
        make_estimator("spline", chain)



def test_incompatible_clamps_fall_back_to_the_chord(chain, rest) -> None:
    """Tips 5 cm farther apart than any rod of this length allows: the model solve is refused
    (clamp error above 1 cm), the chord is returned and flagged, and the next good frame is the
    model's again."""
    model = RodModelEstimator(chain)
    far = dict(rest.tips)
    far["arm2"] = se3.pose(np.array([0.05, 0.0, 0.0]), np.eye(3)) @ rest.tips["arm2"]
    est = model.estimate(far)
    assert est.method == "chord" and not est.converged
    chord = ChordEstimator(chain).estimate(far).point
    np.testing.assert_allclose(est.point, chord, atol=1e-15)
    good = model.estimate(rest.tips)
    assert good.method == "model" and np.linalg.norm(good.point - rest.midpoint) < 1e-9


def test_why_least_squares_solve_equilibrium_refuses_measured_clamps(chain, rest) -> None:
    """The reason the estimator does not call solve_equilibrium: on the rod alone between the
    clamps it converges for exactly compatible clamp poses, but 0.2 mm of measurement error (no
    rod shape fits both clamps then) makes it fail, while the least-squares solve answers."""
    from ccr_model.statics import EquilibriumError, solve_equilibrium

    model = RodModelEstimator(chain)
    model.estimate(rest.tips)
    q0 = np.concatenate([np.zeros(6), model._strain])
    rod = model.chain
    assert solve_equilibrium(rod, q0=q0).residual < 1e-9  # exact clamps (set by estimate)
    off = dict(rest.tips)
    off["arm2"] = rest.tips["arm2"] @ se3.pose(np.array([2e-4, 0.0, 0.0]), np.eye(3))
    est = model.estimate(off)
    assert est.method == "model" and 1e-5 < est.clamp_error < 2e-4
    assert np.linalg.norm(est.point - rest.midpoint) < 2e-4
    rod = model.chain  # the rod between this frame's (measured) clamps
    with pytest.raises(EquilibriumError):
        solve_equilibrium(rod, q0=q0)


def test_a_warmed_up_chain_estimator_answers_as_a_fresh_one(chain, rest, tensioned) -> None:
    """warm_up leaves nothing behind: the frames after it give what a fresh estimator gives
    (the same fit and the same filtered velocity), and the fit started from the start
    configuration again."""
    fresh, warmed = ChainEstimator(chain), ChainEstimator(chain)
    warmed.warm_up()
    assert not warmed.state.configuration.warm
    for k, pose in enumerate((rest, tensioned, tensioned)):
        a = fresh.estimate(pose.tips, 0.04 * (k + 1))
        b = warmed.estimate(pose.tips, 0.04 * (k + 1))
        np.testing.assert_allclose(b.point, a.point, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.chain_state.qdot, a.chain_state.qdot, rtol=0, atol=1e-9)
