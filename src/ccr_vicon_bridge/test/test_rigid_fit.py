"""Rigid fit of tip markers, the residual gate, and the world frame from the base markers."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model import se3
from ccr_model.marker_set import base_frame
from ccr_vicon_bridge.rigid_fit import fit_rigid, fit_tip
from ccr_vicon_bridge.world_frame import LATCHED, MOVING, WAITING, WorldFrameEstimator


def random_pose(rng: np.random.Generator) -> np.ndarray:
    return se3.pose(rng.normal(0.0, 0.5, 3), se3.rpy_to_rotation(rng.uniform(-3, 3, 3)))


def rotation_angle(R: np.ndarray) -> float:
    return float(np.linalg.norm(se3.log_so3(R)))


def test_fit_recovers_a_random_pose_exactly(marker_set) -> None:
    rng = np.random.default_rng(1)
    tpl = marker_set.tip("arm1").points
    for _ in range(20):
        g = random_pose(rng)
        obs = tpl @ g[:3, :3].T + g[:3, 3]
        fit = fit_rigid(tpl, obs)
        np.testing.assert_allclose(fit.g, g, atol=1e-12)
        assert fit.residual < 1e-12
        assert np.linalg.det(fit.g[:3, :3]) == pytest.approx(1.0, abs=1e-12)


def test_fit_is_a_proper_rotation_even_for_a_mirrored_cloud(marker_set) -> None:
    """Mirrored observations have an improper best orthogonal map; the fit stays det = +1."""
    tpl = marker_set.tip("arm2").points
    mirrored = tpl * np.array([1.0, 1.0, -1.0])
    fit = fit_rigid(tpl, mirrored)
    assert np.linalg.det(fit.g[:3, :3]) == pytest.approx(1.0, abs=1e-12)
    assert fit.residual > 1e-3  # no rotation maps a non-planar template onto its mirror image


def test_fit_error_with_noise_is_what_the_noise_predicts(marker_set) -> None:
    """0.5 mm per axis on 4 markers: the position error is ~sigma*sqrt(3/4) and the RMS residual
    ~sigma*sqrt(3 (k - 2) / k) (6 of the 12 degrees of freedom go into the pose)."""
    rng = np.random.default_rng(2)
    tpl = marker_set.tip("arm1").points
    sigma = 0.5e-3
    pos_err, ang_err, res = [], [], []
    for _ in range(2000):
        g = random_pose(rng)
        obs = tpl @ g[:3, :3].T + g[:3, 3] + sigma * rng.standard_normal(tpl.shape)
        fit = fit_rigid(tpl, obs)
        # the pose error at the template centroid separates translation from rotation
        c = tpl.mean(axis=0)
        pos_err.append(np.linalg.norm(fit.g[:3, :3] @ c + fit.g[:3, 3] - (g[:3, :3] @ c
                                                                         + g[:3, 3])))
        ang_err.append(rotation_angle(fit.g[:3, :3].T @ g[:3, :3]))
        res.append(fit.residual)
    rms_pos = np.sqrt(np.mean(np.square(pos_err)))
    assert rms_pos == pytest.approx(sigma * np.sqrt(3 / 4), rel=0.08)
    assert np.sqrt(np.mean(np.square(res))) == pytest.approx(sigma * np.sqrt(6 / 4), rel=0.08)
    spread = np.sqrt(np.mean(np.sum((tpl - tpl.mean(axis=0)) ** 2, axis=1)))
    # rotation noise ~ sigma / (spread sqrt(k)) within a factor of 2 (anisotropic template)
    assert 0.5 < np.sqrt(np.mean(np.square(ang_err))) / (sigma / spread) < 2.0


def test_occluded_markers_are_left_out_and_three_are_enough(marker_set) -> None:
    rng = np.random.default_rng(3)
    tpl = marker_set.tip("arm1").points
    g = random_pose(rng)
    obs = tpl @ g[:3, :3].T + g[:3, 3]
    obs[1] = 0.0  # the Vicon convention for an occluded marker
    vis = np.array([True, False, True, True])
    fit = fit_tip(tpl, obs, vis, residual_bound=1e-3)
    assert fit.ok and fit.visible == 3
    np.testing.assert_allclose(fit.g, g, atol=1e-12)
    # the zero position read as a real marker would wreck the fit: the gate catches it
    assert fit_tip(tpl, obs, np.ones(4, bool), residual_bound=3e-3).status == "rejected"
    vis[2] = False
    few = fit_tip(tpl, obs, vis, residual_bound=1e-3)
    assert few.status == "too_few" and few.visible == 2 and few.g is None


def test_gate_rejects_a_swapped_marker_and_passes_noise(marker_set) -> None:
    rng = np.random.default_rng(4)
    tpl = marker_set.tip("arm2").points
    bound = 3e-3
    passed = 0
    for _ in range(200):
        g = random_pose(rng)
        obs = tpl @ g[:3, :3].T + g[:3, 3] + 0.5e-3 * rng.standard_normal(tpl.shape)
        passed += fit_tip(tpl, obs, np.ones(4, bool), bound).ok
        i, j = rng.choice(4, 2, replace=False)
        swapped = obs.copy()
        swapped[[i, j]] = obs[[j, i]]
        bad = fit_tip(tpl, swapped, np.ones(4, bool), bound)
        assert bad.status == "rejected" and bad.g is None and bad.residual > bound
    assert passed == 200


def test_base_frame_of_measured_markers_is_world_to_vicon(marker_set) -> None:
    rng = np.random.default_rng(5)
    for _ in range(10):
        T_vw = random_pose(rng)
        p = marker_set.base_points @ T_vw[:3, :3].T + T_vw[:3, 3]
        np.testing.assert_allclose(base_frame(*p), T_vw, atol=1e-12)


def test_world_frame_latches_an_average_and_follows_a_moved_plate(marker_set) -> None:
    rng = np.random.default_rng(6)
    T_vw = random_pose(rng)
    est = WorldFrameEstimator(marker_set, latch_frames=20, move_bound=5e-3)
    base = marker_set.base_points @ T_vw[:3, :3].T + T_vw[:3, 3]
    assert est.state == WAITING and not est.ready
    for _ in range(19):
        est.update(base + 0.5e-3 * rng.standard_normal((3, 3)))
        est.update(None)  # frames with an occluded base marker do not count
    assert not est.ready
    est.update(base + 0.5e-3 * rng.standard_normal((3, 3)))
    assert est.state == LATCHED
    # averaged over 20 frames: the origin error is ~0.5 mm / sqrt(20) per axis
    assert np.linalg.norm(est.T_vw[:3, 3] - T_vw[:3, 3]) < 0.6e-3
    assert rotation_angle(est.T_vw[:3, :3].T @ T_vw[:3, :3]) < 5e-3
    world = est.to_world(base)
    np.testing.assert_allclose(world, marker_set.base_points, atol=1.5e-3)
    # one ghost frame far away is not a move
    est.update(base + 0.05)
    est.update(base)
    assert est.state == LATCHED and est.moves == 0
    # the plate moves by 2 cm and stays: re-estimated after latch_frames frames
    moved = base + np.array([0.02, 0.0, 0.0])
    for _ in range(19):
        est.update(moved + 0.5e-3 * rng.standard_normal((3, 3)))
    assert est.state == MOVING and est.moves == 0
    est.update(moved)
    assert est.state == LATCHED and est.moves == 1
    assert est.last_deviation == pytest.approx(0.02, abs=3e-3)
    np.testing.assert_allclose(est.T_vw[:3, 3], T_vw[:3, 3] + [0.02, 0.0, 0.0], atol=0.6e-3)


def test_world_frame_keeps_refining_its_average(marker_set) -> None:
    """Latched after 10 noisy frames, refined by every later frame up to max_frames: the frame's
    error (a bias common to every tip pose) falls as 1/sqrt(frames)."""
    rng = np.random.default_rng(8)
    errs_latch, errs_late = [], []
    for _ in range(20):
        T_vw = random_pose(rng)
        base = marker_set.base_points @ T_vw[:3, :3].T + T_vw[:3, 3]
        est = WorldFrameEstimator(marker_set, latch_frames=10, move_bound=5e-3, max_frames=400)
        for k in range(400):
            est.update(base + 0.5e-3 * rng.standard_normal((3, 3)))
            if k == 9:
                errs_latch.append(np.abs(est.to_world(base) - marker_set.base_points).max())
        errs_late.append(np.abs(est.to_world(base) - marker_set.base_points).max())
        assert est.moves == 0 and est.state == LATCHED
    ratio = np.sqrt(np.mean(np.square(errs_late)) / np.mean(np.square(errs_latch)))
    assert 0.08 < ratio < 0.3  # sqrt(10 / 400) = 0.16
