"""The shape of a chain at one state: each body's backbone curve, its end poses and the task point.

Pure numpy (no ROS): viewers and figures draw what this returns. The curve of a body is its
backbone position r(X) = g(X)[:3, 3] at ``samples`` arc lengths spaced evenly on [0, L], each
evaluated by the body's own kinematics (BodyKinematics.at, one Magnus step from the node below
X), so the first and last points are exactly the model's base and tip positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .state import ChainState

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


def backbone_curve(state: ChainState, body: int, samples: int = DEFAULT_SAMPLES) -> BodyCurve:
    """The backbone of body ``body`` at the state, sampled at ``samples`` >= 2 arc lengths."""
    if samples < 2:
        raise ValueError(f"samples: expected at least 2 points per body, got {samples}")
    bk = state.bodies[body]
    L = bk.body.length
    X = np.linspace(0.0, L, samples)
    X[-1] = L  # the tip itself, not a rounding short of it
    points = np.array([bk.at(float(x)).g[:3, 3] for x in X])
    return BodyCurve(bk.body.name, points, bk.base.g.copy(), bk.tip.g.copy())


def chain_shape(state: ChainState, samples: int = DEFAULT_SAMPLES) -> ChainShape:
    """Every body's backbone and the task point of the state."""
    curves = tuple(backbone_curve(state, i, samples) for i in range(len(state.bodies)))
    return ChainShape(curves, np.array(state.task[0], dtype=float))
