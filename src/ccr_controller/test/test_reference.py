"""Reference generators: the paper's scenarios, user trajectories, and YAML errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ccr_controller import reference as ref_mod


def _fd(ref: ref_mod.Reference, t: float, h: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of x and xdot."""
    return ((ref(t + h).x - ref(t - h).x) / (2 * h), (ref(t + h).xd - ref(t - h).xd) / (2 * h))


def test_regulation_target_is_the_papers() -> None:
    s = ref_mod.regulation_reference()(3.7)
    assert s.x == pytest.approx([0.3156, 0.0182, 0.3316], abs=1e-12)
    assert np.all(s.xd == 0.0) and np.all(s.xdd == 0.0)


def test_tracking_reference_matches_section_vb_by_hand() -> None:
    ref = ref_mod.tracking_reference()
    t = 0.8
    # x_d = a1 sin(t + phi1) + a2 sin(2t + phi2) + c, with the printed constants
    x = 0.000107 * np.sin(t + 1.517) + 0.00008 * np.sin(2 * t + 1.458) + 0.3146
    y = -0.01554 * np.sin(t + 1.534) - 0.005173
    z = -0.000344 * np.sin(t + 1.533) - 0.000257 * np.sin(2 * t + 1.492) + 0.3323
    s = ref(t)
    assert s.x == pytest.approx([x, y, z], abs=1e-15)
    # y dominates: 15.5 mm amplitude about -5.2 mm; at t = 0 about -20.7 mm
    assert ref(0.0).x[1] == pytest.approx(-0.020702, abs=2e-6)
    v, a = _fd(ref, t)
    assert s.xd == pytest.approx(v, abs=1e-9)
    assert s.xdd == pytest.approx(a, abs=1e-8)


def test_equilibrium_frame_shifts_by_the_rest_offset() -> None:
    rest = np.array([0.3145, 0.0, 0.3509])
    ref = ref_mod.scenario_reference("regulation", "equilibrium", rest)
    shift = rest - ref_mod.PAPER_REST_MIDPOINT
    assert ref(0.0).x == pytest.approx(ref_mod.REGULATION_TARGET + shift, abs=1e-15)
    assert ref(0.0).x - rest == pytest.approx([0.001, 0.0182, -0.0007], abs=1e-12)
    with pytest.raises(ValueError, match="rest midpoint"):
        ref_mod.scenario_reference("tracking", "equilibrium")
    with pytest.raises(ValueError, match="unknown scenario"):
        ref_mod.scenario_reference("hover")


def test_minimum_jerk_waypoints() -> None:
    p0, p1, p2 = np.array([0.0, 0.0, 0.3]), np.array([0.01, -0.02, 0.31]), np.array([0, 0, 0.3])
    ref = ref_mod.WaypointReference([1.0, 3.0, 4.0], [p0, p1, p2], "minimum_jerk")
    assert ref(0.0).x == pytest.approx(p0) and ref(9.0).x == pytest.approx(p2)
    # the quintic is symmetric: halfway in time is halfway in space, at peak speed 15/8 dp/T
    mid = ref(2.0)
    assert mid.x == pytest.approx(0.5 * (p0 + p1), abs=1e-15)
    assert mid.xd == pytest.approx(1.875 * (p1 - p0) / 2.0, abs=1e-12)
    assert mid.xdd == pytest.approx(np.zeros(3), abs=1e-12)
    for t in (1.0, 3.0, 4.0):  # rests at every waypoint
        assert np.abs(ref(t).xd).max() < 1e-12 and np.abs(ref(t).xdd).max() < 1e-12
    v, a = _fd(ref, 1.4)
    assert ref(1.4).xd == pytest.approx(v, abs=1e-8)
    assert ref(1.4).xdd == pytest.approx(a, abs=1e-6)


def test_cubic_waypoints_pass_through_points_smoothly() -> None:
    pts = np.array([[0.0, 0.0, 0.3], [0.01, 0.0, 0.3], [0.01, 0.01, 0.3]])
    ref = ref_mod.WaypointReference([0.0, 1.0, 2.0], pts, "cubic")
    for t, p in zip((0.0, 1.0, 2.0), pts, strict=True):
        assert ref(t).x == pytest.approx(p, abs=1e-15)
    assert np.linalg.norm(ref(1.0).xd) > 1e-3  # does not stop at the middle waypoint
    assert ref(0.0).xd == pytest.approx(np.zeros(3), abs=1e-15)  # clamped ends
    v, a = _fd(ref, 0.7)
    assert ref(0.7).xd == pytest.approx(v, abs=1e-8)
    assert ref(0.7).xdd == pytest.approx(a, abs=1e-6)


def test_yaml_trajectories(tmp_path: Path) -> None:
    f = tmp_path / "sines.yaml"
    f.write_text(
        "trajectory:\n  type: sum_of_sines\n"
        "  x: {offset: 0.3, terms: [{amplitude: 0.01, omega: 2.0, phase: 0.5}]}\n"
        "  y: {offset: 0.0}\n  z: {offset: 0.33, terms: []}\n")
    ref = ref_mod.load_reference(f)
    assert ref(0.25).x == pytest.approx([0.3 + 0.01 * np.sin(1.0), 0.0, 0.33], abs=1e-15)
    assert ref(0.25).xd[0] == pytest.approx(0.02 * np.cos(1.0), abs=1e-15)
    c = ref_mod.reference_from_dict({"trajectory": {"type": "constant", "position": [1, 2, 3]}})
    assert c(5.0).x == pytest.approx([1.0, 2.0, 3.0])
    w = ref_mod.reference_from_dict({"trajectory": {
        "type": "waypoints", "interpolation": "cubic",
        "points": [{"t": 0, "position": [0, 0, 0]}, {"t": 2, "position": [0, 0, 0.02]}]}})
    assert isinstance(w, ref_mod.WaypointReference) and w.interpolation == "cubic"
    assert w(1.0).x[2] == pytest.approx(0.01, abs=1e-15)


@pytest.mark.parametrize(("doc", "key", "expected"), [
    ({"traj": {}}, "<top>.traj", "unknown key"),
    ({"trajectory": {"type": "spiral"}}, "trajectory.type", "one of"),
    ({"trajectory": {"type": "constant"}}, "trajectory.position", "missing"),
    ({"trajectory": {"type": "constant", "position": [1, 2]}}, "trajectory.position",
     "3 numbers"),
    ({"trajectory": {"type": "constant", "position": [1, "a", 2]}}, "trajectory.position[1]",
     "a number"),
    ({"trajectory": {"type": "sum_of_sines", "x": {"offset": 0}, "y": {"offset": 0}}},
     "trajectory.z", "missing"),
    ({"trajectory": {"type": "sum_of_sines", "x": {"offset": 0, "terms": [{"amplitude": 1}]},
                     "y": {"offset": 0}, "z": {"offset": 0}}}, "trajectory.x.terms[0].omega",
     "missing"),
    ({"trajectory": {"type": "waypoints", "points": [
        {"t": 1, "position": [0, 0, 0]}, {"t": 1, "position": [0, 0, 1]}]}},
     "trajectory.points[1].t", "after the previous"),
    ({"trajectory": {"type": "waypoints", "interpolation": "linear",
                     "points": [{"t": 0, "position": [0, 0, 0]}]}},
     "trajectory.interpolation", "one of"),
    ({"trajectory": {"type": "waypoints", "points": []}}, "trajectory.points", "non-empty"),
    ({"trajectory": {"type": "constant", "position": [0, 0, float("nan")]}},
     "trajectory.position[2]", "finite"),
])
def test_yaml_errors_name_the_key(doc: dict, key: str, expected: str) -> None:
    with pytest.raises(ref_mod.ReferenceConfigError) as info:
        ref_mod.reference_from_dict(doc, "traj.yaml")
    msg = str(info.value)
    assert msg.startswith("traj.yaml: key '" + key + "'"), msg
    assert expected in msg


def test_yaml_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ref_mod.ReferenceConfigError, match="cannot read"):
        ref_mod.load_reference(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("trajectory: [unclosed\n")
    with pytest.raises(ref_mod.ReferenceConfigError, match="not valid YAML"):
        ref_mod.load_reference(bad)


def test_shipped_example_trajectory_loads() -> None:
    path = Path(__file__).resolve().parents[1] / "config" / "trajectory_example.yaml"
    ref = ref_mod.load_reference(path)
    assert isinstance(ref, ref_mod.WaypointReference)
    assert ref(3.0).x == pytest.approx([0.3145, 0.010, 0.3459])
