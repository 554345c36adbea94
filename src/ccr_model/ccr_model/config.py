"""System YAML: the user's description of a closed chain of rods, validated key by key.

Every error names the file, the key path and the form that was expected.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from . import se3
from .body import MODE_NAMES, Body, Section, StrainBasis
from .chain import BodyEnd, ClosedChain, FixedJoint, TaskPoint, Tendon
from .paths import package_config_file
from .seating import UnseatedBaseError, seat_free_bases
from .yaml_keys import KeyReader, read_yaml


class SystemConfigError(ValueError):
    """A system YAML file is malformed; the message names the file and the key."""


_TOP_KEYS = {"gravity", "bodies", "joints", "tendons", "task_point"}
_BODY_KEYS = {"name", "length", "radius", "density", "youngs_modulus", "poisson_ratio", "damping",
              "strain", "quadrature_points", "base", "initial_pose"}
_BODY_REQUIRED = _BODY_KEYS - {"damping", "quadrature_points", "initial_pose"}
_JOINT_KEYS = {"type", "a", "b", "offset_position", "offset_rpy", "position", "rotation_rpy"}
_TENDON_KEYS = {"name", "body", "offset", "paired", "actuated"}


class _Reader(KeyReader):
    def __init__(self, source: str) -> None:
        super().__init__(source, SystemConfigError)

    def pose(self, value: Any, key: str) -> np.ndarray:
        m = self.mapping(value, key, {"position", "rotation_rpy"}, set())
        position = self.vector(m.get("position", [0.0, 0.0, 0.0]), f"{key}.position", 3)
        rpy = self.vector(m.get("rotation_rpy", [0.0, 0.0, 0.0]), f"{key}.rotation_rpy", 3)
        return se3.pose(position, se3.rpy_to_rotation(rpy))


def _body(r: _Reader, raw: Any, key: str) -> Body:
    m = r.mapping(raw, key, _BODY_KEYS, _BODY_REQUIRED)
    name = m["name"]
    if not isinstance(name, str) or not name:
        raise r.fail(f"{key}.name", "a non-empty string", name)
    strain = r.mapping(m["strain"], f"{key}.strain", {"modes", "order"}, {"modes", "order"})
    modes = strain["modes"]
    if (not isinstance(modes, list) or not modes
            or any(md not in MODE_NAMES for md in modes) or len(set(modes)) != len(modes)):
        raise r.fail(f"{key}.strain.modes", f"a non-empty list of distinct modes from {MODE_NAMES}",
                     modes)
    order = r.integer(strain["order"], f"{key}.strain.order", 0)
    length = r.number(m["length"], f"{key}.length", positive=True)
    base = m["base"]
    base_pose = np.eye(4)
    free = base == "free"
    if free:
        if "initial_pose" in m:
            base_pose = r.pose(m["initial_pose"], f"{key}.initial_pose")
    elif isinstance(base, dict):
        base_pose = r.pose(base, f"{key}.base")
        if "initial_pose" in m:
            raise r.fail(f"{key}.initial_pose", "initial_pose only with base: free")
    else:
        raise r.fail(f"{key}.base", "'free' or {position: [x, y, z], rotation_rpy: [r, p, y]}",
                     base)
    return Body(
        name=name,
        length=length,
        section=Section(r.number(m["radius"], f"{key}.radius", positive=True)),
        density=r.number(m["density"], f"{key}.density", positive=True),
        youngs_modulus=r.number(m["youngs_modulus"], f"{key}.youngs_modulus", positive=True),
        poisson_ratio=_poisson(r, m["poisson_ratio"], f"{key}.poisson_ratio"),
        damping=r.number(m.get("damping", 0.0), f"{key}.damping", nonneg=True),
        basis=StrainBasis(tuple(modes), order, length),
        quadrature_points=r.integer(m.get("quadrature_points", 7), f"{key}.quadrature_points", 1),
        free_base=free,
        base_pose=base_pose,
        seated="initial_pose" in m or not free,
    )


def _poisson(r: _Reader, value: Any, key: str) -> float:
    nu = r.number(value, key)
    if not -1.0 < nu < 0.5:
        raise r.fail(key, "a Poisson ratio in (-1, 0.5)", value)
    return nu


def _end(r: _Reader, value: Any, key: str, names: dict[str, int]) -> BodyEnd | None:
    if value == "world":
        return None
    if not isinstance(value, str) or value.count(":") != 1:
        raise r.fail(key, "'<body>:base', '<body>:tip' or 'world'", value)
    body, end = value.split(":")
    if body not in names:
        raise r.fail(key, f"a body among {sorted(names)}", value)
    if end not in ("base", "tip"):
        raise r.fail(key, "an end 'base' or 'tip'", value)
    return BodyEnd(names[body], end)


def _joint(r: _Reader, raw: Any, key: str, names: dict[str, int]) -> FixedJoint:
    m = r.mapping(raw, key, _JOINT_KEYS, {"type", "a", "b"})
    if m["type"] != "fixed":
        raise r.fail(f"{key}.type", "'fixed'", m["type"])
    a = _end(r, m["a"], f"{key}.a", names)
    b = _end(r, m["b"], f"{key}.b", names)
    if a is None and b is None:
        raise r.fail(key, "at most one side 'world'")
    offset = se3.pose(r.vector(m.get("offset_position", [0.0] * 3), f"{key}.offset_position", 3),
                      se3.rpy_to_rotation(r.vector(m.get("offset_rpy", [0.0] * 3),
                                                   f"{key}.offset_rpy", 3)))
    world = np.eye(4)
    if a is None or b is None:
        world = se3.pose(r.vector(m.get("position", [0.0] * 3), f"{key}.position", 3),
                         se3.rpy_to_rotation(r.vector(m.get("rotation_rpy", [0.0] * 3),
                                                      f"{key}.rotation_rpy", 3)))
    elif "position" in m or "rotation_rpy" in m:
        raise r.fail(f"{key}.position", "position/rotation_rpy only on a joint to 'world' "
                     "(use offset_position/offset_rpy between bodies)")
    if a is None:
        # keep the body on side a: g_world = g_a g_off  <=>  g_a = g_world g_off^-1
        a, b = b, None
        world = world @ offset
        offset = np.eye(4)
    return FixedJoint(a=a, b=b, offset=offset, world_pose=world, name=key)


def _tendon(r: _Reader, raw: Any, key: str, names: dict[str, int]) -> Tendon:
    m = r.mapping(raw, key, _TENDON_KEYS, {"name", "body", "offset"})
    if m["body"] not in names:
        raise r.fail(f"{key}.body", f"a body among {sorted(names)}", m["body"])
    if not isinstance(m["name"], str) or not m["name"]:
        raise r.fail(f"{key}.name", "a non-empty string", m["name"])
    offset = r.vector(m["offset"], f"{key}.offset", 2)
    if float(np.hypot(*offset)) == 0.0:
        raise r.fail(f"{key}.offset", "a non-zero (y, z) offset in the section", m["offset"])
    return Tendon(name=m["name"], body=names[m["body"]], offset=offset,
                  paired=r.boolean(m.get("paired", True), f"{key}.paired"),
                  actuated=r.boolean(m.get("actuated", True), f"{key}.actuated"))


def system_from_dict(data: Any, source: str = "<system>") -> ClosedChain:
    """Build a ClosedChain from the parsed YAML mapping."""
    r = _Reader(source)
    top = r.mapping(data, "<top>", _TOP_KEYS, {"bodies"})
    raw_bodies = top["bodies"]
    if not isinstance(raw_bodies, list) or not raw_bodies:
        raise r.fail("bodies", "a non-empty list of bodies", raw_bodies)
    bodies = [_body(r, b, f"bodies[{i}]") for i, b in enumerate(raw_bodies)]
    names: dict[str, int] = {}
    for i, b in enumerate(bodies):
        if b.name in names:
            raise r.fail(f"bodies[{i}].name", "a unique body name", b.name)
        names[b.name] = i
    raw_joints = top.get("joints", []) or []
    if not isinstance(raw_joints, list):
        raise r.fail("joints", "a list of joints", raw_joints)
    joints = [_joint(r, j, f"joints[{i}]", names) for i, j in enumerate(raw_joints)]
    raw_tendons = top.get("tendons", []) or []
    if not isinstance(raw_tendons, list):
        raise r.fail("tendons", "a list of tendons", raw_tendons)
    tendons = [_tendon(r, t, f"tendons[{i}]", names) for i, t in enumerate(raw_tendons)]
    if len({t.name for t in tendons}) != len(tendons):
        raise r.fail("tendons", "unique tendon names")
    gravity = r.vector(top.get("gravity", [0.0, 0.0, -9.81]), "gravity", 3)
    if "task_point" in top:
        tp = r.mapping(top["task_point"], "task_point", {"body", "X"}, {"body", "X"})
        if tp["body"] not in names:
            raise r.fail("task_point.body", f"a body among {sorted(names)}", tp["body"])
        bi = names[tp["body"]]
        X = r.number(tp["X"], "task_point.X", nonneg=True)
        if X > bodies[bi].length:
            raise r.fail("task_point.X", f"a value in [0, {bodies[bi].length}]", tp["X"])
        task = TaskPoint(bi, X)
    else:
        last = len(bodies) - 1
        task = TaskPoint(last, 0.5 * bodies[last].length)
    chain = ClosedChain(bodies, joints, tendons, task, gravity)
    try:
        chain = seat_free_bases(chain)
    except UnseatedBaseError as exc:
        raise r.fail(f"bodies[{exc.body}].initial_pose",
                     "a pose {position, rotation_rpy}, or a joint seating this free base on a "
                     f"fixed body or the world ({exc})") from None
    return chain


def load_system(path: str | Path) -> ClosedChain:
    """Read and validate a system YAML file."""
    path = Path(path)
    return system_from_dict(read_yaml(path, SystemConfigError, "system file"), str(path))


def default_system_path() -> Path:
    """The paper's rig as shipped with ccr_model (config/ccr_two_arm.yaml)."""
    return package_config_file(__file__, "ccr_model", "ccr_two_arm.yaml")
