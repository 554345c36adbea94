"""Simulated Vicon markers: rigid templates on the arm tips, three base-plate markers, noise.

No ROS here. Geometry (docs/hardware.md):

- The layout (tip templates, base markers, labels) is ccr_model's marker set
  (``ccr_model.marker_set``, file ``config/ccr_two_arm_markers.yaml``), the one the bridge fits
  to. Each marked tip carries a rigid template of markers given in that body's tip frame (local x
  along the backbone, as ccr_model's ``kin.bodies[i].tip.g``). A marker's world position is
  ``g_tip @ [template; 1]``; the bridge recovers ``g_tip`` by a rigid fit of the visible markers
  to the same template, so the template must not be symmetric under any rotation.
- The base plate carries three markers p0, p1, p2 whose frame, built by the rule
  origin p0, x = (p1 - p0)/|.|, z = x x (p2 - p0)/|.|, y = z x x,
  is the world frame (``ccr_model.marker_set.base_frame``). They are given in world coordinates
  and the marker set checks them against that rule.
- Everything is published in the Vicon frame: ``p_vicon = T_vw p_world`` with ``T_vw`` the pose
  of the world frame in the Vicon frame (``world_to_vicon``).

Measurement model, per frame and per marker, independently (``set_occlusion`` changes the
probability, and occludes chosen markers in every frame, while running): with probability
``occlusion_probability`` the marker is occluded (position reported as (0, 0, 0), flag set, the
Vicon convention); otherwise its true position plus isotropic Gaussian noise of standard
deviation ``noise_mm`` millimetres per axis. One seeded generator draws, per frame, first all
noise (n x 3 normals), then all occlusions (n uniforms), so a seed fixes the whole stream.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ccr_model.marker_set import MarkerSet, load_marker_set


class MarkerConfigError(ValueError):
    """Marker geometry or noise settings are inconsistent; the message names the setting."""


@dataclass(frozen=True)
class MarkerConfig:
    """Marker set (templates per marked body tip, base markers), frame and noise settings."""

    #: tip templates and base markers (ccr_model's marker-set file; default: the shipped rig's)
    marker_set: MarkerSet = field(default_factory=load_marker_set)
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
        ms = config.marker_set
        self._tips: list[tuple[int, np.ndarray]] = []  # (body index, template (k, 3))
        for tip in ms.tips:
            if tip.body not in body_index:
                raise MarkerConfigError(f"marker template for unknown body '{tip.body}' "
                                        f"(bodies: {sorted(body_index)}; {ms.source})")
            self._tips.append((body_index[tip.body], np.asarray(tip.points, dtype=float)))
        # the marker set checked that the base markers define the world frame (base_frame)
        base_world = np.asarray(ms.base_points, dtype=float)
        names = list(ms.names)
        self.names = tuple(names)
        self.n_tip = len(names) - 3
        # base markers never move: keep them in the Vicon frame once
        self._base_vicon = base_world @ T[:3, :3].T + T[:3, 3]
        self._sigma = 1e-3 * config.noise_mm
        self._p_occ = p
        self._rng = np.random.default_rng(config.seed)
        self._blackout = np.zeros(len(names), dtype=bool)
        self._next_frame = int(config.frame_number_start)

    def set_occlusion(self, probability: float, always: Sequence[str] = ()) -> None:
        """Change the occlusion model while running (fault rehearsals): the per-marker
        probability, and markers occluded in every frame (the draws stay as they were, so the
        stream of a seed changes only where these act)."""
        if not np.isfinite(probability) or not 0.0 <= probability <= 1.0:
            raise MarkerConfigError(f"marker_occlusion_probability: expected in [0, 1], got "
                                    f"{probability}")
        unknown = sorted(set(always) - set(self.names))
        if unknown:
            raise MarkerConfigError(f"occluded_markers: unknown markers {unknown} (markers: "
                                    f"{list(self.names)})")
        self._p_occ = float(probability)
        self._blackout = np.array([n in set(always) for n in self.names], dtype=bool)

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
        occluded |= self._blackout
        pos += self._sigma * noise
        pos[occluded] = 0.0
        number = self._next_frame
        self._next_frame += 1
        return MarkerFrame(self.names, pos, occluded, number)
