"""Simulated Vicon markers: rigid templates on the arm tips, three base-plate markers, noise.

No ROS here. Geometry (DESIGN.md section 7):

- Each marked tip carries a rigid template of markers given in that body's tip frame (local x
  along the backbone, as ccr_model's ``kin.bodies[i].tip.g``). A marker's world position is
  ``g_tip @ [template; 1]``; the bridge recovers ``g_tip`` by a rigid fit of the visible markers
  to the same template, so the template must not be symmetric under any rotation.
- The base plate carries three markers p0, p1, p2 whose frame, built by the rule
  origin p0, x = (p1 - p0)/|.|, z = x x (p2 - p0)/|.|, y = z x x,
  is the world frame. They are configured in world coordinates and checked against that rule.
- Everything is published in the Vicon frame: ``p_vicon = T_vw p_world`` with ``T_vw`` the pose
  of the world frame in the Vicon frame (``world_to_vicon``).

Measurement model, per frame and per marker, independently: with probability
``occlusion_probability`` the marker is occluded (position reported as (0, 0, 0), flag set, the
Vicon convention); otherwise its true position plus isotropic Gaussian noise of standard
deviation ``noise_mm`` millimetres per axis. One seeded generator draws, per frame, first all
noise (n x 3 normals), then all occlusions (n uniforms), so a seed fixes the whole stream.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

#: Default tip template (m, in the tip frame): four markers on a small plate across the tip,
#: deliberately irregular so that the rigid fit has one solution.
DEFAULT_TIP_TEMPLATE: tuple[float, ...] = (
    0.000, 0.030, 0.000,
    0.000, -0.015, 0.022,
    0.000, -0.012, -0.025,
    0.015, 0.006, 0.004,
)
#: Arm 2's plate differs from arm 1's so that the two tips are never confused by shape alone.
DEFAULT_TIP_TEMPLATE_2: tuple[float, ...] = (
    0.000, 0.028, 0.004,
    0.000, -0.020, 0.020,
    0.000, -0.008, -0.026,
    0.018, -0.004, 0.006,
)
#: Base-plate markers in world coordinates (m): p0 at the world origin (arm 1's base), p1 on
#: the +x axis toward arm 2, p2 in the plate plane on the +y side.
DEFAULT_BASE_MARKERS: tuple[float, ...] = (
    0.000, 0.000, 0.000,
    0.200, 0.000, 0.000,
    0.050, 0.150, 0.000,
)

_FRAME_TOLERANCE = 1e-9


class MarkerConfigError(ValueError):
    """Marker geometry or noise settings are inconsistent; the message names the setting."""


def base_frame(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """4x4 frame of three plate markers (DESIGN.md section 7): origin p0, x along p1 - p0."""
    p0, p1, p2 = (np.asarray(p, dtype=float) for p in (p0, p1, p2))
    x = p1 - p0
    nx = float(np.linalg.norm(x))
    z = np.cross(x, p2 - p0)
    nz = float(np.linalg.norm(z))
    if nx < 1e-9 or nz < 1e-9 * max(nx, 1.0):
        raise MarkerConfigError("base markers are coincident or collinear: no frame")
    x = x / nx
    z = z / nz
    g = np.eye(4)
    g[:3, 0], g[:3, 1], g[:3, 2], g[:3, 3] = x, np.cross(z, x), z, p0
    return g


def _points(values: Sequence[float], what: str, count: int | None = None) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size == 0 or arr.size % 3 != 0 or (count is not None and arr.size != 3 * count):
        want = f"{3 * count} numbers" if count is not None else "a multiple of 3 numbers"
        raise MarkerConfigError(f"{what}: expected {want} (x, y, z per marker), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise MarkerConfigError(f"{what}: non-finite coordinate")
    return arr.reshape(-1, 3)


@dataclass(frozen=True)
class MarkerConfig:
    """Marker set: templates per marked body tip, base markers, frame and noise settings."""

    #: body name -> flat template (x, y, z per marker, m, tip frame)
    tip_templates: Mapping[str, Sequence[float]] = field(default_factory=lambda: {
        "arm1": DEFAULT_TIP_TEMPLATE, "arm2": DEFAULT_TIP_TEMPLATE_2})
    base_markers: Sequence[float] = DEFAULT_BASE_MARKERS  # world frame, m
    world_to_vicon: np.ndarray = field(default_factory=lambda: np.eye(4))  # T_vw, 4x4
    noise_mm: float = 0.5
    occlusion_probability: float = 0.0
    seed: int = 0
    frame_number_start: int = 0


@dataclass
class MarkerFrame:
    """One capture: names, positions (n, 3) in the Vicon frame, occlusion flags, frame number."""

    names: tuple[str, ...]
    positions: np.ndarray
    occluded: np.ndarray
    frame_number: int


class MarkerModel:
    """Turns tip poses into noisy, occluded, numbered marker frames in the Vicon frame."""

    def __init__(self, config: MarkerConfig, body_index: Mapping[str, int]) -> None:
        if not np.isfinite(config.noise_mm) or config.noise_mm < 0.0:
            raise MarkerConfigError(f"marker_noise_mm: expected >= 0, got {config.noise_mm}")
        p = config.occlusion_probability
        if not np.isfinite(p) or not 0.0 <= p <= 1.0:
            raise MarkerConfigError(f"marker_occlusion_probability: expected in [0, 1], got {p}")
        T = np.asarray(config.world_to_vicon, dtype=float)
        if T.shape != (4, 4) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9):
            raise MarkerConfigError("world_to_vicon: expected a rigid transform")
        self.config = config
        self.world_to_vicon = T
        names: list[str] = []
        self._tips: list[tuple[int, np.ndarray]] = []  # (body index, template (k, 3))
        for body, flat in config.tip_templates.items():
            if body not in body_index:
                raise MarkerConfigError(f"marker template for unknown body '{body}' "
                                        f"(bodies: {sorted(body_index)})")
            tpl = _points(flat, f"{body} tip template")
            if len(tpl) < 3:
                raise MarkerConfigError(f"{body} tip template: at least 3 markers are needed")
            self._tips.append((body_index[body], tpl))
            names += [f"{body}_tip_{i}" for i in range(len(tpl))]
        base_world = _points(config.base_markers, "base_markers", 3)
        frame = base_frame(*base_world)
        if np.abs(frame - np.eye(4)).max() > _FRAME_TOLERANCE:
            raise MarkerConfigError(
                "base_markers: the frame they define (origin p0, x along p1 - p0, z = x x "
                "(p2 - p0)) must be the world frame: put p0 at the origin, p1 on +x, p2 in the "
                "xy-plane with y > 0 (move the Vicon frame with world_to_vicon instead)")
        names += [f"base_{i}" for i in range(3)]
        self.names = tuple(names)
        self.n_tip = len(names) - 3
        # base markers never move: keep them in the Vicon frame once
        self._base_vicon = base_world @ T[:3, :3].T + T[:3, 3]
        self._sigma = 1e-3 * config.noise_mm
        self._p_occ = p
        self._rng = np.random.default_rng(config.seed)
        self._next_frame = int(config.frame_number_start)

    def true_positions(self, tip_poses: Sequence[np.ndarray]) -> np.ndarray:
        """Noise-free positions (n, 3) in the Vicon frame; tip_poses indexed by body index."""
        T = self.world_to_vicon
        out = np.empty((len(self.names), 3))
        row = 0
        for body, tpl in self._tips:
            g = T @ tip_poses[body]
            out[row:row + len(tpl)] = tpl @ g[:3, :3].T + g[:3, 3]
            row += len(tpl)
        out[row:] = self._base_vicon
        return out

    def frame(self, tip_poses: Sequence[np.ndarray]) -> MarkerFrame:
        """The next capture frame (advances the generator and the frame counter)."""
        pos = self.true_positions(tip_poses)
        n = len(pos)
        noise = self._rng.standard_normal((n, 3))
        occluded = self._rng.random(n) < self._p_occ
        pos += self._sigma * noise
        pos[occluded] = 0.0
        number = self._next_frame
        self._next_frame += 1
        return MarkerFrame(self.names, pos, occluded, number)
