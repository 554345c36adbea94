"""Rigid fit of a tip's visible markers to its template (weighted Kabsch/Umeyama, no scaling).

No ROS here. The tip pose g (docs/hardware.md) is the rigid motion that maps the template
(tip frame) onto the observed markers, ``observed_i ~ R template_i + p``, found in closed form
from the SVD of the weighted cross-covariance; the reflection case is corrected so that
det(R) = +1. The fit is refused with fewer than 3 visible markers (the caller holds the last pose
and flags it stale) and rejected when its RMS residual exceeds a bound (a swapped, mislabelled
or ghost marker: a wrong correspondence leaves residuals of the template's size, cm, against
the ~0.5 mm of the capture noise).

The base-plate frame rule (origin p0, x along p1 - p0, ...) lives in ccr_model.marker_set
(``base_frame``), shared with the simulated Vicon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: fewer visible markers than this: no fit
MIN_MARKERS = 3


@dataclass(frozen=True)
class RigidFit:
    """Pose g (4x4: template frame -> observation frame) and its RMS residual (m)."""

    g: np.ndarray
    residual: float


def fit_rigid(template: np.ndarray, observed: np.ndarray,
              weights: np.ndarray | None = None) -> RigidFit:
    """Weighted least-squares rigid motion with observed ~ R template + p, det(R) = +1.

    template, observed: (k, 3) corresponding points, k >= 3 and not collinear;
    weights: (k,) non-negative (default all 1). Residual: weighted RMS distance (m).
    """
    A = np.asarray(template, dtype=float)
    B = np.asarray(observed, dtype=float)
    if A.shape != B.shape or A.ndim != 2 or A.shape[1] != 3 or len(A) < MIN_MARKERS:
        raise ValueError(f"expected two (k, 3) arrays with k >= {MIN_MARKERS}, got "
                         f"{A.shape} and {B.shape}")
    w = np.ones(len(A)) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (len(A),) or np.any(w < 0.0) or w.sum() <= 0.0:
        raise ValueError("weights must be k non-negative numbers, not all zero")
    w = w / w.sum()
    ca, cb = w @ A, w @ B
    H = (A - ca).T @ (w[:, None] * (B - cb))  # sum w a b^T
    U, _, Vt = np.linalg.svd(H)
    d = 1.0 if np.linalg.det(Vt.T @ U.T) >= 0.0 else -1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    g = np.eye(4)
    g[:3, :3] = R
    g[:3, 3] = cb - R @ ca
    r = B - (A @ R.T + g[:3, 3])
    return RigidFit(g, float(np.sqrt(w @ np.einsum("ij,ij->i", r, r))))


@dataclass(frozen=True)
class TipFit:
    """Outcome of one tip's fit in one frame.

    status: 'ok' (pose set), 'too_few' (< 3 visible), 'rejected' (residual above the bound),
    'degenerate' (visible markers collinear or non-finite).
    """

    status: str
    visible: int
    residual: float | None
    g: np.ndarray | None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def fit_tip(template: np.ndarray, observed: np.ndarray, visible: np.ndarray,
            residual_bound: float) -> TipFit:
    """Fit the visible markers of one tip (rows of template/observed selected by ``visible``)."""
    vis = np.asarray(visible, dtype=bool)
    obs = np.asarray(observed, dtype=float)
    n = int(vis.sum())
    if n < MIN_MARKERS:
        return TipFit("too_few", n, None, None)
    A, B = np.asarray(template, dtype=float)[vis], obs[vis]
    if not np.all(np.isfinite(B)):
        return TipFit("degenerate", n, None, None)
    sv = np.linalg.svd(A - A.mean(axis=0), compute_uv=False)
    if sv[1] < 1e-4 * sv[0]:
        return TipFit("degenerate", n, None, None)
    fit = fit_rigid(A, B)
    if not (np.isfinite(fit.residual) and np.all(np.isfinite(fit.g))):
        return TipFit("degenerate", n, None, None)
    if fit.residual > residual_bound:
        return TipFit("rejected", n, fit.residual, None)
    return TipFit("ok", n, fit.residual, fit.g)
