"""The shape of a chain at one state: each body's backbone curve, its end poses and the task point.

Pure numpy (no ROS): viewers and figures draw what this returns. The curve of a body is its
backbone position r(X) = g(X)[:3, 3] at ``samples`` arc lengths spaced evenly on [0, L]. Each
pose is the one the body's kinematics give (BodyKinematics.at): the node below X composed with
one fourth-order Magnus step of the strain over the rest, g(X) = g(X_k) exp(Omega^) (see
kinematics.py), here without the Jacobians at() also carries (they cost ten times more, and a
viewer needs only poses). A sample on a node is that node, so the first and last points are
exactly the model's base and tip positions.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import se3
from .body import XI_STAR, ZANNA_C, Body
from .kinematics import magnus_increment
from .state import ChainState

#: an X this close to a node is that node (as in BodyKinematics.at)
_NODE_TOL = 1e-12

#: points per body curve: the rig's bodies bend with at most a few constant-curvature modes,
#: so 21 points keep the drawn chord within a fraction of a millimetre of the model's arc
DEFAULT_SAMPLES = 21


@dataclass(frozen=True)
class BodyCurve:
    """One body's backbone: name, points (samples, 3) in m, base and tip poses (4, 4)."""

    name: str
    points: np.ndarray
    base: np.ndarray
    tip: np.ndarray


@dataclass(frozen=True)
class ChainShape:
    """Every body's curve, in the chain's body order, and the task point (3,), world frame."""

    bodies: tuple[BodyCurve, ...]
    task_point: np.ndarray


@dataclass(frozen=True)
class _Steps:
    """Where each sample falls: node index k, step h from that node and the strain bases at
    its two Zanna points (q-independent, so built once per body and sample count)."""

    k: np.ndarray
    h: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray


@lru_cache(maxsize=64)
def _steps(body: Body, samples: int) -> _Steps:
    X = np.linspace(0.0, body.length, samples)
    X[-1] = body.length  # the tip itself, not a rounding short of it
    k = np.searchsorted(body.nodes, X + _NODE_TOL, side="right") - 1
    k = np.clip(k, 0, len(body.nodes) - 1)
    h = X - body.nodes[k]
    h[h <= _NODE_TOL] = 0.0
    X0 = body.nodes[k]
    phi1 = np.array([body.basis(x0 + ZANNA_C[0] * d) for x0, d in zip(X0, h, strict=True)])
    phi2 = np.array([body.basis(x0 + ZANNA_C[1] * d) for x0, d in zip(X0, h, strict=True)])
    return _Steps(k, h, phi1, phi2)


def backbone_curve(state: ChainState, body: int, samples: int = DEFAULT_SAMPLES) -> BodyCurve:
    """The backbone of body ``body`` at the state, sampled at ``samples`` >= 2 arc lengths."""
    if samples < 2:
        raise ValueError(f"samples: expected at least 2 points per body, got {samples}")
    bk = state.bodies[body]
    st = _steps(bk.body, samples)
    q_s = bk.q[bk.body.n_base:]
    xi1 = st.phi1 @ q_s + XI_STAR
    xi2 = st.phi2 @ q_s + XI_STAR
    points = np.empty((samples, 3))
    for j in range(samples):
        g = bk.G[st.k[j]]
        if st.h[j] > 0.0:
            g = g @ se3.exp_se3(magnus_increment(float(st.h[j]), xi1[j], xi2[j]))
        points[j] = g[:3, 3]
    return BodyCurve(bk.body.name, points, bk.base.g.copy(), bk.tip.g.copy())


def chain_shape(state: ChainState, samples: int = DEFAULT_SAMPLES) -> ChainShape:
    """Every body's backbone and the task point of the state."""
    curves = tuple(backbone_curve(state, i, samples) for i in range(len(state.bodies)))
    return ChainShape(curves, np.array(state.task[0], dtype=float))
