"""The marker-set file: the shipped rig layout, base_frame, and errors naming the file and key."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from ccr_model import se3
from ccr_model.config import default_system_path, load_system
from ccr_model.marker_set import (
    MarkerSetError,
    base_frame,
    default_marker_set_path,
    load_marker_set,
    marker_set_from_dict,
)


@pytest.fixture(scope="module")
def layout() -> dict:
    return yaml.safe_load(default_marker_set_path().read_text())


def test_shipped_layout_is_the_rigs() -> None:
    ms = load_marker_set()
    assert ms.bodies == ("arm1", "arm2")
    assert ms.names[:4] == tuple(f"arm1_tip_{i}" for i in range(4))
    assert ms.names[-3:] == ("base_0", "base_1", "base_2")
    assert ms.tip("arm2").points.shape == (4, 3)
    np.testing.assert_allclose(ms.tip("arm1").points[3], [0.015, 0.006, 0.004])
    np.testing.assert_array_equal(base_frame(*ms.base_points), np.eye(4))
    ms.check_bodies([b.name for b in load_system(default_system_path()).bodies])
    with pytest.raises(MarkerSetError, match=r"tips\[0\].body"):
        ms.check_bodies(["rod"])


def test_base_frame_follows_the_rule_and_recovers_a_pose() -> None:
    rng = np.random.default_rng(3)
    ms = load_marker_set()
    for _ in range(5):
        T = se3.pose(rng.normal(0, 1, 3), se3.rpy_to_rotation(rng.uniform(-3, 3, 3)))
        p = ms.base_points @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(base_frame(*p), T, atol=1e-12)
    g = base_frame([1, 1, 1], [3, 1, 1], [1, 5, 1])  # x along +x, p2 toward +y -> z up
    np.testing.assert_allclose(g[:3, :3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(g[:3, 3], [1, 1, 1])
    with pytest.raises(MarkerSetError, match="collinear"):
        base_frame([0, 0, 0], [1, 0, 0], [2, 0, 0])


@pytest.mark.parametrize("edit,key", [
    (lambda d: d.pop("base"), "'<top>.base'"),
    (lambda d: d.update(extra=1), "'<top>.extra'"),
    (lambda d: d["tips"][1].update(body=3), r"'tips\[1\].body'"),
    (lambda d: d["tips"][1].update(body="arm1"), r"'tips\[1\].body'"),
    (lambda d: d["tips"][0]["markers"].update(arm1_tip_2=[0.0, "x", 0.0]),
     r"'tips\[0\].markers.arm1_tip_2\[1\]'"),
    (lambda d: d["tips"][0].update(markers={"a": [0, 0, 0], "b": [0, 0, 0.01],
                                            "c": [0, 0, 0.02]}), r"'tips\[0\].markers'"),
    (lambda d: d["base"]["markers"].update(base_1=[0.2, 0.01, 0.0]), "'base.markers'"),
    (lambda d: d["base"]["markers"].pop("base_2"), "'base.markers'"),
    (lambda d: d["tips"][1]["markers"].update(base_0=d["tips"][1]["markers"].pop("arm2_tip_0")),
     "'tips'"),
])
def test_bad_layouts_name_the_key(layout, edit, key, tmp_path) -> None:
    data = copy.deepcopy(layout)
    edit(data)
    path = tmp_path / "markers.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(MarkerSetError, match=f"markers.yaml: key {key}"):
        load_marker_set(path)


def test_unreadable_file_is_named(tmp_path) -> None:
    with pytest.raises(MarkerSetError, match="nope.yaml: cannot read"):
        load_marker_set(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("tips: [\n")
    with pytest.raises(MarkerSetError, match="bad.yaml: not valid YAML"):
        load_marker_set(bad)
    assert marker_set_from_dict(yaml.safe_load(default_marker_set_path().read_text())).bodies
