"""The shape of a chain at one state: each body's backbone curve, its end poses and the task point.

Pure numpy (no ROS): viewers and figures draw what this returns. The curve of a body is its
backbone position r(X) = g(X)[:3, 3] at ``samples`` arc lengths spaced evenly on [0, L]. Each
position is the one the body's kinematics give (BodyKinematics.at): the node below X composed
with one fourth-order Magnus step of the strain over the rest, g(X) = g(X_k) exp(Omega^) (see
kinematics.py). Only the translation of that step is evaluated, for all samples at once: a
viewer needs positions, not the Jacobians at() carries (about 0.7 ms for the rig's three
bodies instead of about 20 ms). A sample on a node is that node, so the first and last points
are exactly the model's base and tip positions.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import se3
from .body import XI_STAR, ZANNA_C, Body
from .chain import ClosedChain
from .state import ChainState
from .task import task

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


def _translation_coefficients(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """b, c of se3._exp_coefficients per angle (V = I + b w^ + c w^2), with its series switch."""
    t2 = theta * theta
    small = theta < se3.SERIES_SWITCH
    safe = np.where(small, 1.0, theta)
    b = np.where(small, 0.5 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0
                                                                      * (1.0 - t2 / 90.0)))),
                 (1.0 - np.cos(safe)) / safe**2)
    c = np.where(small, (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0
                                                                * (1.0 - t2 / 110.0)))) / 6.0,
                 (safe - np.sin(safe)) / safe**3)
    return b, c


def backbone_curve(chain: ClosedChain, state: ChainState, body: int,
                   samples: int = DEFAULT_SAMPLES) -> BodyCurve:
    """The backbone of body ``body`` at the state, sampled at ``samples`` >= 2 arc lengths."""
    if samples < 2:
        raise ValueError(f"samples: expected at least 2 points per body, got {samples}")
    bk = state.bodies[body]
    st = _steps(bk.body, samples)
    q_s = bk.q[bk.body.n_base:]
    xi1 = st.phi1 @ q_s + XI_STAR  # (samples, 6): [w; v] at the two Zanna points
    xi2 = st.phi2 @ q_s + XI_STAR
    # the Magnus increment Omega = h/2 (xi1 + xi2) + sqrt(3) h^2 / 12 ad_xi1 xi2, all samples
    # at once (kinematics.magnus_increment), of which only the translation of exp is needed:
    # V v = v + b w x v + c w x (w x v)
    h = st.h[:, None]
    w1, v1, w2, v2 = xi1[:, :3], xi1[:, 3:], xi2[:, :3], xi2[:, 3:]
    c2 = np.sqrt(3.0) / 12.0 * h * h
    w = 0.5 * h * (w1 + w2) + c2 * np.cross(w1, w2)
    v = 0.5 * h * (v1 + v2) + c2 * (np.cross(v1, w2) + np.cross(w1, v2))
    b, c = _translation_coefficients(np.linalg.norm(w, axis=1))
    wv = np.cross(w, v)
    local = v + b[:, None] * wv + c[:, None] * np.cross(w, wv)
    G = bk.G[st.k]
    points = G[:, :3, 3] + np.einsum("sij,sj->si", G[:, :3, :3], local)
    return BodyCurve(bk.body.name, points, bk.base.g.copy(), bk.tip.g.copy())


def chain_shape(chain: ClosedChain, state: ChainState, samples: int = DEFAULT_SAMPLES
                ) -> ChainShape:
    """Every body's backbone and the task point of the state."""
    curves = tuple(backbone_curve(chain, state, i, samples) for i in range(len(chain.bodies)))
    return ChainShape(curves, np.array(task(chain, state).x, dtype=float))
