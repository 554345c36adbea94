"""Simulated Vicon markers: geometry against the model's tip poses, noise and dropout statistics."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from ccr_model import se3
from ccr_model.marker_set import (
    MarkerSetError,
    base_frame,
    default_marker_set_path,
    load_marker_set,
    marker_set_from_dict,
)
from ccr_model.state import ChainState
from ccr_sim.markers import MarkerConfig, MarkerConfigError, MarkerModel

BODIES = {"arm1": 0, "arm2": 1, "rod": 2}
RIG = load_marker_set()
DEFAULT_TIP_TEMPLATE = RIG.tip("arm1").points
DEFAULT_TIP_TEMPLATE_2 = RIG.tip("arm2").points
DEFAULT_BASE_MARKERS = RIG.base_points
T_VW = se3.pose(np.array([1.2, -0.4, 0.9]), se3.rpy_to_rotation(np.array([0.3, -0.2, 2.1])))


def kabsch(template: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Pose g with observed ~ g * template (least squares), written independently of markers.py."""
    ct, co = template.mean(axis=0), observed.mean(axis=0)
    H = (template - ct).T @ (observed - co)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = R, co - R @ ct
    return g


def some_poses(seed: int = 1) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [se3.pose(rng.normal(0, 0.3, 3), se3.rpy_to_rotation(rng.uniform(-3, 3, 3)))
            for _ in range(3)]


def test_noise_free_markers_reproduce_tip_poses_and_base_frame(chain) -> None:
    rng = np.random.default_rng(4)
    q = rng.normal(0.0, 0.5, chain.n)  # any configuration: markers only read the tip poses
    kin = ChainState(chain, q)
    tips = [bk.tip.g for bk in kin.bodies]
    model = MarkerModel(MarkerConfig(world_to_vicon=T_VW, noise_mm=0.0), BODIES)
    frame = model.frame(tips)
    assert not frame.occluded.any()
    pos = dict(zip(frame.names, frame.positions, strict=True))
    T_wv = np.linalg.inv(T_VW)
    for body, flat in (("arm1", DEFAULT_TIP_TEMPLATE), ("arm2", DEFAULT_TIP_TEMPLATE_2)):
        tpl = np.reshape(flat, (-1, 3))
        seen = np.array([pos[f"{body}_tip_{i}"] for i in range(len(tpl))])
        # the rigid fit in the Vicon frame gives T_vw g_tip; back in the world it is g_tip
        g_fit = T_wv @ kabsch(tpl, seen)
        g_true = kin.bodies[BODIES[body]].tip.g
        np.testing.assert_allclose(g_fit, g_true, atol=1e-12)
    base = [pos[f"base_{i}"] for i in range(3)]
    np.testing.assert_allclose(base_frame(*base), T_VW, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(base[1] - base[0]), 0.2, atol=1e-12)


def test_identity_world_to_vicon_puts_base_markers_where_configured() -> None:
    model = MarkerModel(MarkerConfig(noise_mm=0.0), BODIES)
    frame = model.frame(some_poses())
    np.testing.assert_allclose(frame.positions[-3:], np.reshape(DEFAULT_BASE_MARKERS, (3, 3)),
                               atol=1e-15)
    assert frame.names[-3:] == ("base_0", "base_1", "base_2")
    assert frame.names[:4] == tuple(f"arm1_tip_{i}" for i in range(4))


def test_template_is_rigidly_attached() -> None:
    """Distances between one tip's markers never change with the pose."""
    tpl = np.reshape(DEFAULT_TIP_TEMPLATE, (-1, 3))
    d_tpl = np.linalg.norm(tpl[:, None] - tpl[None], axis=-1)
    model = MarkerModel(MarkerConfig(world_to_vicon=T_VW, noise_mm=0.0), BODIES)
    for seed in range(3):
        p = model.frame(some_poses(seed)).positions[:4]
        np.testing.assert_allclose(np.linalg.norm(p[:, None] - p[None], axis=-1), d_tpl,
                                   atol=1e-12)


def test_noise_and_dropout_statistics_match_the_configuration() -> None:
    sigma_mm, p_occ, frames = 0.8, 0.1, 3000
    poses = some_poses(2)
    model = MarkerModel(MarkerConfig(world_to_vicon=T_VW, noise_mm=sigma_mm,
                                     occlusion_probability=p_occ, seed=11,
                                     frame_number_start=500), BODIES)
    truth = model.true_positions(poses)
    errors, occluded, numbers = [], [], []
    for _ in range(frames):
        f = model.frame(poses)
        assert np.all(f.positions[f.occluded] == 0.0)  # the Vicon convention
        errors.append(np.where(f.occluded[:, None], np.nan, f.positions - truth))
        occluded.append(f.occluded)
        numbers.append(f.frame_number)
    occ = np.array(occluded)
    n = occ.size
    # dropout: overall rate and every marker's own rate within 5 binomial standard deviations
    assert abs(occ.mean() - p_occ) < 5 * np.sqrt(p_occ * (1 - p_occ) / n)
    per_marker = occ.mean(axis=0)
    assert np.all(np.abs(per_marker - p_occ) < 5 * np.sqrt(p_occ * (1 - p_occ) / frames))
    # independence between markers: joint dropout of two markers ~ p^2
    both = (occ[:, 0] & occ[:, 5]).mean()
    assert abs(both - p_occ**2) < 5 * np.sqrt(p_occ**2 / frames)
    # noise: zero mean, the configured standard deviation per axis (in mm), Gaussian shape
    e = np.array(errors).reshape(-1, 3) * 1e3
    e = e[~np.isnan(e[:, 0])]
    m = len(e)
    assert np.all(np.abs(e.mean(axis=0)) < 5 * sigma_mm / np.sqrt(m))
    assert np.all(np.abs(e.std(axis=0) / sigma_mm - 1.0) < 5 / np.sqrt(2 * m))
    within = (np.abs(e) < sigma_mm).mean()
    assert abs(within - 0.6827) < 0.01
    # frame numbers: consecutive from the configured start
    assert numbers == list(range(500, 500 + frames))


def test_same_seed_same_stream_other_seed_other_stream() -> None:
    poses = some_poses(3)

    def stream(seed: int) -> np.ndarray:
        model = MarkerModel(MarkerConfig(noise_mm=0.5, occlusion_probability=0.2, seed=seed),
                            BODIES)
        return np.array([model.frame(poses).positions for _ in range(20)])

    np.testing.assert_array_equal(stream(5), stream(5))
    assert not np.array_equal(stream(5), stream(6))


def rig_layout() -> dict:
    return yaml.safe_load(default_marker_set_path().read_text())


@pytest.mark.parametrize("base", [
    (0.01, 0.0, 0.0, 0.2, 0.0, 0.0, 0.05, 0.15, 0.0),   # p0 off the origin
    (0.0, 0.0, 0.0, 0.2, 0.01, 0.0, 0.05, 0.15, 0.0),   # p1 off the x axis
    (0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.05, -0.15, 0.0),   # p2 on -y: z would point down
    (0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.4, 0.0, 0.0),      # collinear
])
def test_base_markers_must_define_the_world_frame(base) -> None:
    data = rig_layout()
    data["base"]["markers"] = {f"base_{i}": list(base[3 * i:3 * i + 3]) for i in range(3)}
    with pytest.raises(MarkerSetError, match="base"):
        marker_set_from_dict(data)


def test_bad_marker_settings_are_refused() -> None:
    data = rig_layout()
    data["tips"][0]["body"] = "arm9"
    with pytest.raises(MarkerConfigError, match="unknown body"):
        MarkerModel(MarkerConfig(marker_set=marker_set_from_dict(data)), BODIES)
    data = rig_layout()
    data["tips"][0]["markers"] = {"a": [0.0, 0.0, 0.1], "b": [0.0, 0.1, 0.0]}
    with pytest.raises(MarkerSetError, match="at least 3"):
        marker_set_from_dict(data)
    with pytest.raises(MarkerConfigError, match="occlusion"):
        MarkerModel(MarkerConfig(occlusion_probability=1.5), BODIES)
    with pytest.raises(MarkerConfigError, match="noise"):
        MarkerModel(MarkerConfig(noise_mm=-1.0), BODIES)
