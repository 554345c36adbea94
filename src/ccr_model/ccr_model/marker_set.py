"""The rig's marker set: rigid tip templates per marked body, the base-plate markers, base_frame.

Shared by the simulated Vicon (ccr_sim) and the bridge (ccr_vicon_bridge), which may share only
ccr_msgs and ccr_model; the layout itself is written once, in config/ccr_two_arm_markers.yaml.
No ROS here.

Geometry (docs/hardware.md):

- A marked tip carries a rigid template of markers given in that body's tip frame; a marker's
  world position is ``g_tip @ [p; 1]``.
- The base plate carries three markers p0, p1, p2 whose frame (``base_frame``: origin p0,
  x = (p1 - p0)/|.|, z = x cross (p2 - p0)/|.|, y = z cross x) is the world frame; the file gives
  them in world coordinates, so that frame must come out as the identity.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .paths import package_config_file
from .yaml_keys import KeyReader, read_yaml

#: how far (m, and rad-like for the axes) the base markers' frame may be from the identity
FRAME_TOLERANCE = 1e-9


class MarkerSetError(ValueError):
    """A marker-set file or description is malformed; the message names the file and the key."""


def base_frame(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """4x4 frame of three plate markers (docs/hardware.md): origin p0, x along p1 - p0,
    z = x cross (p2 - p0), y = z cross x. Raises MarkerSetError for coincident/collinear points."""
    p0, p1, p2 = (np.asarray(p, dtype=float) for p in (p0, p1, p2))
    x = p1 - p0
    nx = float(np.linalg.norm(x))
    z = np.cross(x, p2 - p0)
    nz = float(np.linalg.norm(z))
    if nx < 1e-9 or nz < 1e-9 * max(nx, 1.0):
        raise MarkerSetError("base markers are coincident or collinear: no frame")
    x = x / nx
    z = z / nz
    g = np.eye(4)
    g[:3, 0], g[:3, 1], g[:3, 2], g[:3, 3] = x, np.cross(z, x), z, p0
    return g


@dataclass(frozen=True)
class TipTemplate:
    """The markers of one body's tip: labels and positions (k, 3) in the tip frame (m)."""

    body: str
    names: tuple[str, ...]
    points: np.ndarray


@dataclass(frozen=True)
class MarkerSet:
    """Tip templates (in /ccr/tip_poses order) and the three base markers (world frame, m)."""

    tips: tuple[TipTemplate, ...]
    base_names: tuple[str, str, str]
    base_points: np.ndarray  # (3, 3): p0, p1, p2
    source: str = "<marker set>"

    @property
    def names(self) -> tuple[str, ...]:
        """Every label: the tips' in order, then the base markers'."""
        return tuple(n for t in self.tips for n in t.names) + self.base_names

    @property
    def bodies(self) -> tuple[str, ...]:
        return tuple(t.body for t in self.tips)

    def tip(self, body: str) -> TipTemplate:
        for t in self.tips:
            if t.body == body:
                return t
        raise KeyError(f"{self.source}: no tip template for body '{body}' "
                       f"(marked bodies: {list(self.bodies)})")

    def check_bodies(self, body_names: list[str] | tuple[str, ...]) -> None:
        """Every marked body must be a body of the system (error names the file and key)."""
        for i, t in enumerate(self.tips):
            if t.body not in body_names:
                raise MarkerSetError(f"{self.source}: key 'tips[{i}].body': expected a body of "
                                     f"the system {sorted(body_names)}, got '{t.body}'")


def _points(r: KeyReader, value: Any, key: str) -> tuple[tuple[str, ...], np.ndarray]:
    if not isinstance(value, dict) or not value:
        raise r.fail(key, "a mapping of marker name -> [x, y, z] (m)", value)
    names, pts = [], []
    for name, xyz in value.items():
        if not isinstance(name, str) or not name:
            raise r.fail(key, "marker names that are non-empty strings", name)
        names.append(name)
        pts.append(r.vector(xyz, f"{key}.{name}", 3))
    return tuple(names), np.array(pts)


def marker_set_from_dict(data: Any, source: str = "<marker set>") -> MarkerSet:
    """Validate a parsed marker-set mapping (the layout of config/ccr_two_arm_markers.yaml)."""
    r = KeyReader(source, MarkerSetError)
    top = r.mapping(data, "<top>", {"tips", "base"}, {"tips", "base"})
    raw_tips = top["tips"]
    if not isinstance(raw_tips, list) or not raw_tips:
        raise r.fail("tips", "a non-empty list of {body, markers}", raw_tips)
    tips: list[TipTemplate] = []
    for i, raw in enumerate(raw_tips):
        key = f"tips[{i}]"
        m = r.mapping(raw, key, {"body", "markers"}, {"body", "markers"})
        body = m["body"]
        if not isinstance(body, str) or not body:
            raise r.fail(f"{key}.body", "a body name", body)
        if body in [t.body for t in tips]:
            raise r.fail(f"{key}.body", "each body once", body)
        names, pts = _points(r, m["markers"], f"{key}.markers")
        if len(pts) < 3:
            raise r.fail(f"{key}.markers", "at least 3 markers (a rigid fit needs 3)", len(pts))
        sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
        if sv[1] < 1e-4 * max(sv[0], 1e-12) or sv[0] < 1e-6:
            raise r.fail(f"{key}.markers", "markers that are not all collinear (no unique fit)")
        tips.append(TipTemplate(body, names, pts))
    base = r.mapping(top["base"], "base", {"markers"}, {"markers"})
    base_names, base_pts = _points(r, base["markers"], "base.markers")
    if len(base_pts) != 3:
        raise r.fail("base.markers", "exactly 3 markers p0, p1, p2", len(base_pts))
    try:
        frame = base_frame(*base_pts)
    except MarkerSetError:
        raise r.fail("base.markers", "three markers that are not collinear") from None
    if np.abs(frame - np.eye(4)).max() > FRAME_TOLERANCE:
        raise r.fail("base.markers",
                     "markers whose frame (origin p0, x along p1 - p0, z = x cross (p2 - p0)) is "
                     "the world frame: p0 at the origin, p1 on +x, p2 in the xy-plane with y > 0")
    all_names = [n for t in tips for n in t.names] + list(base_names)
    dup = sorted({n for n in all_names if all_names.count(n) > 1})
    if dup:
        raise r.fail("tips", "unique marker names across the whole set", dup[0])
    return MarkerSet(tuple(tips), (base_names[0], base_names[1], base_names[2]), base_pts,
                     source)


def load_marker_set(path: str | Path | None = None) -> MarkerSet:
    """Read and validate a marker-set file; None or '' is the shipped rig layout."""
    path = default_marker_set_path() if path in (None, "") else Path(path)
    return marker_set_from_dict(read_yaml(path, MarkerSetError, "marker-set file"), str(path))


def default_marker_set_path() -> Path:
    """The rig's layout as shipped with ccr_model (config/ccr_two_arm_markers.yaml)."""
    return package_config_file(__file__, "ccr_model", "ccr_two_arm_markers.yaml")
