"""The chain's configuration and velocity estimated from its two measured arm-tip poses."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model import se3
from ccr_model.chain import ClosedChain
from ccr_model.configuration_estimate import (
    ChainStateEstimator,
    ConfigurationEstimator,
    ManifoldAlphaBetaFilter,
    MeasurementError,
    alpha_beta_gains,
    marker_sqrt_information,
    restore_constraints,
)
from ccr_model.constraints import constraints, null_space_projector
from ccr_model.marker_set import load_marker_set
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task

DT = 0.04  # the rig's 25 Hz Vicon frames


def tips_of(chain: ClosedChain, q: np.ndarray) -> dict[str, np.ndarray]:
    kin = ChainState(chain, q)
    return {b.name: kin.bodies[i].tip.g.copy() for i, b in enumerate(chain.bodies)
            if not b.free_base}


def constraint_error(chain: ClosedChain, q: np.ndarray) -> float:
    return float(np.abs(constraints(chain, ChainState(chain, q)).e).max())


@pytest.fixture(scope="module")
def tensioned(rig, rig_eq) -> np.ndarray:
    return solve_equilibrium(rig, tensions=np.array([10.0, 10.0, 10.0]), q0=rig_eq.q).q


@pytest.mark.parametrize("tensions", [(10.0, 10.0, 10.0), (-8.0, 5.0, 12.0)])
def test_exact_tips_of_an_equilibrium_give_back_its_configuration(rig, rig_eq, tensions
                                                                  ) -> None:
    """Tip poses of an equilibrium under tensions (the midpoint 1-3 cm from rest), estimated
    from the zero-tension start: q to 1e-8, on the manifold, the residual nil."""
    q_true = solve_equilibrium(rig, tensions=np.array(tensions), q0=rig_eq.q).q
    est = ConfigurationEstimator(rig, q0=rig_eq.q)
    assert est.measured == ("arm1", "arm2")
    fit = est.estimate(tips_of(rig, q_true))
    assert not fit.failed
    assert np.abs(fit.q - q_true).max() < 1e-8, np.abs(fit.q - q_true).max()
    assert fit.constraint_error < 1e-10 and constraint_error(rig, fit.q) < 1e-10
    assert fit.residual < 1e-10
    moved = np.linalg.norm(task(rig, ChainState(rig, q_true)).x
                           - task(rig, ChainState(rig, rig_eq.q)).x)
    assert moved > 5e-3  # the start was far from the answer
    # a second frame of the same tips: warm, one or two iterations
    again = est.estimate([tips_of(rig, q_true)["arm1"], tips_of(rig, q_true)["arm2"]])
    assert again.iterations <= 2 and np.abs(again.q - q_true).max() < 1e-8


def test_backends_agree(rig, rig_eq, tensioned) -> None:
    ref = ClosedChain(rig.bodies, rig.joints, rig.tendons, rig.task_point, rig.gravity,
                      backend="reference")
    a = ConfigurationEstimator(rig, q0=rig_eq.q).estimate(tips_of(rig, tensioned))
    b = ConfigurationEstimator(ref, q0=rig_eq.q).estimate(tips_of(rig, tensioned))
    assert np.abs(a.q - b.q).max() < 1e-9


def test_noisy_tips_stay_on_the_manifold_near_the_truth_and_cost_little(rig, rig_eq,
                                                                         tensioned) -> None:
    """Tip poses perturbed like a 4-marker fit at 0.5 mm marker noise (0.25 mm per axis and
    15 mrad per axis), 60 frames warm-started: every estimate satisfies the constraints to 1e-10,
    the midpoint's RMS error is below 1 mm, and the median cost per frame is a few ms."""
    rng = np.random.default_rng(5)
    est = ConfigurationEstimator(rig, q0=rig_eq.q)
    truth = tips_of(rig, tensioned)
    mid = task(rig, ChainState(rig, tensioned)).x
    errs, costs = [], []
    for _ in range(60):
        noisy = {b: g @ se3.pose(0.25e-3 * rng.standard_normal(3),
                                 se3.exp_se3(np.r_[0.015 * rng.standard_normal(3),
                                                   np.zeros(3)])[:3, :3])
                 for b, g in truth.items()}
        fit = est.estimate(noisy)
        assert not fit.failed
        assert constraint_error(rig, fit.q) < 1e-10
        assert 1e-5 < fit.position_rms < 2e-3 and 1e-3 < fit.rotation_rms < 0.1
        errs.append(np.linalg.norm(task(rig, ChainState(rig, fit.q)).x - mid))
        costs.append(fit.seconds)
    rms = float(np.sqrt(np.mean(np.square(errs))))
    print(f"noisy tips: midpoint RMS {1e3 * rms:.3f} mm; cost median "
          f"{1e3 * np.median(costs):.2f} ms, max {1e3 * max(costs):.2f} ms")
    assert rms < 1e-3
    assert np.median(costs) < 8e-3


def test_bad_input_is_refused_naming_the_body(rig, rig_eq, tensioned) -> None:
    est = ConfigurationEstimator(rig, q0=rig_eq.q)
    good = tips_of(rig, tensioned)
    bad = dict(good, arm2=np.full((4, 4), np.nan))
    with pytest.raises(MeasurementError, match="'arm2': contains non-finite"):
        est.estimate(bad)
    with pytest.raises(MeasurementError, match="'arm1': expected a 4x4.*shape \\(3, 4\\)"):
        est.estimate(dict(good, arm1=good["arm1"][:3]))
    with pytest.raises(MeasurementError, match="no pose for \\['arm2'\\]"):
        est.estimate({"arm1": good["arm1"]})
    with pytest.raises(MeasurementError, match="expected 2 poses"):
        est.estimate([good["arm1"]])
    skew = good["arm1"].copy()
    skew[:3, :3] *= 1.1
    with pytest.raises(MeasurementError, match="'arm1': not a rigid motion"):
        est.estimate(dict(good, arm1=skew))
    with pytest.raises(ValueError, match="rotation_weight"):
        ConfigurationEstimator(rig, q0=rig_eq.q, rotation_weight=float("nan"))
    with pytest.raises(ValueError, match="q0: expected 16 finite"):
        ConfigurationEstimator(rig, q0=np.zeros(3))
    with pytest.raises(KeyError, match="no body named 'arm3'"):
        ConfigurationEstimator(rig, measured=("arm1", "arm3"), q0=rig_eq.q)
    # the estimator is still usable after refusing
    assert not est.estimate(good).failed


def test_tips_no_configuration_explains_are_flagged_with_the_last_good_state(
        rig, rig_eq, tensioned) -> None:
    """Arm 2's tip 5 cm off its place: no configuration comes within 1 cm of both tips; the
    frame is flagged failed, its q is the last good estimate (finite, on the manifold)."""
    est = ConfigurationEstimator(rig, q0=rig_eq.q)
    good = tips_of(rig, tensioned)
    first = est.estimate(good)
    far = dict(good)
    far["arm2"] = se3.pose(np.array([0.05, 0.0, 0.0]), np.eye(3)) @ good["arm2"]
    fit = est.estimate(far)
    assert fit.failed and fit.residual > 0.01
    assert np.all(np.isfinite(fit.q)) and np.array_equal(fit.q, first.q)
    assert np.isfinite([fit.residual, fit.position_rms, fit.rotation_rms,
                        fit.constraint_error]).all()
    assert not est.estimate(good).failed


def test_a_warm_start_that_fails_is_retried_from_the_start_configuration(rig, rig_eq,
                                                                          tensioned) -> None:
    """A last estimate from which Gauss-Newton cannot reach the tips (every coordinate 1 off):
    the frame is solved again from the zero-tension start and succeeds."""
    est = ConfigurationEstimator(rig, q0=rig_eq.q)
    est.q, est.warm = rig_eq.q + np.linspace(-1.0, 1.0, rig.n), True
    fit = est.estimate(tips_of(rig, tensioned))
    assert not fit.failed and fit.iterations > est.max_iterations
    assert np.abs(fit.q - tensioned).max() < 1e-8


def test_alpha_beta_gains_put_a_double_pole_at_the_bandwidth() -> None:
    alpha, beta = alpha_beta_gains(3.0, DT)
    p = np.exp(-2.0 * np.pi * 3.0 * DT)
    roots = np.roots([1.0, -(2.0 - alpha - beta), 1.0 - alpha])
    np.testing.assert_allclose(roots, [p, p], atol=1e-6)


def test_velocity_filter_tracks_a_constant_rate_without_lag(rng) -> None:
    """A ramp q(t) = q0 + v t in R^n (P = I): after the transient (1 s at 3 Hz) the filter's
    velocity is v to round-off; the transient decays like the double pole predicts."""
    n = 5
    f = ManifoldAlphaBetaFilter(n, bandwidth=3.0)
    q0, v = rng.standard_normal(n), rng.standard_normal(n)
    errs = []
    for k in range(50):
        qd = f.update(q0 + v * k * DT, np.eye(n), 10.0 + k * DT)
        errs.append(np.abs(qd - v).max())
    assert errs[0] == np.abs(v).max()  # starts at rest
    assert errs[25] < 1e-3 * errs[0] and errs[-1] < 1e-9 * errs[0]
    # a velocity off the manifold's tangent space is projected away
    P = np.eye(n)
    P[0, 0] = 0.0
    assert f.update(q0 + v * 50 * DT, P, 10.0 + 50 * DT)[0] == 0.0


def test_velocity_filter_restarts_after_a_gap_and_refuses_bad_input() -> None:
    f = ManifoldAlphaBetaFilter(2, bandwidth=3.0, max_gap=0.5)
    f.update(np.zeros(2), np.eye(2), 0.0)
    assert np.abs(f.update(np.ones(2) * 0.04, np.eye(2), 0.04)).max() > 0.0
    assert np.array_equal(f.update(np.ones(2), np.eye(2), 1.0), np.zeros(2))  # 0.96 s gap
    assert np.array_equal(f.update(np.ones(2), np.eye(2), 1.0), np.zeros(2))  # same stamp
    with pytest.raises(MeasurementError, match="expected 2 finite"):
        f.update(np.array([np.nan, 0.0]), np.eye(2), 2.0)
    with pytest.raises(MeasurementError, match="stamp must be finite"):
        f.update(np.zeros(2), np.eye(2), float("inf"))
    with pytest.raises(ValueError, match="bandwidth"):
        ManifoldAlphaBetaFilter(2, bandwidth=0.0)


def test_chain_state_recovers_a_constant_rate_motion_on_the_manifold(rig, rig_eq) -> None:
    """Noise-free tips along a path of the manifold with a constant coordinate rate (the rest
    configuration moved along one tangent direction, restored onto the manifold), 25 Hz: after
    1 s the estimated qdot is the path's to 1 % and tangent (A qdot = 0); the filtered q
    (filtered_q) is on the manifold and on the path to 1e-5, the default q is the fit."""
    kin = ChainState(rig, rig_eq.q)
    A = constraints(rig, kin).A
    P = null_space_projector(A)
    direction = P @ np.linspace(-1.0, 1.0, rig.n)
    direction *= 0.2 / np.abs(direction).max()  # 0.2 per s in the largest coordinate
    est = ChainStateEstimator(rig, q0=rig_eq.q, filter_bandwidth=3.0, filtered_q=True)
    raw = ChainStateEstimator(rig, q0=rig_eq.q, filter_bandwidth=3.0)

    def path(t: float) -> np.ndarray:
        return restore_constraints(rig, rig_eq.q + direction * t)

    for k in range(40):
        t = k * DT
        tips = tips_of(rig, path(t))
        state = est.update(tips, 5.0 + t)
        unfiltered = raw.update(tips, 5.0 + t)
        assert not state.fit.failed
        assert np.array_equal(unfiltered.q, unfiltered.fit.q)
    np.testing.assert_allclose(unfiltered.qdot, state.qdot, rtol=0, atol=1e-6)
    A_fit = constraints(rig, ChainState(rig, unfiltered.q)).A
    assert np.abs(A_fit @ unfiltered.qdot).max() < 1e-12
    h = 1e-4
    true_rate = (path(t + h) - path(t - h)) / (2 * h)
    err = np.abs(state.qdot - true_rate).max() / np.abs(true_rate).max()
    assert err < 1e-2, err
    assert np.abs(constraints(est.chain, ChainState(est.chain, state.q)).A @ state.qdot).max() \
        < 1e-9
    assert np.abs(state.fit.q - path(t)).max() < 1e-8  # the frame's fit: exact
    # the filtered q lags only by the path's curvature (its acceleration)
    assert np.abs(state.q - path(t)).max() < 1e-5
    assert constraint_error(rig, state.q) < 1e-10


def test_restore_constraints_lands_on_the_manifold(rig, rig_eq, rng) -> None:
    q = restore_constraints(rig, rig_eq.q + 1e-2 * rng.standard_normal(rig.n))
    assert constraint_error(rig, q) < 1e-12


def test_marker_weight_is_the_rms_marker_displacement() -> None:
    ms = load_marker_set()
    pts = ms.tips[0].points
    S = marker_sqrt_information(pts)
    delta = np.array([0.01, -0.02, 0.005, 1e-3, 2e-3, -1e-3])
    moved = pts + np.cross(delta[:3], pts) + delta[3:]
    rms = np.sqrt(np.mean(np.sum((moved - pts) ** 2, axis=1)))
    assert abs(np.linalg.norm(S @ delta) - rms) < 1e-15
    with pytest.raises(ValueError, match="collinear"):
        marker_sqrt_information(np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]]))
