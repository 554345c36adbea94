"""System YAML validation: every error names the file and the key; numeric strings are numbers."""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ccr_model.config import SystemConfigError, default_system_path, load_system, system_from_dict
from ccr_model.constraints import constraints
from ccr_model.state import ChainState


def _set(path: str, value: Any) -> Callable[[dict], None]:
    """Mutator setting data[path] (dotted, with [i] list indices) to value."""
    def apply(data: dict) -> None:
        keys = path.replace("[", ".").replace("]", "").split(".")
        node = data
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        node[int(last) if last.isdigit() else last] = value
    return apply


def _drop(path: str) -> Callable[[dict], None]:
    def apply(data: dict) -> None:
        keys = path.replace("[", ".").replace("]", "").split(".")
        node = data
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        del node[keys[-1]]
    return apply


CASES = [
    # unknown keys
    ("top_unknown", _set("gravty", [0, 0, -9.81]), "<top>.gravty", "unknown key"),
    ("body_unknown", _set("bodies[0].lenght", 0.4), "bodies[0].lenght", "unknown key"),
    ("strain_unknown", _set("bodies[1].strain.orders", 1), "bodies[1].strain.orders",
     "unknown key"),
    ("joint_unknown", _set("joints[0].offset", [0, 0, 0]), "joints[0].offset", "unknown key"),
    ("tendon_unknown", _set("tendons[0].radius", 0.001), "tendons[0].radius", "unknown key"),
    ("task_unknown", _set("task_point.s", 0.1), "task_point.s", "unknown key"),
    # missing keys
    ("body_missing", _drop("bodies[0].radius"), "bodies[0].radius", "missing"),
    ("strain_missing", _drop("bodies[2].strain.order"), "bodies[2].strain.order", "missing"),
    ("joint_missing", _drop("joints[1].b"), "joints[1].b", "missing"),
    ("tendon_missing", _drop("tendons[2].offset"), "tendons[2].offset", "missing"),
    ("no_bodies", _drop("bodies"), "<top>.bodies", "missing"),
    # bad values
    ("negative_length", _set("bodies[0].length", -0.4), "bodies[0].length", "positive number"),
    ("text_density", _set("bodies[1].density", "heavy"), "bodies[1].density", "a number"),
    ("bool_modulus", _set("bodies[0].youngs_modulus", True), "bodies[0].youngs_modulus",
     "a number"),
    ("nan_radius", _set("bodies[0].radius", float("nan")), "bodies[0].radius", "finite"),
    ("poisson", _set("bodies[0].poisson_ratio", 0.6), "bodies[0].poisson_ratio", "Poisson"),
    ("negative_damping", _set("bodies[0].damping", -1.0), "bodies[0].damping", "non-negative"),
    ("bad_mode", _set("bodies[0].strain.modes", ["ky", "kq"]), "bodies[0].strain.modes",
     "modes from"),
    ("repeated_mode", _set("bodies[0].strain.modes", ["ky", "ky"]), "bodies[0].strain.modes",
     "distinct"),
    ("fractional_order", _set("bodies[0].strain.order", 1.5), "bodies[0].strain.order",
     "integer >= 0"),
    ("zero_quadrature", _set("bodies[0].quadrature_points", 0), "bodies[0].quadrature_points",
     "integer >= 1"),
    ("bad_base", _set("bodies[2].base", "floating"), "bodies[2].base", "'free'"),
    ("short_position", _set("bodies[0].base.position", [0.0, 0.0]), "bodies[0].base.position",
     "list of 3 numbers"),
    ("fixed_with_initial", _set("bodies[0].initial_pose", {"position": [0, 0, 0]}),
     "bodies[0].initial_pose", "base: free"),
    ("duplicate_body", _set("bodies[1].name", "arm1"), "bodies[1].name", "unique"),
    ("joint_type", _set("joints[0].type", "revolute"), "joints[0].type", "'fixed'"),
    ("joint_body", _set("joints[0].a", "arm9:tip"), "joints[0].a", "a body among"),
    ("joint_end", _set("joints[0].a", "arm1:middle"), "joints[0].a", "'base' or 'tip'"),
    ("joint_form", _set("joints[0].b", "rod"), "joints[0].b", "'<body>:base'"),
    ("world_world", _set("joints[0]", {"type": "fixed", "a": "world", "b": "world"}),
     "joints[0]", "at most one side"),
    ("world_pose_between_bodies", _set("joints[0].position", [0, 0, 0]), "joints[0].position",
     "only on a joint to 'world'"),
    ("tendon_body", _set("tendons[0].body", "arm3"), "tendons[0].body", "a body among"),
    ("tendon_offset_zero", _set("tendons[0].offset", [0.0, 0.0]), "tendons[0].offset",
     "non-zero"),
    ("tendon_flag", _set("tendons[3].actuated", "no"), "tendons[3].actuated", "true or false"),
    ("tendon_names", _set("tendons[1].name", "u1"), "tendons", "unique tendon names"),
    ("task_body", _set("task_point.body", "arm3"), "task_point.body", "a body among"),
    ("task_beyond", _set("task_point.X", 0.5), "task_point.X", "[0, 0.22]"),
    ("gravity_size", _set("gravity", [0.0, -9.81]), "gravity", "list of 3 numbers"),
    ("gravity_entry", _set("gravity", [0.0, 0.0, "down"]), "gravity[2]", "a number"),
    ("bodies_not_list", _set("bodies", {"name": "arm1"}), "bodies", "non-empty list"),
]


@pytest.mark.parametrize(("mutate", "key", "words"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_system_names_the_file_and_the_key(mutate, key: str, words: str,
                                               rig_dict: dict) -> None:
    data = copy.deepcopy(rig_dict)
    mutate(data)
    with pytest.raises(SystemConfigError) as info:
        system_from_dict(data, "rig_under_test.yaml")
    message = str(info.value)
    assert message.startswith("rig_under_test.yaml: "), message
    assert f"key '{key}'" in message, message
    assert words in message, message


def test_top_level_must_be_a_mapping() -> None:
    with pytest.raises(SystemConfigError, match=r"x\.yaml: key '<top>': expected a mapping"):
        system_from_dict([1, 2], "x.yaml")


def test_numeric_strings_are_accepted(tmp_path: Path, rig_path: Path) -> None:
    """PyYAML reads 120.0e9 (no exponent sign) as a string; the loader takes it as a number."""
    text = rig_path.read_text().replace("120.0e+9", "120.0e9").replace("0.4 ", "'0.4' ", 1)
    assert "120.0e9" in text and isinstance(yaml.safe_load(text)["bodies"][0]["youngs_modulus"],
                                            str)
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    chain = load_system(path)
    assert chain.bodies[0].youngs_modulus == 120.0e9
    assert chain.bodies[0].length == 0.4
    ref = load_system(rig_path)
    np.testing.assert_allclose(chain.K, ref.K, rtol=1e-15)


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(SystemConfigError, match="nope.yaml: cannot read"):
        load_system(missing)
    broken = tmp_path / "broken.yaml"
    broken.write_text("bodies: [unclosed\n")
    with pytest.raises(SystemConfigError, match="broken.yaml: not valid YAML"):
        load_system(broken)
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("bodies:\n  - name: a\n    length: 1\n")
    with pytest.raises(SystemConfigError, match=r"wrong.yaml: key 'bodies\[0\]\.\w+'.*missing"):
        load_system(wrong)


def test_defaults_and_the_shipped_file(rig_path: Path, make_beam) -> None:
    assert default_system_path().resolve() == rig_path.resolve()
    body = make_beam()
    for key in ("damping", "quadrature_points"):
        del body[key]
    chain = system_from_dict({"bodies": [body]}, "minimal")
    np.testing.assert_allclose(chain.gravity, [0.0, 0.0, -9.81])
    assert chain.bodies[0].quadrature_points == 7 and chain.bodies[0].damping == 0.0
    assert (chain.task_point.body, chain.task_point.X) == (0, 0.5)  # last body's midpoint
    assert chain.n_c == 0 and chain.tendons == ()


def test_world_joint_on_side_a_is_swapped(make_beam) -> None:
    """`a: world` clamps side b to the given pose like `b: world` does to side a."""
    data = {"gravity": [0.0, 0.0, 0.0], "bodies": [make_beam(base="free")],
            "joints": [{"type": "fixed", "a": "world", "b": "beam:base",
                        "position": [1.0, 2.0, 3.0], "rotation_rpy": [0.0, 0.0, 0.5]}]}
    chain = system_from_dict(data, "swap")
    (joint,) = chain.joints
    assert joint.b is None and joint.a.end == "base"
    kin = ChainState(chain, np.zeros(chain.n))
    np.testing.assert_allclose(kin.bodies[0].base.g[:3, 3], [1.0, 2.0, 3.0], atol=1e-15)
    _, _, e = constraints(chain, kin)
    np.testing.assert_allclose(e, 0.0, atol=1e-15)


def test_unseatable_free_base_is_a_config_error_naming_the_key(make_beam) -> None:
    """A free body without initial_pose whose base is joined to nothing fixed is a mistake in
    the file: it must be a SystemConfigError naming the file and bodies[i].initial_pose (the CLI
    and other tools report SystemConfigError as bad input), not a bare ValueError."""
    data = {"bodies": [make_beam("anchor"), make_beam("loose", base="free")],
            "joints": [{"type": "fixed", "a": "anchor:tip", "b": "loose:tip"}]}
    with pytest.raises(SystemConfigError) as info:
        system_from_dict(data, "loose.yaml")
    message = str(info.value)
    assert message.startswith("loose.yaml: ") and "key 'bodies[1].initial_pose'" in message, (
        message)
