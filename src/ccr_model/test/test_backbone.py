"""Backbone curves (ccr_model.backbone): they run from each body's base to its tip pose, through
the task point on the rod."""

from __future__ import annotations

import numpy as np
import pytest

from ccr_model.backbone import backbone_curve, chain_shape
from ccr_model.config import default_system_path, load_system
from ccr_model.state import ChainState
from ccr_model.statics import solve_equilibrium
from ccr_model.task import task


@pytest.fixture(scope="module")
def bent():
    """The rig bent by 10 N on every tendon pair (curved backbones, not the straight rest)."""
    chain = load_system(default_system_path())
    q = solve_equilibrium(chain, tensions=np.array([10.0, -8.0, 6.0])).q
    return chain, ChainState(chain, q)


def test_curves_run_from_the_model_base_to_the_model_tip(bent) -> None:
    chain, kin = bent
    shape = chain_shape(chain, kin)
    assert [c.name for c in shape.bodies] == [b.name for b in chain.bodies]
    for i, curve in enumerate(shape.bodies):
        assert curve.points.shape == (21, 3)
        tip = kin.bodies[i].tip.g
        base = kin.bodies[i].base.g
        np.testing.assert_allclose(curve.points[-1], tip[:3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(curve.points[0], base[:3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(curve.tip, tip, rtol=0, atol=1e-12)
        np.testing.assert_allclose(curve.base, base, rtol=0, atol=1e-12)
        # a bent body: its curve is not the chord between its ends
        chord = np.linalg.norm(curve.points[-1] - curve.points[0])
        arc = np.linalg.norm(np.diff(curve.points, axis=0), axis=1).sum()
        assert arc > chord * (1 + 1e-4)
        assert arc == pytest.approx(chain.bodies[i].length, rel=2e-3)


def test_every_point_is_the_pose_of_the_full_kinematics(bent) -> None:
    """The pose-only step gives the position BodyKinematics.at gives with its Jacobians."""
    chain, kin = bent
    for i, curve in enumerate(chain_shape(chain, kin, samples=17).bodies):
        L = chain.bodies[i].length
        for X, p in zip(np.linspace(0.0, L, 17), curve.points, strict=True):
            np.testing.assert_allclose(p, kin.bodies[i].at(min(X, L)).g[:3, 3], rtol=0,
                                       atol=1e-14)


def _distance_to_polyline(p: np.ndarray, pts: np.ndarray) -> float:
    a, b = pts[:-1], pts[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(a + t[:, None] * ab - p, axis=1).min())


def test_the_task_point_lies_on_the_rod_curve(bent) -> None:
    chain, kin = bent
    shape = chain_shape(chain, kin, samples=41)
    np.testing.assert_allclose(shape.task_point, task(chain, kin).x, rtol=0, atol=1e-15)
    rod = shape.bodies[chain.task_point.body]
    assert _distance_to_polyline(shape.task_point, rod.points) < 2e-4  # m, chord sag
    other = shape.bodies[(chain.task_point.body + 1) % len(shape.bodies)]
    assert _distance_to_polyline(shape.task_point, other.points) > 5e-3


def test_fewer_than_two_samples_are_refused(bent) -> None:
    chain, kin = bent
    with pytest.raises(ValueError, match="samples: expected at least 2"):
        backbone_curve(chain, kin, 0, samples=1)
